"""The optimised TTC observation and safety check give exactly the results of the reference.

``ttc_reference`` is a frozen copy of ``ttc_reference.ttc``, ``ttc_observation`` and
``scs`` as they were before the numba kernels (plain numpy, one vehicle pair per array
element). Here both run on a few hundred random scenes (seeded): random lanes, positions,
speeds, static obstacles, AVs with target indices, a barrier, random proposed actions,
and speeds/positions from small grids so that exact ties (equal speeds, equal TTCs of
several actions, overlaps) happen often.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ttc_reference import scs as ref_scs
from ttc_reference import ttc_observation as ref_obs
from ttc_sumo.observations import ttc_grid as new_obs
from ttc_sumo.road.geometry import Road
from ttc_sumo.safety import scs as new_scs
from ttc_sumo.state.actions import N_ACTIONS
from ttc_sumo.state.snapshot import TrafficSnapshot

N_SCENES = 300
TARGET_SPEEDS = np.array([20.0, 25.0, 30.0])
ROADS = (
    # Acceleration lane [0, 200] ending in a barrier; deceleration lane [600, 800] (no barrier).
    Road(np.array([[0.0, 200.0], [600.0, 800.0]]), np.array([200.0]), TARGET_SPEEDS),
    Road(np.array([[50.0, 150.0]]), np.array([150.0]), np.array([15.0, 22.0, 27.0, 33.0])),
    # Main road only: lane 0 never exists, no barrier.
    Road(np.zeros((0, 2)), np.zeros(0), TARGET_SPEEDS),
    # Two barriers (both count when ahead of the ego).
    Road(np.array([[0.0, 120.0], [300.0, 420.0]]), np.array([120.0, 420.0]), TARGET_SPEEDS),
)


def random_scene(rng: np.random.Generator) -> tuple[TrafficSnapshot, Road]:
    road = ROADS[rng.integers(len(ROADS))]
    n = int(rng.integers(5, 21))
    span = float(rng.choice([120.0, 250.0, 500.0]))
    if rng.random() < 0.5:
        s = rng.integers(0, int(span) // 2, n) * 2.0  # a 2 m grid: ties and exact touching
    else:
        s = rng.uniform(-20.0, span, n)
    lane = rng.integers(0, 3, n)
    speed = np.where(
        rng.random(n) < 0.4, rng.choice([0.0, 15.0, 20.0, 22.0, 25.0, 27.0, 30.0, 33.0], n), rng.uniform(0.0, 35.0, n)
    )
    is_static = rng.random(n) < 0.12
    speed = np.where(is_static & (rng.random(n) < 0.7), 0.0, speed)  # some static ones report a speed
    is_av = (rng.random(n) < 0.45) & ~is_static
    if not is_av.any():
        is_av[rng.integers(n)] = True
    is_av &= rng.random(n) < 0.97  # rarely an AV-less scene... then observe background vehicles
    target = np.where(is_av, rng.integers(-1, len(road.target_speeds) + 1, n), -1)
    snap = TrafficSnapshot(
        ids=tuple(f"v{i}" for i in range(n)),
        s=s.astype(float),
        lane=lane.astype(np.int64),
        speed=speed.astype(float),
        length=rng.choice([4.0, 5.0, 5.0, 7.5, 12.0], n),
        accel=rng.choice([1.5, 2.6, 3.0, 4.0], n),
        decel=rng.choice([2.0, 4.5, 5.0, 7.5], n),
        max_speed=rng.choice([25.0, 33.0, 35.0, 40.0], n),
        is_av=is_av,
        is_static=is_static,
        target_index=target.astype(np.int64),
    )
    return snap, road


def scenes():
    rng = np.random.default_rng(20240607)
    out = []
    for _ in range(N_SCENES):
        snap, road = random_scene(rng)
        n = len(snap)
        avs = np.flatnonzero(snap.is_av)
        if avs.size == 0:
            avs = rng.choice(n, size=min(3, n), replace=False)
        # Observation egos: the AVs in random order, sometimes plus a background vehicle.
        ego = rng.permutation(avs)
        if rng.random() < 0.2:
            ego = np.append(ego, rng.integers(n))
        # Proposed actions: every AV (random insertion order), sometimes only a subset.
        who = rng.permutation(avs)
        if rng.random() < 0.2 and who.size > 1:
            who = who[: rng.integers(1, who.size)]
        proposed = {int(i): int(rng.integers(N_ACTIONS)) for i in who}
        out.append((snap, road, ego, proposed))
    return out


SCENES = scenes()


def close(a: float, b: float) -> bool:
    return a == b or (math.isfinite(a) and math.isfinite(b) and abs(a - b) <= 1e-9 * max(abs(a), abs(b)))


def assert_same_result(new, ref) -> None:
    assert new.executed == ref.executed
    assert new.order == ref.order
    assert [(r.av_index, r.proposed, r.chosen) for r in new.replacements] == [
        (r.av_index, r.proposed, r.chosen) for r in ref.replacements
    ]
    for a, b in zip(new.replacements, ref.replacements, strict=True):
        assert close(a.ttc_before, b.ttc_before) and close(a.ttc_after, b.ttc_after), (a, b)
    for mine, theirs in ((new.ttc, ref.ttc), (new.initial_ttc, ref.initial_ttc)):
        assert list(mine) == list(theirs)
        assert all(close(mine[i], theirs[i]) for i in theirs), (mine, theirs)


def test_scenes_exercise_the_interesting_cases():
    """The random scenes are not trivial: replacements, TTC 0, finite and infinite TTCs."""
    res = [ref_scs.SafetyCheck(3.0).check(s, r, p) for s, r, _, p in SCENES]
    ttcs = np.array([t for x in res for t in x.initial_ttc.values()])
    assert sum(len(x.replacements) for x in res) > 100
    assert (ttcs == 0).sum() > 50 and np.isinf(ttcs).sum() > 50 and ((ttcs > 0) & (ttcs < 10)).sum() > 100
    obs = np.concatenate([ref_obs.ttc_observations(s, r, e) for s, r, e, _ in SCENES])
    hot = obs.any(axis=-1)
    assert 0.2 < hot.mean() < 0.9


@pytest.mark.parametrize(("horizon", "bin_width"), [(10.0, 1.0), (6.0, 0.5), (8.0, 3.0)])
def test_observations_identical(horizon, bin_width):
    for snap, road, ego, _ in SCENES:
        new = new_obs.ttc_observations(snap, road, ego, horizon, bin_width)
        ref = ref_obs.ttc_observations(snap, road, ego, horizon, bin_width)
        assert new.dtype == ref.dtype and np.array_equal(new, ref)


def test_raw_ttc_values_identical():
    for snap, road, ego, _ in SCENES:
        new = new_obs.ttc_values_many(snap, road, ego, 10.0)
        ref = ref_obs.ttc_values_many(snap, road, ego, 10.0)
        assert np.array_equal(new, ref)  # bit for bit, inf included
        i = int(ego[0])
        assert np.array_equal(new_obs.ttc_values(snap, road, i), ref_obs.ttc_values(snap, road, i))
        assert np.array_equal(new_obs.ttc_grid(snap, road, i), ref_obs.ttc_grid(snap, road, i))


def test_empty_inputs_identical():
    snap, road, _, _ = SCENES[0]
    for idx in ([], np.zeros(0, dtype=np.int64)):
        new, ref = new_obs.ttc_observations(snap, road, idx), ref_obs.ttc_observations(snap, road, idx)
        assert new.shape == ref.shape and new.dtype == ref.dtype
    assert vars(new_scs.SafetyCheck().check(snap, road, {})) == vars(ref_scs.SafetyCheck().check(snap, road, {}))


@pytest.mark.parametrize("threshold", [1.0, 3.0, 9.0])
def test_safety_check_identical(threshold):
    for snap, road, _, proposed in SCENES:
        new = new_scs.SafetyCheck(threshold).check(snap, road, proposed)
        ref = ref_scs.SafetyCheck(threshold).check(snap, road, proposed)
        assert_same_result(new, ref)


def test_safety_check_other_horizon_identical():
    for snap, road, _, proposed in SCENES[:100]:
        assert_same_result(
            new_scs.SafetyCheck(4.0, horizon=6.0).check(snap, road, proposed),
            ref_scs.SafetyCheck(4.0, horizon=6.0).check(snap, road, proposed),
        )


def test_plan_helpers_identical():
    for snap, road, _, proposed in SCENES[:100]:
        new_plans = {i: new_scs.plan_for_action(snap, road, i, a) for i, a in proposed.items()}
        ref_plans = {i: ref_scs.plan_for_action(snap, road, i, a) for i, a in proposed.items()}
        assert {i: vars(p) for i, p in new_plans.items()} == {i: vars(p) for i, p in ref_plans.items()}
        new_t, ref_t = new_scs.plans_ttc(snap, road, new_plans), ref_scs.plans_ttc(snap, road, ref_plans)
        assert list(new_t) == list(ref_t) and all(close(new_t[i], ref_t[i]) for i in ref_t)
        new_r = new_scs.NoSafety().check(snap, road, proposed)
        ref_r = ref_scs.NoSafety().check(snap, road, proposed)
        assert new_r.executed == ref_r.executed and new_r.order == ref_r.order
        assert all(close(new_r.ttc[i], ref_r.ttc[i]) for i in ref_r.ttc)
        i = next(iter(proposed))
        others_new = {j: p for j, p in new_plans.items() if j != i}
        others_ref = {j: p for j, p in ref_plans.items() if j != i}
        for a in range(N_ACTIONS):
            assert close(
                new_scs.action_ttc(snap, road, i, a, others_new), ref_scs.action_ttc(snap, road, i, a, others_ref)
            )


def test_strided_snapshot_columns_identical():
    """The env builds length/accel/decel/max_speed as columns of one (n, 6) array."""
    for snap, road, ego, proposed in SCENES[:40]:
        spec = np.stack([snap.length, snap.accel, snap.decel, snap.max_speed], axis=1)
        strided = TrafficSnapshot(
            **{**vars(snap), "length": spec[:, 0], "accel": spec[:, 1], "decel": spec[:, 2], "max_speed": spec[:, 3]}
        )
        assert not strided.length.flags.c_contiguous
        assert np.array_equal(new_obs.ttc_observations(strided, road, ego), ref_obs.ttc_observations(snap, road, ego))
        assert_same_result(
            new_scs.SafetyCheck(3.0).check(strided, road, proposed),
            ref_scs.SafetyCheck(3.0).check(snap, road, proposed),
        )
