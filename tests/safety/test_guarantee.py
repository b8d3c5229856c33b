"""The shield's guarantee: its worst-case model, the premises the env enforces, the monitor, the
induction base, liveness, counting, and V2V faults -- hand-worked numbers and real SUMO.

Numbers (dt = 0.1 s, SUMO's Euler braking distance ``brake_gap(v, b) = dt (n v - b dt n (n + 1) / 2)``
with ``n = int(v / (b dt))``): brake_gap(25, 4.5) = 68.2 m, brake_gap(25, 9) = 0.1 (27 * 25 -
0.9 * 27 * 28 / 2) = 33.48 m. An AV at 25 m/s behind a car at 25 m/s that may brake at 9 (its
emergencyDecel) needs a bumper gap above 68.2 - 33.48 + 0.5 = 35.22 m; behind an AV (4.5) only
the margin.
"""

from __future__ import annotations

from collections.abc import Callable

import libsumo
import numpy as np
import pytest

from tests.helpers import tiny_scenario_dict
from tests.snapshots import make_snapshot
from ttc_sumo.kernels.failsafe import brake_gap, braking_min_gap, failsafe_start_speeds, failsafe_step
from ttc_sumo.road.geometry import Road
from ttc_sumo.road.scenario import V2V, ScenarioError
from ttc_sumo.safety.scs import SafetyCheck
from ttc_sumo.safety.shield import Shield
from ttc_sumo.safety.v2v import Broadcasts, V2VChannel
from ttc_sumo.safety.worst_case import lane_change_headway, worst_braking
from ttc_sumo.state.actions import BRAKE, Action
from ttc_sumo.viz.report import read_collisions

pytestmark = pytest.mark.sumo
DT, MARGIN = 0.1, 0.5
LEFT, IDLE, RIGHT, FASTER, SLOWER = (int(a) for a in Action)
ROAD = Road(np.zeros((0, 2)), np.zeros(0), np.array([20.0, 25.0, 30.0]))


def test_the_worst_case_numbers_by_hand():
    assert brake_gap(25.0, 9.0, DT, 0.0) == pytest.approx(33.48)
    need = brake_gap(25.0, 4.5, DT, 0.0) - brake_gap(25.0, 9.0, DT, 0.0)  # 34.72
    # behind a car that may brake at 9: the fail-safe's smallest gap is the gap minus 34.72 m
    assert braking_min_gap(0.0, 25.0, 4.5, 35.3, 25.0, 9.0, False, DT) == pytest.approx(35.3 - need)
    # behind an AV (bounded at 4.5) the gap never shrinks: the smallest is the gap itself
    assert braking_min_gap(0.0, 25.0, 4.5, 0.6, 25.0, 4.5, False, DT) == pytest.approx(0.6)
    assert worst_braking(4.5, 9.0, bounded=False) == 9.0
    assert worst_braking(4.5, 9.0, bounded=True) == 4.5
    assert worst_braking(4.5, 3.0, bounded=False) == 4.5  # SUMO brakes at decel at least


def test_the_lane_change_headway_makes_sumos_gap_cover_the_fail_safe():
    tau = lane_change_headway(30.0, 4.5, 2.5, (40.0, 4.5, 9.0), DT, MARGIN)
    assert 2.5 < tau < 3.2  # covers an AV at 30 behind a cutter at 40 (need 11.6 m, SUMO's gap 30 tau - 75)
    for v, vl in ((30.0, 40.0), (25.0, 25.0), (20.0, 35.0), (10.0, 12.0)):
        need = max(0.0, brake_gap(v, 4.5, DT, 0.0) - brake_gap(vl, 9.0, DT, 0.0)) + MARGIN
        granted = 2.5 + max(0.0, brake_gap(v, 4.5, DT, tau) - brake_gap(vl, 4.5, DT, 0.0))
        assert granted >= need - 1e-9
    assert lane_change_headway(30.0, 4.5, 2.5, (40.0, 4.5, 4.5), DT, MARGIN) == pytest.approx(1.0)


def _one_lane(gap: float, v: float, vl: float, worst: float) -> tuple:
    s = np.array([100.0, 100.0 + gap + 5.0])
    return s, np.array([1, 1]), np.array([v, vl]), np.full(2, 5.0), np.array([4.5, worst]), np.zeros(2, dtype=bool)


def _step_args() -> tuple:
    """failsafe_step's arguments after the vehicle columns, for one AV: accel 2.6, decel 4.5,
    desired 25 m/s, minGap 2.5, both vehicles' accel 2.6; no barrier (clearance 1 m), the margin."""
    return (
        np.array([2.6]),
        np.array([4.5]),
        np.array([25.0]),
        np.array([2.5]),
        np.full(2, 2.6),
        -np.inf,
        1.0,
        DT,
        MARGIN,
        0.001,
    )


def test_failsafe_step_brakes_exactly_enough_behind_a_car_that_may_brake_at_9():
    s, lane, speed, length, worst, static = _one_lane(36.0, 25.0, 25.0, 9.0)
    args = _step_args()
    leader, gap, safe, block = failsafe_step(np.array([0]), s, lane, speed, length, worst, static, ~static, *args)
    assert leader[0] == 1 and gap[0] == pytest.approx(36.0 - 34.72)
    # keeping 25 m/s for a step would leave 36 + 24.1 * 0.1 - 2.5 - ... below the margin: it brakes a bit
    assert 24.55 <= safe[0] < 25.0
    v1 = safe[0]
    l1 = 25.0 - 0.9
    assert braking_min_gap(100.0 + v1 * DT, v1, 4.5, 136.0 + l1 * DT, l1, 9.0, False, DT) > MARGIN - 1e-6
    assert not block.any()


def test_a_car_alongside_ahead_may_not_cut_in_where_it_breaks_the_fail_safe():
    # the AV at 25 m/s in lane 1; a car in lane 2 at 25 m/s, 20 m ahead: in lane 1 it would need 35.22 m
    s = np.array([100.0, 125.0])
    args = _step_args()
    common = (np.full(2, 5.0), np.array([4.5, 9.0]), np.zeros(2, dtype=bool), np.array([False, True]))
    *_, block = failsafe_step(np.array([0]), s, np.array([1, 2]), np.array([25.0, 25.0]), *common, *args)
    assert block.tolist() == [False, True]
    far = np.array([100.0, 145.0])  # 40 m ahead: its change would keep the fail-safe
    *_, block = failsafe_step(np.array([0]), far, np.array([1, 2]), np.array([25.0, 25.0]), *common, *args)
    assert not block.any()
    # alongside (its rear 2.4 m behind the AV's front after the step, within the AV's minGap of
    # 2.5): SUMO's own lane changer refuses that change, so it is not held (it may change away)
    beside = np.array([100.0, 107.4 - 0.1])
    *_, block = failsafe_step(np.array([0]), beside, np.array([1, 2]), np.array([25.0, 25.0]), *common, *args)
    assert not block.any()


def test_a_queue_beside_waiting_ramp_avs_is_not_held_for_ever():
    # hard/obstacle_at_merge seed 7300001 at 60 s: three ramp AVs stand at the end of the
    # acceleration lane (lane 0); beside them in lane 1 three cars stand behind the obstacle 10 m
    # into the main road, overlapping the AVs. Held (their change "would break" an AV's fail-safe)
    # they never moved left, nor could the AVs merge: all timed out. Now none is held.
    s = np.array([436.6, 442.1, 447.6, 445.0, 437.5, 452.5, 460.0])
    lane = np.array([0, 0, 0, 1, 1, 1, 1])
    n = s.size
    static = np.array([False] * 6 + [True])
    args = (
        np.full(3, 2.6),
        np.full(3, 4.5),
        np.zeros(3),
        np.full(3, 2.5),
        np.full(n, 2.6),
        450.0,
        1.0,
        DT,
        MARGIN,
        1e-3,
    )
    worst = np.array([4.5, 4.5, 4.5, 9.0, 9.0, 9.0, 0.0])
    changer = np.array([False, False, False, True, True, True, False])
    *_, block = failsafe_step(np.arange(3), s, lane, np.zeros(n), np.full(n, 5.0), worst, static, changer, *args)
    assert not block.any()


def test_the_induction_base_lowers_a_start_speed_front_to_back():
    # car at 25 (may brake at 9), 12 m ahead of AV 1, which is 10 m ahead of AV 0: both AVs at 25
    s = np.array([0.0, 15.0, 32.0])
    speed = np.array([25.0, 25.0, 25.0])
    out = failsafe_start_speeds(
        np.array([0, 1]), s, np.ones(3, dtype=np.int64), speed, np.full(3, 5.0), np.array([4.5, 4.5, 9.0]),
        np.zeros(3, dtype=bool), np.full(3, 4.5), np.full(2, np.inf), DT, MARGIN, 0.001,
    )  # fmt: skip
    # AV 1 (12 m bumper gap to the car): v^2 / 9 - 33.48 < 11.5 -> about 20.1 m/s
    assert 19.5 < out[1] < 20.5
    assert braking_min_gap(15.0, out[1], 4.5, 27.0, 25.0, 9.0, False, DT) > MARGIN
    # AV 0 behind AV 1 (an AV: bounded at 4.5) keeps 25 only if 10 m covers it at AV 1's new speed
    assert braking_min_gap(0.0, out[0], 4.5, 10.0, out[1], 4.5, False, DT) > MARGIN
    standing = failsafe_start_speeds(
        np.array([0]), np.array([0.0, 5.3]), np.ones(2, dtype=np.int64), np.array([10.0, 0.0]), np.full(2, 5.0),
        np.array([4.5, 0.0]), np.array([False, True]), np.full(2, 4.5), np.array([np.inf]), DT, MARGIN, 0.001,
    )  # fmt: skip
    assert standing[0] == -1.0  # 0.3 m behind an obstacle: no fail-safe even standing


def test_invariant_holds_on_random_scenes_where_everyone_keeps_the_worst_case_model():
    """Property: a lane of AVs behind a free leader (a car braking at up to 9, an AV at up to 4.5,
    or an obstacle), all starting fail-safe; for 100 steps the leader brakes or speeds up anyhow
    within its bounds while the AVs follow :func:`failsafe_step`: no AV ever loses its fail-safe."""
    rng = np.random.default_rng(11)
    checked = 0
    for _ in range(200):
        n = int(rng.integers(2, 6))
        gaps = rng.uniform(0.6, 40.0, n - 1)
        s = 300.0 - np.concatenate([[0.0], np.cumsum(gaps + 5.0)])
        speed = rng.uniform(0, 30, n)
        kind = rng.choice(["car", "av", "obstacle"])
        worst = np.full(n, 4.5)
        worst[0] = {"car": 9.0, "av": 4.5, "obstacle": 0.0}[kind]
        static = np.zeros(n, dtype=bool)
        static[0] = kind == "obstacle"
        speed[0] = 0.0 if static[0] else speed[0]
        ego = np.arange(1, n)
        length, lane, ones = np.full(n, 5.0), np.ones(n, dtype=np.int64), np.ones(n - 1)
        start = failsafe_start_speeds(
            ego, s, lane, speed, length, worst, static, np.full(n, 4.5), ones * np.inf, DT, MARGIN, 1e-3
        )
        if (start < 0).any():
            continue
        checked += 1
        speed[ego] = start
        for _ in range(100):
            desired = np.minimum(speed[ego] + 0.26, 30.0)
            _, gap, safe, _ = failsafe_step(
                ego, s, lane, speed, length, worst, static, np.zeros(n, dtype=bool), ones * 2.6, ones * 4.5, desired,
                ones * 2.5, np.full(n, 2.6), -np.inf, 1.0, DT, MARGIN, 1e-3,
            )  # fmt: skip
            assert (gap > MARGIN - 1e-6).all()
            lead = 0.0 if static[0] else max(speed[0] + rng.uniform(-worst[0], 2.6) * DT, 0.0)
            speed = np.concatenate([[lead], safe])
            s = s + speed * DT
    assert checked > 150


def _step_hook(env, each: Callable[[float], None]) -> None:
    """Run ``each(seconds into the episode)`` after every SUMO step of ``env``."""
    orig = env.sim.step

    def step():
        pairs = orig()
        each(env.sim.time - env._episode.t0)
        return pairs

    env.sim.step = step


def _follow_scene(make_env, decel_of_leader: float, gap: float = 60.0):
    """An AV at 25 m/s ``gap`` m behind a car at 25 m/s on the tiny road, the AV asking FASTER;
    after 3 s the car brakes at ``decel_of_leader`` (forced through libsumo, as SUMO may)."""
    sc = tiny_scenario_dict(autonomous={"main": 1, "ramp": 0}, environmental={"main": 1, "ramp": 0}, time_limit=12.0)
    sc["network"] = {**sc["network"], "upstream_length": 400.0}
    env = make_env(sc, obs="ttc", safety="shield")
    placements = [
        {"kind": "av", "origin": "main", "lane": 0, "pos": 20.0, "speed": 25.0},
        {"kind": "env", "origin": "main", "lane": 0, "pos": 20.0 + gap + 5.0, "speed": 25.0},
    ]
    env.reset(seed=1, options={"placements": placements})
    seen: dict[str, list[float]] = {"lead": []}

    def force(t: float) -> None:
        if "env_0" not in libsumo.vehicle.getIDList():
            return
        v = libsumo.vehicle.getSpeed("env_0")
        seen["lead"].append(v)
        if t >= 3.0:
            libsumo.vehicle.setSpeedMode("env_0", 0)
            libsumo.vehicle.setSpeed("env_0", max(v - decel_of_leader * DT, 0.0))

    _step_hook(env, force)
    while env.agents:
        env.step({"av_0": FASTER})
    lead = np.array(seen["lead"])
    return env, float(np.max(-np.diff(lead)) / DT)


def test_a_leader_braking_at_5_6_harder_than_its_decel_keeps_the_invariant(make_env):
    env, hardest = _follow_scene(make_env, 5.6)
    assert hardest == pytest.approx(5.6, abs=0.01)  # more than its decel 4.5: the old premise broke here
    assert env.metrics.invariant_violations == 0 and env.metrics.collisions == 0


def test_a_leader_braking_beyond_its_emergency_decel_is_caught_and_named(make_env):
    env, hardest = _follow_scene(make_env, 20.0)
    assert hardest > 9.0
    causes = {v.cause for v in env._episode.supervision.violations}
    assert env.metrics.invariant_violations >= 1 and causes == {"leader_braking"}


def test_an_idm_car_that_would_brake_hard_after_its_start_starts_slower(make_env):
    # env_0 is placed 7 m (bumpers) behind env_1 and 12 m/s faster: IDM would brake it at up to
    # 9 m/s^2 at once (the old start; 46 % of random hard episodes had a leader braking beyond its
    # decel). The induction base settles every start, the background's too: env_0 starts slow enough
    # to stop behind env_1 braking at its worst, so nobody needs more than its decel.
    sc = tiny_scenario_dict(
        autonomous={"main": 1, "ramp": 0}, environmental={"main": 2, "ramp": 0, "model": "idm"}, time_limit=6.0
    )
    sc["network"] = {**sc["network"], "upstream_length": 300.0}
    env = make_env(sc, obs="ttc", safety="shield")
    placements = [
        {"kind": "av", "origin": "main", "lane": 0, "pos": 60.0, "speed": 30.0},
        {"kind": "env", "origin": "main", "lane": 0, "pos": 100.0, "speed": 30.0},
        {"kind": "env", "origin": "main", "lane": 0, "pos": 112.0, "speed": 18.0},
    ]
    env.reset(seed=2, options={"placements": placements})
    start = env.vehicle_states()
    v0 = {vid: start["speed"][k] for k, vid in enumerate(start["ids"])}
    # env_0, 7 m behind env_1 (18 m/s, may brake at 9): brake_gap(v, 4.5) - brake_gap(18, 9) =
    # brake_gap(v, 4.5) - 17.1 < 7 - 0.5, so brake_gap(v, 4.5) < 23.6: v = 14.79 (brake_gap 23.6)
    assert 14.7 < v0["env_0"] < 14.8 and v0["env_1"] == 18.0 and v0["av_0"] < 30.0
    decels: list[float] = []
    last: dict[str, float] = {}

    def watch(t: float) -> None:
        if "env_0" in libsumo.vehicle.getIDList():
            v = libsumo.vehicle.getSpeed("env_0")
            if "v" in last:
                decels.append((last["v"] - v) / DT)
            last["v"] = v

    _step_hook(env, watch)
    while env.agents:
        env.step({"av_0": FASTER})
    assert max(decels) <= 4.5
    assert env.metrics.invariant_violations == 0 and env.metrics.collisions == 0


def _exit_script(env) -> dict[str, int]:
    """Right main lane -> exit lane where it can, else keep going."""
    acts = {}
    for a in env.agents:
        lane = env._readings.lane_of(a) or ""
        acts[a] = RIGHT if lane.startswith("decel_1") else IDLE
    return acts


def test_an_arrived_av_is_never_braked_harder_than_its_decel(make_env):
    # two AVs at 30 m/s take the exit, 10 m apart; the off-ramp's limit is 25 m/s and SUMO drives
    # them once they arrive: it may brake them at their emergencyDecel (9; measured up to 8.6 on
    # hard) unless the env bounds it at their decel, as it does under the shield
    sc = tiny_scenario_dict(autonomous={"main": 2, "ramp": 0}, environmental={"main": 0, "ramp": 0})
    placements = [
        {"kind": "av", "origin": "main", "lane": 0, "pos": 45.0, "speed": 30.0},
        {"kind": "av", "origin": "main", "lane": 0, "pos": 30.0, "speed": 30.0},
    ]
    for layer, bound in (("none", 9.0), ("shield", 4.5)):
        env = make_env(sc, obs="ttc", safety=layer)
        env.reset(seed=3, options={"placements": placements})
        assert libsumo.vehicle.getEmergencyDecel("av_1") == bound
        last: dict[str, float] = {}
        decels: list[float] = []

        def watch(t: float, last=last, decels=decels) -> None:
            for vid in ("av_0", "av_1"):
                if vid in libsumo.vehicle.getIDList() and libsumo.vehicle.getRoadID(vid) == "offramp":
                    v = libsumo.vehicle.getSpeed(vid)
                    if vid in last:
                        decels.append((last[vid] - v) / DT)
                    last[vid] = v

        _step_hook(env, watch)
        while env.agents:
            env.step(_exit_script(env))
        assert env.metrics.arrivals == 2 and env.metrics.collisions == 0
        if layer == "shield":
            assert env.metrics.invariant_violations == 0
            assert max(decels) <= 4.5 + 1e-6
        env.close()


def test_an_av_leaving_the_exit_lane_at_its_end_is_not_stopped_dead(make_env):
    # decisions every step: the AV in the exit lane turns left when its front is 1.5 m before the end
    sc = tiny_scenario_dict(
        autonomous={"main": 1, "ramp": 0}, environmental={"main": 0, "ramp": 0}, decision_period=0.1
    )
    env = make_env(sc, obs="ttc", safety="none")
    env.reset(seed=4, options={"placements": [{"kind": "av", "origin": "main", "lane": 0, "pos": 60.0, "speed": 20.0}]})
    speeds = []
    while env.agents:
        lane = env._readings.lane_of("av_0") or ""
        pos = float(env._readings.pos[env._readings.index["av_0"]])
        length = env.lane_map.lanes[lane].length if lane else 0.0
        act = LEFT if lane == "decel_0" and length - pos < 1.5 else _exit_script(env)["av_0"]
        speeds.append(env._readings.speed_of("av_0"))
        env.step({"av_0": act})
    # the move came first and carried it onto the off-ramp: it arrived, at speed
    assert env.metrics.arrivals + env.metrics.missed == 1 and env.metrics.collisions == 0
    assert min(speeds[1:]) > 15.0


def test_a_crash_of_an_av_that_already_arrived_is_counted_like_sumo_reports_it(make_env, tmp_path):
    # av_0 arrives; then (forced) it stops dead on the off-ramp and av_1, with no layer, runs into it
    sc = tiny_scenario_dict(autonomous={"main": 2, "ramp": 0}, environmental={"main": 0, "ramp": 0})
    env = make_env(sc, obs="ttc", safety="none", sumo_output=tmp_path)
    placements = [
        {"kind": "av", "origin": "main", "lane": 0, "pos": 70.0, "speed": 30.0},
        {"kind": "av", "origin": "main", "lane": 0, "pos": 30.0, "speed": 30.0},
    ]
    env.reset(seed=5, options={"placements": placements})

    def stop_arrived(t: float) -> None:
        if "av_0" in libsumo.vehicle.getIDList() and libsumo.vehicle.getRoadID("av_0") == "offramp":
            libsumo.vehicle.setSpeedMode("av_0", 0)
            libsumo.vehicle.setSpeed("av_0", 0.0)

    _step_hook(env, stop_arrived)
    while env.agents:
        env.step(_exit_script(env))
    m = env.metrics
    env.close()
    reported = {
        v for c in read_collisions(tmp_path / "episode_0" / "collisions.xml") for v in (c["collider"], c["victim"])
    }
    assert reported == {"av_0", "av_1"}
    assert m.collisions == 2 and m.arrivals == 1  # av_0 arrived, then crashed: counted in both


def test_an_av_standing_half_a_metre_behind_the_obstacle_gets_out(make_env):
    # av_0 stands 0.52 m behind the obstacle (just outside the 0.5 m margin, where the shield
    # stops AVs); every change out starts with a step still in its lane, which moves it 2.6 cm
    # closer: within the margin, short of contact. Checking that step against the margin (as the
    # shield did) left it there for ever (all 22 hard timeouts in 1500 episodes).
    sc = tiny_scenario_dict(
        autonomous={"main": 1, "ramp": 0},
        environmental={"main": 0, "ramp": 0},
        obstacles=[{"lane": 0, "position": 60.0}],
    )
    env = make_env(sc, obs="ttc", safety="shield")
    env.reset(seed=6, options={"placements": [{"kind": "av", "origin": "main", "lane": 0, "pos": 20.0, "speed": 20.0}]})
    libsumo.vehicle.moveTo("av_0", "main_0", 60.0 - 5.0 - 0.52)
    libsumo.vehicle.setSpeedMode("av_0", 0)
    libsumo.vehicle.setSpeed("av_0", 0.0)
    env.sim.step()
    env.sim.set_manual("av_0")
    env._read()
    r = env._readings
    assert r.speed_of("av_0") == 0.0
    assert r.s[r.index["obstacle_0"]] - 5.0 - r.s[r.index["av_0"]] == pytest.approx(0.52, abs=1e-3)
    _, _, _, _, infos = env.step({"av_0": LEFT})
    assert infos["av_0"]["executed_action"] == LEFT
    while env.agents:
        env.step({"av_0": IDLE})
    assert env.metrics.timeouts == 0 and env.metrics.collisions == 0 and env.metrics.invariant_violations == 0


def test_a_start_too_tight_for_any_fail_safe_is_refused_in_one_line(make_env):
    sc = tiny_scenario_dict(autonomous={"main": 1, "ramp": 0}, environmental={"main": 1, "ramp": 0})
    sc["spawn"] = {"min_spacing": 5.2}
    with pytest.raises(ScenarioError, match="spawn.min_spacing"):
        make_env(sc, obs="ttc", safety="shield")


def test_the_v2v_channel_is_seeded_and_late_messages_carry_old_actions():
    ch = V2VChannel(V2V(loss=0.3))
    ch.start(7)
    a = ch.broadcasts(("av_0", "av_1", "env_0", "av_2"), [0, 1, 3]).heard
    ch.start(7)
    b = ch.broadcasts(("av_0", "av_1", "env_0", "av_2"), [0, 1, 3]).heard
    assert (a == b).all() and a[2].sum() == 1  # same draws; env_0 hears nobody (only itself)
    many = np.mean([ch.broadcasts(("a", "b"), [0, 1]).heard[0, 1] for _ in range(4000)])
    assert many == pytest.approx(0.7, abs=0.03)
    late = V2VChannel(V2V(delay=2))
    late.start(1)
    late.record({"av_0": LEFT})
    late.record({"av_0": FASTER})
    assert late.broadcasts(("av_0", "av_1"), [0, 1]).stale == {0: LEFT}  # sent two decisions ago


def _dense(seed: int):
    rng = np.random.default_rng(seed)
    cars = [
        {
            "s": float(rng.uniform(0, 150)),
            "lane": int(rng.integers(1, 3)),
            "speed": float(rng.uniform(15, 30)),
            "av": k < 4,
            "ti": 1,
        }
        for k in range(8)
    ]
    return make_snapshot(*cars)


def test_the_scs_on_a_perfect_channel_per_receiver_equals_the_compiled_one():
    for seed in range(60):
        snap = _dense(seed)
        rng = np.random.default_rng(seed)
        prop = {i: int(rng.integers(5)) for i in range(4)}
        perfect = Broadcasts(np.ones((8, 8), dtype=bool))
        a = SafetyCheck(3.0).check(snap, ROAD, prop)
        b = SafetyCheck(3.0).check(snap, ROAD, prop, broadcasts=perfect)
        assert a.executed == b.executed and a.order == b.order


def test_the_shield_assumes_the_worst_of_an_av_it_did_not_hear():
    # av 0 at 25 m/s in lane 1; av 1 at 15 m/s in lane 2, 15 m ahead (bumpers): in lane 1 it would
    # need 68.2 - 24.3 + 0.5 m. Heard (it keeps its lane) av 0 may go on; not heard, it might change.
    snap = make_snapshot(
        {"s": 100.0, "lane": 1, "speed": 25.0, "av": True, "ti": 1, "decel": 4.5, "accel": 2.6},
        {"s": 120.0, "lane": 2, "speed": 15.0, "av": True, "ti": 0, "decel": 4.5, "accel": 2.6},
    )
    sh = Shield(DT, 10)
    heard = Broadcasts(np.ones((2, 2), dtype=bool))
    lost = Broadcasts(np.eye(2, dtype=bool))
    assert sh.check(snap, ROAD, {0: IDLE, 1: IDLE}, broadcasts=heard).executed[0] == IDLE
    assert sh.check(snap, ROAD, {0: IDLE, 1: IDLE}, broadcasts=lost).executed[0] in (SLOWER, BRAKE)
    late = Broadcasts(np.ones((2, 2), dtype=bool), {1: IDLE}, delay=1)  # late: no current plan either
    assert sh.check(snap, ROAD, {0: IDLE, 1: IDLE}, broadcasts=late).executed[0] in (SLOWER, BRAKE)


def test_two_avs_that_did_not_hear_each_other_never_change_into_one_lane_from_both_sides():
    # hard/v2v_loss_0.3 seed 7200005: av 6 (lane 0) and av 1 (lane 2), alongside, both changed into
    # lane 1 and touched side by side: each had left the other out ("its own shield keeps it out").
    # Alongside may be left out only by an ego that keeps its lane.
    road = Road(np.array([[0.0, 400.0]]), np.zeros(0), np.array([20.0, 25.0, 30.0]))
    snap = make_snapshot(
        {"s": 100.0, "lane": 0, "speed": 20.0, "av": True, "ti": 0, "decel": 4.5, "accel": 2.6},
        {"s": 101.0, "lane": 2, "speed": 20.0, "av": True, "ti": 0, "decel": 4.5, "accel": 2.6},
    )
    sh = Shield(DT, 10)
    prop = {0: LEFT, 1: RIGHT}
    heard = sh.check(snap, road, prop, broadcasts=Broadcasts(np.ones((2, 2), dtype=bool))).executed
    assert sorted(heard.values()) != [LEFT, RIGHT]  # heard: the second to resolve sees the first's plan
    lost = sh.check(snap, road, prop, broadcasts=Broadcasts(np.eye(2, dtype=bool))).executed
    assert lost[0] != LEFT and lost[1] != RIGHT
    # keeping their lanes, neither needs the other's plan: both drive on
    assert sh.check(snap, road, {0: IDLE, 1: IDLE}, broadcasts=Broadcasts(np.eye(2, dtype=bool))).executed == {
        0: IDLE,
        1: IDLE,
    }


@pytest.mark.slow
@pytest.mark.parametrize("v2v", [{"loss": 1.0}, {"loss": 0.3}, {"delay": 1}])
def test_random_avs_under_a_faulty_channel_keep_the_invariant(make_env, v2v):
    from tests.helpers import tiny_scenario_dict as tiny

    sc = tiny(autonomous={"main": 2, "ramp": 2}, environmental={"main": 3, "ramp": 1}, v2v=v2v)
    env = make_env(sc, obs="ttc", safety="shield")
    rng = np.random.default_rng(0)
    for seed in range(6):
        env.reset(seed=seed)
        while env.agents:
            env.step({a: int(rng.integers(5)) for a in env.agents})
        assert env.metrics.collisions == 0 and env.metrics.invariant_violations == 0


def test_a_missed_av_changing_lanes_is_handed_to_sumo_only_after_its_change(make_env):
    # hard/obstacle_left_lane seed 7100004: av_0 missed the exit while changing left at 140 m of
    # the deceleration lane; handed to SUMO before the step, SUMO's lane changer refused the change
    # (the target lane's leader on the next edge was closer than its secure gap) and av_5, admitted
    # into the lane av_0 was leaving, was hit alongside. Now it stays the policy's (lane-change
    # mode 0) through the first step, then goes to SUMO (its own modes), rerouted downstream.
    sc = tiny_scenario_dict(autonomous={"main": 1, "ramp": 0}, environmental={"main": 0, "ramp": 0})
    env = make_env(sc, obs="ttc", safety="shield")
    env.reset(seed=3, options={"placements": [{"kind": "av", "origin": "main", "lane": 1, "pos": 60.0, "speed": 20.0}]})
    while env.agents:
        lane = env._readings.lane_of("av_0") or ""
        left = env.lane_map.lanes[lane].length - float(env._readings.pos[env._readings.index["av_0"]])
        if lane == "decel_2" and left <= env._readings.speed_of("av_0") + 0.5 * 2.6 + 1.0:
            break  # it may reach the lane's end before the next decision: missed at this one
        env.step({"av_0": IDLE})
    assert env.agents == ["av_0"], "the AV did not reach the end of the deceleration lane's left lane"
    modes: list[tuple[str, int, int]] = []
    _step_hook(env, lambda t: modes.append((libsumo.vehicle.getLaneID("av_0"),
                                            libsumo.vehicle.getLaneChangeMode("av_0"),
                                            libsumo.vehicle.getSpeedMode("av_0"))))  # fmt: skip
    env.step({"av_0": RIGHT})
    assert env.metrics.missed == 1
    assert modes[0][:2] == ("decel_1", 0)  # changed in the first step, still the policy's
    assert modes[1][1:] == (1621, 31)  # then SUMO's
    assert libsumo.vehicle.getRoute("av_0")[-1] == "downstream"
