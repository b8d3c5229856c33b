"""The 3x3x10 TTC observation (circumstance x relative lane x one-hot TTC bin)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.snapshots import make_snapshot
from ttc_sumo.observations.ttc_grid import (
    CURRENT,
    DEFAULT_BINS,
    LEFT,
    RIGHT,
    SLOW_DOWN,
    SPEED_UP,
    UNIFORM,
    encode_ttc,
    ttc_grid,
    ttc_observations,
    ttc_values,
)
from ttc_sumo.road.geometry import Road

INF = np.inf
# Acceleration lane on [0, 200] ending in a barrier at 200; deceleration lane on
# [600, 800] continuing to the off-ramp (no barrier).
ROAD = Road(
    aux_segments=np.array([[0.0, 200.0], [600.0, 800.0]]),
    barriers=np.array([200.0]),
    target_speeds=np.array([20.0, 25.0, 30.0]),
)


def hot_bins(grid: np.ndarray) -> np.ndarray:
    """Bin index of each one-hot row (last axis), -1 for an all-zero row."""
    return np.where(grid.any(axis=-1), grid.argmax(axis=-1), -1)


def test_shape_dtype_and_one_hot():
    snap = make_snapshot(dict(s=400, lane=1, speed=25, av=True), dict(s=440, lane=1, speed=20))
    g = ttc_grid(snap, ROAD, 0)
    assert g.shape == (3, 3, DEFAULT_BINS) == (3, 3, 10) and g.dtype == np.float32
    assert set(np.unique(g)) <= {0.0, 1.0}
    assert (g.sum(axis=-1) <= 1).all()


def test_empty_road_all_zeros():
    # lane 1 at s = 700: lane 0 (deceleration lane) and lane 2 exist, nothing around,
    # and the deceleration lane has no barrier
    snap = make_snapshot(dict(s=700, lane=1, speed=25, av=True))
    assert not ttc_grid(snap, ROAD, 0).any()
    assert np.isinf(ttc_values(snap, ROAD, 0)).all()


def test_nonexistent_lane_is_bin_zero():
    # s = 400: no auxiliary lane -> the right lane of a lane-1 AV does not exist
    snap = make_snapshot(dict(s=400, lane=1, speed=25, av=True))
    b = hot_bins(ttc_grid(snap, ROAD, 0))
    assert (b[:, RIGHT] == 0).all()
    assert (b[:, [LEFT, CURRENT]] == -1).all()
    # a lane-2 AV: lane 3 never exists; lane 1 is occupied alongside (overlap) -> 0 too
    snap = make_snapshot(dict(s=400, lane=2, speed=25, av=True), dict(s=402, lane=1, speed=25))
    b = hot_bins(ttc_grid(snap, ROAD, 0))
    assert (b[:, LEFT] == 0).all()
    assert (b[:, RIGHT] == 0).all()
    assert (b[:, CURRENT] == -1).all()


def test_one_hot_position_leader_ahead():
    # AV 25 m/s (target idx 1) at 400; leader at 440 (rear 435) at 20 m/s; gap 35
    #  uniform:   35 / 5 = 7.0 s                                      -> bin 7
    #  slow down: -5 m/s^2 to 20 in 1 s: gap(1) = 35 - 2.5 = 32.5, then equal speeds -> none
    #  speed up:  +3 to 30 in 5/3 s: gap = 35 - 5 t - 1.5 t^2 -> 22.5 at 5/3,
    #             then 22.5 / 10 -> 5/3 + 2.25 = 3.9167 s              -> bin 3
    snap = make_snapshot(dict(s=400, lane=1, speed=25, av=True), dict(s=440, lane=1, speed=20))
    v = ttc_values(snap, ROAD, 0)
    assert v[UNIFORM, CURRENT] == pytest.approx(7.0)
    assert v[SLOW_DOWN, CURRENT] == INF
    assert v[SPEED_UP, CURRENT] == pytest.approx(5 / 3 + 2.25)
    g = ttc_grid(snap, ROAD, 0)
    np.testing.assert_array_equal(hot_bins(g)[:, CURRENT], [7, -1, 3])
    assert g[UNIFORM, CURRENT].tolist() == [0, 0, 0, 0, 0, 0, 0, 1, 0, 0]
    assert hot_bins(g)[0, RIGHT] == 0  # no lane 0 at s = 400
    assert hot_bins(g)[0, LEFT] == -1


def test_barrier_ahead_on_lane_0():
    # AV in the acceleration lane at 150, 25 m/s; barrier at 200: gap 50
    #  uniform 50 / 25 = 2.0 -> bin 2
    #  slow: 1 s braking to 20 covers 22.5 m, 27.5 m left at 20 -> 1 + 1.375 = 2.375 -> bin 2
    #  fast: +3 to 30 takes 5/3 s and covers 45.833 m; 4.1667 m left at 30 m/s
    #        -> 5/3 + 0.13889 = 1.8056 -> bin 1
    snap = make_snapshot(dict(s=150, lane=0, speed=25, av=True))
    v = ttc_values(snap, ROAD, 0)
    np.testing.assert_allclose(v[:, CURRENT], [2.0, 2.375, 5 / 3 + (50 - 125 / 3 - 1.5 * 25 / 9) / 30])
    np.testing.assert_array_equal(hot_bins(ttc_grid(snap, ROAD, 0))[:, CURRENT], [2, 2, 1])
    assert (v[:, RIGHT] == 0).all()  # no lane -1
    assert np.isinf(v[:, LEFT]).all()  # lane 1 is empty
    # a lane-1 AV next to the acceleration lane sees the barrier in its right cell
    snap1 = make_snapshot(dict(s=150, lane=1, speed=25, av=True))
    assert ttc_values(snap1, ROAD, 0)[UNIFORM, RIGHT] == pytest.approx(2.0)
    # past the barrier / in the deceleration lane (no barrier): no threat from lane-0 ends
    snap2 = make_snapshot(dict(s=700, lane=0, speed=25, av=True))
    assert np.isinf(ttc_values(snap2, ROAD, 0)[:, CURRENT]).all()


def test_ramp_vehicle_counted_in_lane_0():
    # AV in lane 1 at 100 (rear 95), 25 m/s. Ramp vehicle mapped to lane 0 at 90 (front),
    # 30 m/s: gap 95 - 90 = 5, closing 5 -> 1 s (barrier: 100 / 25 = 4 s) -> bin 1.
    snap = make_snapshot(dict(s=100, lane=1, speed=25, av=True), dict(s=90, lane=0, speed=30))
    v = ttc_values(snap, ROAD, 0)
    assert v[UNIFORM, RIGHT] == pytest.approx(1.0)
    assert hot_bins(ttc_grid(snap, ROAD, 0))[UNIFORM, RIGHT] == 1
    # alongside (front at 98, overlaps [95, 100]) -> certain collision in that cell
    snap = make_snapshot(dict(s=100, lane=1, speed=25, av=True), dict(s=98, lane=0, speed=25))
    assert (ttc_values(snap, ROAD, 0)[:, RIGHT] == 0).all()


def test_circumstances_differ_for_follower_behind():
    # AV at 400 (rear 395) at 25; follower front at 370 at 30: gap 25
    #  uniform: 25 / 5 = 5.0 -> bin 5
    #  slow:    gap = 25 - 5 t - 2.5 t^2 -> 17.5 at t = 1, then 10 m/s closing
    #           -> 1 + 1.75 = 2.75 -> bin 2
    #  fast:    gap = 25 - 5 t + 1.5 t^2 has min 20.83 > 0 at t = 5/3, then opening -> none
    snap = make_snapshot(dict(s=400, lane=1, speed=25, av=True), dict(s=370, lane=1, speed=30))
    v = ttc_values(snap, ROAD, 0)
    np.testing.assert_allclose(v[:, CURRENT], [5.0, 2.75, INF])
    np.testing.assert_array_equal(hot_bins(ttc_grid(snap, ROAD, 0))[:, CURRENT], [5, 2, -1])


def test_static_obstacle_and_other_av_are_threats():
    # static obstacle ahead in lane 2 at 480 (rear 475): 75 / 25 = 3 s in the left cell;
    # an AV ahead in lane 1 at 425 (rear 420) at 15 m/s: 20 / 10 = 2 s in the current cell
    snap = make_snapshot(
        dict(s=400, lane=1, speed=25, av=True),
        dict(s=480, lane=2, speed=0, static=True),
        dict(s=425, lane=1, speed=15, av=True),
    )
    v = ttc_values(snap, ROAD, 0)
    assert v[UNIFORM, LEFT] == pytest.approx(3.0)
    assert v[UNIFORM, CURRENT] == pytest.approx(2.0)


def test_minimum_over_vehicles_in_cell():
    # two leaders: near one at 20 m/s (gap 35 -> 7 s), far stopped one (gap 95 -> 3.8 s)
    snap = make_snapshot(
        dict(s=400, lane=1, speed=25, av=True), dict(s=440, lane=1, speed=20), dict(s=500, lane=1, speed=0)
    )
    assert ttc_values(snap, ROAD, 0)[UNIFORM, CURRENT] == pytest.approx(95 / 25)


def test_batch_matches_single_and_bin_width():
    rng = np.random.default_rng(3)
    lanes, speeds = rng.integers(0, 3, 16), rng.uniform(15, 30, 16)
    vehicles = [dict(s=37.0 * i + 10, lane=int(lanes[i]), speed=float(speeds[i]), av=i % 2 == 0) for i in range(16)]
    snap = make_snapshot(*vehicles)
    avs = np.flatnonzero(snap.is_av)
    batch = ttc_observations(snap, ROAD, avs)
    assert batch.shape == (8, 3, 3, 10)
    for k, i in enumerate(avs):
        np.testing.assert_array_equal(batch[k], ttc_grid(snap, ROAD, int(i)))
    coarse = ttc_observations(snap, ROAD, avs, horizon=10.0, bin_width=2.0)
    assert coarse.shape == (8, 3, 3, 5)
    assert ttc_observations(snap, ROAD, []).shape == (0, 3, 3, 10)


def test_encode_ttc():
    t = np.array([0.0, 0.99, 1.0, 9.99, 10.0, INF, 4.5])
    g = encode_ttc(t, horizon=10.0, bin_width=1.0)
    assert g.shape == (7, 10) and g.dtype == np.float32
    np.testing.assert_array_equal(hot_bins(g), [0, 0, 1, 9, -1, -1, 4])
    g2 = encode_ttc(t, horizon=10.0, bin_width=2.0)
    np.testing.assert_array_equal(hot_bins(g2), [0, 0, 0, 4, -1, -1, 2])


def test_route_features_by_hand():
    from ttc_sumo.observations.route_features import ROUTE_FEATURES, route_features

    # accel lane [300, 450] ends in a barrier at 450; deceleration lane [750, 900]
    road = Road(
        np.array([[100.0, 450.0], [750.0, 1000.0]]),
        np.array([450.0]),
        np.array([20.0, 25.0, 30.0]),
        adjacent=np.array([[300.0, 450.0], [750.0, 900.0]]),
    )
    s = np.array([350.0, 350.0, 800.0, 950.0])
    lane = np.array([0, 2, 0, 1])
    f = route_features(s, lane, road, scale=1000.0)
    assert f.shape == (4, len(ROUTE_FEATURES)) and f.dtype == np.float32
    # ramp AV in the acceleration lane: 400 m to the diverge, 550 m to the exit's end, 100 m to the barrier
    np.testing.assert_allclose(f[0], [0.4, 0.55, 1, 0, 0, 1, 0.1])
    # main left lane beside it: not in the acceleration lane
    np.testing.assert_allclose(f[1], [0.4, 0.55, 0, 0, 1, 0, 0])
    # in the deceleration lane: past the diverge, 100 m to its end
    np.testing.assert_allclose(f[2], [0.0, 0.1, 1, 0, 0, 0, 0])
    # past the exit in a main lane
    np.testing.assert_allclose(f[3], [0.0, 0.0, 0, 1, 0, 0, 0])


@pytest.mark.sumo
def test_ttc_goal_observation_is_the_ttc_grid_plus_route_features(make_env):
    from gymnasium.utils.env_checker import check_env

    from ttc_sumo.envs.gym_env import RampMergeGymEnv

    env = make_env("simple", obs="ttc_goal")
    obs, _ = env.reset(seed=4)
    assert env.observation_space("av_0").shape == (97,)
    env_ttc = None
    for a, o in obs.items():
        assert env.observation_space(a).contains(o)
        grid = o[:90].reshape(3, 3, 10)
        assert np.all(grid.sum(axis=-1) <= 1)  # one-hot rows, as the ttc observation
        assert o[90 + 2 : 90 + 5].sum() == 1  # one road lane
    env.close()
    env_ttc = make_env("simple", obs="ttc")
    obs_ttc, _ = env_ttc.reset(seed=4)
    for a in obs:
        np.testing.assert_array_equal(obs[a][:90], obs_ttc[a].reshape(-1))
    env_ttc.close()
    gym_env = RampMergeGymEnv("single", obs="ttc_goal")
    try:
        check_env(gym_env, skip_render_check=True)
    finally:
        gym_env.close()
