"""The fail-safe shield: hand-worked cases of its math, a property test, and real SUMO.

Numbers: dt = 0.1 s, decel 4.5 m/s^2 (0.45 m/s per step), accel 2.6 (0.26 m/s per step).
SUMO's Euler braking distance from v is brake_gap(v) = dt (n v - 0.45 n (n + 1) / 2) with
n = int(v / 0.45): brake_gap(20) = 0.1 (44 * 20 - 0.45 * 44 * 45 / 2) = 43.45 m,
brake_gap(25) = 0.1 (55 * 25 - 0.45 * 55 * 56 / 2) = 68.2 m.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from lxml import etree

from tests.helpers import blocked_obstacle_case, tiny_scenario_dict
from tests.snapshots import make_snapshot
from ttc_sumo.envs.infos import OUTCOMES, SCS_KINDS
from ttc_sumo.kernels.failsafe import (
    brake_gap,
    braking_min_gap,
    idm_secure_gap,
    max_safe_speed,
    next_speed,
    secure_gap,
)
from ttc_sumo.road.geometry import Road
from ttc_sumo.road.scenario import load_scenario
from ttc_sumo.road.traffic import write_route_file
from ttc_sumo.safety.base import StepView
from ttc_sumo.safety.scs import SafetyCheck
from ttc_sumo.safety.shield import Shield
from ttc_sumo.sim.simulation import SumoSimulation
from ttc_sumo.state.actions import BRAKE, Action

DT, DECEL, ACCEL = 0.1, 4.5, 2.6
MARGIN = 0.5
# acceleration lane [300, 450] ends in a barrier; deceleration lane [750, 900]
ROAD = Road(
    np.array([[100.0, 450.0], [750.0, 1000.0]]),
    np.array([450.0]),
    np.array([20.0, 25.0, 30.0]),
    adjacent=np.array([[300.0, 450.0], [750.0, 900.0]]),
)
LEFT, IDLE, RIGHT, FASTER, SLOWER = (int(a) for a in Action)


def car(**kw) -> dict:
    return {"accel": ACCEL, "decel": DECEL, **kw}


def shield() -> Shield:
    return Shield(DT, 10, margin=MARGIN, barrier_clearance=1.0)


def supervised(
    gap: float, v: float, desired: float, lead_speed: float, lead_worst: float, static: bool = False, b: float = DECEL
) -> float:
    """The shield's next speed for an ego in lane 1 whose leader is ``gap`` m ahead (bumpers)."""
    view = StepView(
        s=np.array([100.0, 100.0 + gap + 5.0]),
        lane=np.array([1, 1]),
        speed=np.array([v, 0.0 if static else lead_speed]),
        length=np.array([5.0, 5.0]),
        worst_decel=np.array([b, 0.0 if static else lead_worst]),
        is_static=np.array([False, static]),
        changer=np.array([False, not static]),
        ego=np.array([0]),
        accel=np.array([ACCEL]),
        decel=np.array([b]),
        desired=np.array([desired]),
        barrier=450.0,
        min_gap=np.array([2.5]),
        vehicle_accel=np.array([ACCEL, ACCEL]),
    )
    return float(shield().supervise(view).speeds[0])


def test_sumo_euler_kinematics_by_hand():
    assert brake_gap(20.0, DECEL, DT, 0.0) == pytest.approx(43.45)
    assert brake_gap(25.0, DECEL, DT, 0.0) == pytest.approx(68.2)
    assert brake_gap(20.0, DECEL, DT, 1.0) == pytest.approx(43.45 + 20.0)  # + speed * tau
    assert next_speed(20.0, 30.0, ACCEL, DECEL, DT) == pytest.approx(20.26)
    assert next_speed(20.0, 0.0, ACCEL, DECEL, DT) == pytest.approx(19.55)
    assert next_speed(0.2, 0.0, ACCEL, DECEL, DT) == 0.0
    # Krauss: max(0, brake_gap(v_f, b_f, tau) - brake_gap(v_l, max(b_f, b_l))) = 20 + 43.45 - 43.45
    assert secure_gap(20.0, 20.0, DECEL, DECEL, 1.0, DT) == pytest.approx(20.0)
    assert secure_gap(20.0, 30.0, DECEL, DECEL, 1.0, DT) == 0.0
    # IDM: v tau + v (v - v_l) / (2 sqrt(a b)) = 20 + 20 * 10 / (2 * sqrt(11.7))
    assert idm_secure_gap(20.0, 10.0, ACCEL, DECEL, 1.0) == pytest.approx(20.0 + 200.0 / (2 * np.sqrt(11.7)))


def test_a_leader_braking_to_a_stop_between_decisions():
    # Ego at 25 m/s wants to keep 25; the leader 20 m/s is braking. After one step at v1 the
    # ego must still stop behind it: v1 * 0.1 + brake_gap(v1) < gap + brake_gap(20) - 0.5
    # (the leader's one braking step and brake_gap(19.55) add up to brake_gap(20) = 43.45).
    def speeds(gap: float) -> float:
        return supervised(gap, 25.0, 25.0, 20.0, DECEL)

    # 40 m: 2.5 + 68.2 = 70.7 < 40 + 43.45 - 0.5 = 82.95, so no braking
    assert speeds(40.0) == 25.0
    # 10 m: even full braking (24.55: 2.455 + 65.745 = 68.2) overshoots 52.95: full braking
    assert speeds(10.0) == pytest.approx(24.55)
    # 26 m: 68.2 < 68.95 < 70.7, so the least braking lies in between, to 0.01 m/s
    v = speeds(26.0)
    assert 24.55 < v < 25.0

    def keeps(v1: float) -> bool:
        return v1 * DT + brake_gap(v1, DECEL, DT, 0.0) < 26.0 + 43.45 - MARGIN

    assert keeps(v) and not keeps(v + 0.02)


def test_decision_plan_against_a_slower_leader():
    # Ego at 20 m/s (lowest target), leader 18.1 m ahead at 19 m/s: IDLE is admissible (the
    # leader is predicted at 19 m/s; after any step the ego can still stop behind it, and
    # after the first even if it brakes now: 2.0 + 43.45 = 45.45 < 18.1 + brake_gap(19) = 58.2).
    # FASTER (25) is not: after 1 s at ~22.6 m/s it could no longer stop behind it.
    snap = make_snapshot(car(s=100.0, lane=1, speed=20.0, av=True, ti=0), car(s=123.1, lane=1, speed=19.0))
    res = shield().check(snap, ROAD, {0: IDLE})
    assert res.executed == {0: IDLE} and not res.replacements
    res = shield().check(snap, ROAD, {0: FASTER})
    (rec,) = res.replacements
    assert (rec.proposed, rec.chosen, rec.kind) == (FASTER, IDLE, "replaced")


def test_no_admissible_action_falls_back_to_braking():
    # 1 m behind a car at the same 20 m/s, at the lowest target speed (SLOWER = IDLE): if the
    # car brakes now, one more step at 20 m/s is too much: 2.0 + 43.45 > 1 + 43.45 - 0.5.
    # Both side lanes are taken by cars beside it. At 25 m/s SLOWER would do (it starts
    # braking at once: 2.455 + 65.745 = 68.2 < 2 + 68.2 - 0.5).
    snap = make_snapshot(
        car(s=100.0, lane=1, speed=20.0, av=True, ti=0),
        car(s=106.0, lane=1, speed=20.0),
        car(s=101.0, lane=2, speed=20.0),
    )
    res = shield().check(snap, ROAD, {0: IDLE})
    assert res.executed == {0: BRAKE} and res.replacements[0].kind == "fallback"
    faster = make_snapshot(
        car(s=100.0, lane=1, speed=25.0, av=True, ti=1),
        car(s=107.0, lane=1, speed=25.0),
        car(s=101.0, lane=2, speed=25.0),
    )
    assert shield().check(faster, ROAD, {0: IDLE}).executed == {0: SLOWER}


def test_a_cut_in_with_a_high_ttc_but_a_violated_secure_gap():
    # Ego in lane 1 at 25 m/s wants to go left in front of a car at 30 m/s, 40 m behind
    # (bumper to bumper). Its TTC is high: 40 m / 5 m/s = 8 s at constant speeds, >= 4 s
    # when it accelerates, so the paper's SCS (3 s) lets the change happen. But the car's
    # Krauss secure gap is brake_gap(30.26, tau 1) - brake_gap(25) = 130.5 - 68.2 = 62.3 m,
    # more than the 40 - 2.5 (minGap) it would have: the shield refuses the change.
    snap = make_snapshot(car(s=300.0, lane=1, speed=25.0, av=True, ti=1), car(s=255.0, lane=2, speed=30.0))
    scs = SafetyCheck(3.0).check(snap, ROAD, {0: LEFT})
    assert scs.executed == {0: LEFT} and not scs.replacements
    res = shield().check(snap, ROAD, {0: LEFT})
    (rec,) = res.replacements
    assert rec.proposed == LEFT and rec.chosen != LEFT and rec.kind == "replaced"
    # 100 m behind, the secure gap is kept and the change goes ahead
    far = make_snapshot(car(s=300.0, lane=1, speed=25.0, av=True, ti=1), car(s=195.0, lane=2, speed=30.0))
    assert shield().check(far, ROAD, {0: LEFT}).executed == {0: LEFT}


def test_a_ramp_av_at_the_end_of_the_acceleration_lane():
    # Standing 2 m before the end (s 448 of 450; the wall stands 1 m before it): IDLE (back to
    # 20 m/s) would reach the wall, so the shield merges it left (toward the exit) if it can.
    alone = make_snapshot(car(s=448.0, lane=0, speed=0.0, av=True, ti=0))
    res = shield().check(alone, ROAD, {0: IDLE})
    assert res.executed == {0: LEFT}
    # Where the supervision stops it, the margin (0.5 m) before the wall (449): its first step
    # (0.26 m/s, 2.6 cm) still leaves lane 0 before the wall, so it gets out (before: refused
    # for ever, the AV timed out)
    at_wall = make_snapshot(car(s=448.5, lane=0, speed=0.0, av=True, ti=0))
    assert shield().check(at_wall, ROAD, {0: LEFT}).executed == {0: LEFT}
    assert shield().check(at_wall, ROAD, {0: IDLE}).executed == {0: LEFT}
    # A car at 30 m/s 30 m back in lane 1 needs ~98.5 m + 30 m (tau) behind a standing AV:
    # the AV keeps waiting (the fail-safe: hold at 0).
    busy = make_snapshot(car(s=448.0, lane=0, speed=0.0, av=True, ti=0), car(s=413.0, lane=1, speed=30.0))
    res = shield().check(busy, ROAD, {0: IDLE})
    assert res.executed == {0: BRAKE} and res.replacements[0].kind == "fallback"
    # Between decisions a ramp AV 30 m before the end at 20 m/s brakes: 2.0 + 43.45 > 30 - 1.5
    view = StepView(
        *(np.array([x]) for x in (420.0, 0, 20.0, 5.0, DECEL)),
        np.array([False]),
        np.array([False]),
        np.array([0]),
        np.array([ACCEL]),
        np.array([DECEL]),
        np.array([20.0]),
        450.0,
        np.array([2.5]),
        np.array([ACCEL]),
    )
    assert shield().supervise(view).speeds[0] == pytest.approx(19.55)


def test_no_lane_change_into_the_acceleration_lane_past_its_wall():
    # In lane 1 at s 449.6, 0.4 m before the end of the acceleration lane (its wall stands at
    # 449): changing right there could never stop in time (seed 1091 of the hard reference
    # runs did so before this check). 80 m before the end at 20 m/s it may: 1 s at 20 m/s, then
    # 43.45 m of braking, stops 15 m before the wall; 50 m before the end it may not.
    late = make_snapshot(car(s=449.6, lane=1, speed=2.6, av=True, ti=0))
    assert shield().check(late, ROAD, {0: RIGHT}).executed != {0: RIGHT}
    early = make_snapshot(car(s=370.0, lane=1, speed=20.0, av=True, ti=0))
    assert shield().check(early, ROAD, {0: RIGHT}).executed == {0: RIGHT}
    closer = make_snapshot(car(s=400.0, lane=1, speed=20.0, av=True, ti=0))
    assert shield().check(closer, ROAD, {0: RIGHT}).executed != {0: RIGHT}


def test_no_lane_change_beside_a_car_that_may_change_into_the_same_lane():
    # Ego in lane 2 at 22.6 m/s wants right into lane 1 (s 417), beside a ramp car standing
    # at the end of the acceleration lane (lane 0, s 450). SUMO decides the ramp car's merge
    # without the ego in lane 1: both may arrive in lane 1 in the same step (hard seed 41,
    # t = 14.2 s), and the ego could not stop in 28 m (1 s at ~22.6 m/s, then ~57 m braking).
    snap = make_snapshot(car(s=417.0, lane=2, speed=22.6, av=True, ti=1), car(s=450.0, lane=0, speed=0.0))
    assert shield().check(snap, ROAD, {0: RIGHT}).executed != {0: RIGHT}
    # 150 m back it may: it would stop behind the ramp car if the car did merge
    far = make_snapshot(car(s=300.0, lane=2, speed=22.6, av=True, ti=1), car(s=450.0, lane=0, speed=0.0))
    assert shield().check(far, ROAD, {0: RIGHT}).executed == {0: RIGHT}


def test_no_change_into_the_exit_lane_that_would_start_past_its_end():
    # In lane 1 at s 897 at 30 m/s, 3 m before the end of the deceleration lane (900): SUMO
    # moves the AV first (3 m: to the end, where its route does not go on in lane 1), so a
    # change right would leave it standing at the end of the exit lane (simple seed 82).
    late = make_snapshot(car(s=897.0, lane=1, speed=30.0, av=True, ti=2))
    assert shield().check(late, ROAD, {0: RIGHT}).executed != {0: RIGHT}
    early = make_snapshot(car(s=880.0, lane=1, speed=30.0, av=True, ti=2))
    assert shield().check(early, ROAD, {0: RIGHT}).executed == {0: RIGHT}


def test_the_obstacle():
    # A stopped car 45 m ahead at 20 m/s: stopping now takes 43.45 m, so IDLE (20 m/s for 1 s)
    # is not admissible; SLOWER keeps 20 (the lowest target) and is not either; a free left
    # lane is the closest admissible action.
    snap = make_snapshot(car(s=500.0, lane=1, speed=20.0, av=True, ti=0), dict(s=550.0, lane=1, static=True))
    assert shield().check(snap, ROAD, {0: IDLE}).executed == {0: LEFT}
    blocked = make_snapshot(
        car(s=500.0, lane=1, speed=20.0, av=True, ti=0),
        dict(s=550.0, lane=1, static=True),
        car(s=501.0, lane=2, speed=20.0),
    )
    assert shield().check(blocked, ROAD, {0: IDLE}).executed == {0: BRAKE}


def test_an_av_that_needs_the_exit_prefers_a_lane_toward_it():
    # In the deceleration section in lane 1 behind a stopped car: left and right are both
    # admissible, right leads to the exit.
    snap = make_snapshot(car(s=780.0, lane=1, speed=20.0, av=True, ti=0), dict(s=830.0, lane=1, static=True))
    assert shield().check(snap, ROAD, {0: IDLE}).executed == {0: RIGHT}


def test_the_yielding_shield_drops_back_behind_a_car_that_blocks_the_change_toward_the_exit():
    # Ego in lane 2 at s 600, 25 m/s (target index 1), wants right; a car alongside in lane 1
    # at s 601, 25 m/s, blocks it. Both replacements are admissible actions of the same
    # check: the nearest to LANE_RIGHT keeps the speed beside the car (LANE_LEFT is a no-op
    # in the leftmost lane: lane 2, target 25); the yielding one slows down (SLOWER: target
    # 20) so the car passes and the change becomes possible.
    snap = make_snapshot(car(s=600.0, lane=2, speed=25.0, av=True, ti=1), car(s=601.0, lane=1, speed=25.0))
    nearest = shield().check(snap, ROAD, {0: RIGHT})
    yielding = Shield(DT, 10, margin=MARGIN, barrier_clearance=1.0, replacement="yield").check(snap, ROAD, {0: RIGHT})
    assert nearest.executed == {0: LEFT} and nearest.replacements[0].kind == "replaced"
    assert yielding.executed == {0: SLOWER} and yielding.replacements[0].kind == "replaced"
    # a proposal that is not a change toward the exit is replaced as before
    ahead = make_snapshot(car(s=500.0, lane=1, speed=20.0, av=True, ti=0), dict(s=550.0, lane=1, static=True))
    assert Shield(DT, 10, margin=MARGIN, barrier_clearance=1.0, replacement="yield").check(
        ahead, ROAD, {0: IDLE}
    ).executed == {0: LEFT}
    with pytest.raises(ValueError, match="replacement must be 'nearest', 'yield' or 'seek'"):
        Shield(DT, 10, replacement="slowest")  # type: ignore[arg-type]


def test_priority_and_broadcast_two_avs_do_not_swap_or_merge_into_each_other():
    # Side by side: av 0 proposes right into lane 1 where av 1 is, av 1 left into lane 2.
    snap = make_snapshot(
        car(s=300.0, lane=2, speed=20.0, av=True, ti=0), car(s=302.0, lane=1, speed=20.0, av=True, ti=0)
    )
    res = shield().check(snap, ROAD, {0: RIGHT, 1: LEFT})
    assert res.executed[0] != RIGHT and res.executed[1] != LEFT
    # one 1 m behind the other in lane 1 at 25 m/s, both want lane 2: the riskier (behind) is
    # resolved first; the other may change in front of it if nothing can brake it in its first
    # step (then the follower's fail-safe after that step is the 1 m gap: both brake at 4.5),
    # not if the supervision would brake it there (a car stands 71 m ahead of it in lane 1:
    # 68.2 m to stop from 25 plus the step; braking from now, it would leave the follower 2.45 m
    # short)
    pair = (car(s=300.0, lane=1, speed=25.0, av=True, ti=1), car(s=306.0, lane=1, speed=25.0, av=True, ti=1))
    res = shield().check(make_snapshot(*pair), ROAD, {0: LEFT, 1: LEFT})
    assert res.order == (0, 1) and res.executed == {0: LEFT, 1: LEFT}
    snap = make_snapshot(*pair, dict(s=382.0, lane=1, static=True))
    res = shield().check(snap, ROAD, {0: LEFT, 1: LEFT})
    assert res.executed[0] == LEFT and res.executed[1] != LEFT


def test_invariant_is_kept_by_induction_on_random_scenes():
    # Where the fail-safe exists now and the leader brakes at its worst (any braking within it),
    # the shield's next speed leaves no contact after the step and the fail-safe still exists.
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(3000):
        v, vl = rng.uniform(0, 35), rng.uniform(0, 35)
        b, bl = rng.choice([3.0, 4.5, 7.5]), rng.choice([3.0, 4.5, 7.5, 9.0])
        gap = rng.uniform(0.6, 120)
        static = rng.random() < 0.1
        if braking_min_gap(0.0, v, b, gap, 0.0 if static else vl, bl, static, DT) <= MARGIN:
            continue  # the invariant does not hold: nothing is promised
        checked += 1
        desired = next_speed(v, rng.uniform(0, 40), ACCEL, b, DT)
        v1 = supervised(gap, v, desired, vl, bl, static, b)
        assert max(v - b * DT, 0) - 1e-9 <= v1 <= desired + 1e-9
        vl1 = 0.0 if static else max(vl - rng.uniform(0.0, bl) * DT, 0.0)
        gap1 = gap + vl1 * DT - v1 * DT
        assert gap1 > 0
        assert braking_min_gap(0.0, v1, b, gap1, vl1, bl, static, DT) > MARGIN - 1e-9
    assert checked > 1000


def test_max_safe_speed_is_the_desired_one_when_nothing_is_ahead():
    none = np.zeros(0)
    assert (
        max_safe_speed(0.0, 20.0, ACCEL, DECEL, 20.26, none, none, none, none.astype(bool), DT, MARGIN, 0.01) == 20.26
    )


def test_bad_inputs_are_refused():
    snap = make_snapshot(car(s=100.0, lane=1, speed=20.0, av=True))
    with pytest.raises(ValueError, match="unknown action 7"):
        shield().check(snap, ROAD, {0: 7})
    with pytest.raises(IndexError, match="out of range"):
        shield().check(snap, ROAD, {3: IDLE})
    with pytest.raises(ValueError, match="steps_per_decision"):
        Shield(0.1, 0)


# -- real SUMO -------------------------------------------------------------------------


@pytest.mark.sumo
def test_secure_gap_is_sumos_own(make_env):
    """Our Krauss and IDM formulas give what libsumo's vehicle.getSecureGap computes."""
    for model in ("krauss", "idm"):
        sc = tiny_scenario_dict(environmental={"main": 2, "ramp": 0, "model": model})
        env = make_env(sc)
        env.reset(seed=0)
        worst = 0.0
        for v in np.linspace(0.0, 35.0, 15):
            for vl in np.linspace(0.0, 35.0, 15):
                for bl in (4.5, 9.0):
                    sumo = env.sim.secure_gap("env_0", float(v), float(vl), bl)
                    ours = (
                        idm_secure_gap(v, vl, ACCEL, DECEL, 1.0)
                        if model == "idm"
                        else secure_gap(v, vl, bl, DECEL, 1.0, DT)
                    )
                    worst = max(worst, abs(sumo - ours))
        assert worst < 1e-9, model
        env.close()


@pytest.mark.sumo
@pytest.mark.slow
def test_random_policy_with_the_shield_on_hard_does_not_crash(make_env):
    env = make_env("hard", obs="ttc", safety="shield")
    rng = np.random.default_rng(3)
    totals = {"collisions": 0, "interventions": 0, "fallbacks": 0, "brakings": 0}
    kinds = set()
    for seed in range(3):
        env.reset(seed=seed)
        while env.agents:
            _, _, _, _, infos = env.step({a: int(rng.integers(5)) for a in env.agents})
            for info in infos.values():
                assert isinstance(info["braked_steps"], int)
                assert isinstance(info["scs"], dict)
                if info["scs"]["replaced"]:
                    kinds.add(SCS_KINDS[info["scs"]["kind"]])
                    assert info["scs"]["chosen"] == info["executed_action"]
        m = next(iter(infos.values()))["episode_metrics"]
        for k in totals:
            totals[k] += m[k]
    assert totals["collisions"] == 0, totals
    assert totals["interventions"] > 0 and kinds <= {"replaced", "fallback"} and "replaced" in kinds


@pytest.mark.sumo
def test_idle_ramp_av_merges_instead_of_hitting_the_barrier(make_env):
    # Without a safety layer an idle ramp AV hits the barrier; with the shield it merges.
    sc = tiny_scenario_dict(autonomous={"main": 0, "ramp": 1}, environmental={"main": 0, "ramp": 0})
    placements = [{"kind": "av", "origin": "ramp", "lane": 0, "pos": 30.0, "speed": 20.0}]
    outcomes = {}
    for safety in ("none", "shield"):
        env = make_env(sc, obs="ttc", safety=safety)
        env.reset(seed=0, options={"placements": placements})
        while env.agents:
            _, _, _, _, infos = env.step({"av_0": IDLE})
        outcomes[safety] = OUTCOMES[infos["av_0"]["outcome"]], infos["av_0"]["episode_metrics"]
        env.close()
    assert outcomes["none"][0] == "crashed" and outcomes["none"][1]["barrier"] == 1
    outcome, metrics = outcomes["shield"]
    assert outcome != "crashed" and metrics["barrier"] == 0 and metrics["interventions"] >= 1


@pytest.mark.sumo
def test_the_shield_stops_an_av_that_the_paper_scs_cannot_save(make_env):
    # The setting of test_env's scs-brake case (blocked_obstacle_case), both AVs IDLE.
    sc, placements = blocked_obstacle_case()
    env = make_env(sc, obs="ttc", safety="shield")
    env.reset(seed=0, options={"placements": placements})
    while env.agents:
        _, _, _, _, infos = env.step({a: IDLE for a in env.agents})
    m = infos["av_0"]["episode_metrics"]
    assert m["collisions"] == 0 and m["interventions"] >= 1


@pytest.mark.sumo
def test_sumo_safety_layer_keeps_random_avs_from_crashing(make_env):
    env = make_env("hard", obs="ttc", safety="sumo")
    rng = np.random.default_rng(5)
    crashes = 0
    for seed in range(2):
        env.reset(seed=seed)
        while env.agents:
            _, _, _, _, infos = env.step({a: int(rng.integers(5)) for a in env.agents})
        crashes += next(iter(infos.values()))["episode_metrics"]["collisions"]
    assert crashes == 0


def test_bad_safety_configurations_are_one_clear_error():
    from ttc_sumo.envs.config import EnvConfig

    with pytest.raises(ValueError, match="cannot wrap av_driver='sumo'"):
        EnvConfig(safety="shield", av_driver="sumo")
    with pytest.raises(ValueError, match="safety"):
        EnvConfig(safety="bogus")


@pytest.mark.sumo
def test_shield_interventions_are_in_the_trace_and_replay_exactly(tmp_path):
    from agents.reference import RandomPolicy, TracePolicy
    from agents.replay import replay_episode
    from ttc_sumo.envs.config import EnvConfig
    from ttc_sumo.envs.trace import read_trace
    from ttc_sumo.road.scenario import Scenario

    path = tmp_path / "ep.jsonl"
    config = EnvConfig(obs="ttc", safety="shield")
    first = replay_episode("hard", RandomPolicy(), 11, config, save_trace=path, record=tmp_path / "frames")
    trace = read_trace(path)
    assert trace.config == config and first.frames
    kinds = {r["kind"] for d in trace.decisions for r in d["scs"].values()}
    assert "replaced" in kinds and all("braked" in d for d in trace.decisions)
    # brakings counts the AV decisions with braking between decisions; the trace lists them
    assert first.metrics["brakings"] == sum(len(d["braked"]) for d in trace.decisions)
    again = replay_episode(
        Scenario.model_validate(trace.header["scenario"]), TracePolicy(trace), 11, trace.config, expected=trace
    )
    assert again.metrics == first.metrics


def test_lane_change_order_counts_a_car_behind_on_the_same_edge_after_the_ego():
    # Ego in the acceleration lane (lane 0, s 350, 25 m/s) changes left; a SUMO car in lane 2,
    # 20 m behind at 25 m/s, might move into lane 1 in the same step. Counted there it is a new
    # follower 15 m behind the ego's rear, short of its secure gap (25 m for 1 s at 25, plus its
    # 2.5 m minGap): refused. SUMO's lane changer takes the accel edge front to back, so that car
    # decides after the ego's change, with the ego in lane 1: with lane_change_order it does not
    # count, and nothing else is in the way.
    behind = make_snapshot(car(s=350.0, lane=0, speed=25.0, av=True, ti=1), car(s=330.0, lane=2, speed=25.0))
    assert shield().check(behind, ROAD, {0: LEFT}).executed == {0: IDLE}
    ordered = Shield(DT, 10, margin=MARGIN, barrier_clearance=1.0, lane_change_order=True)
    assert ordered.check(behind, ROAD, {0: LEFT}).executed == {0: LEFT}
    # a car 2 m ahead of it there at 20 m/s decides first: it counts either way
    ahead = make_snapshot(car(s=350.0, lane=0, speed=25.0, av=True, ti=1), car(s=357.0, lane=2, speed=20.0))
    assert ordered.check(ahead, ROAD, {0: LEFT}).executed != {0: LEFT}
    # behind on the edge before (upstream, s < 300): another lane changer, no order to count on
    upstream = make_snapshot(car(s=305.0, lane=0, speed=25.0, av=True, ti=1), car(s=285.0, lane=2, speed=25.0))
    assert ordered.check(upstream, ROAD, {0: LEFT}).executed != {0: LEFT}


def test_the_seeking_replacement_speeds_up_into_the_gap_it_is_refused_now():
    # Ego in lane 0 (s 310, 20 m/s, target 20) wants left; a SUMO car in lane 1 at 20 m/s is
    # 15 m behind its rear, short of its secure gap (20 m, plus 2.5). Yielding keeps 20 m/s (the
    # slowest target), and the car stays 15 m behind. FASTER (toward 25) gains ~1.3 m in the
    # second and ends at 22.6 m/s, where the car's secure gap is 20 + 43.45 - brake_gap(22.6)
    # ~ 8 m (+ 2.5): the change is predicted to be admissible at the next decision.
    snap = make_snapshot(car(s=310.0, lane=0, speed=20.0, av=True, ti=0), car(s=290.0, lane=1, speed=20.0))
    assert shield().check(snap, ROAD, {0: LEFT}).executed == {0: IDLE}
    assert Shield(DT, 10, margin=MARGIN, barrier_clearance=1.0, replacement="yield").check(
        snap, ROAD, {0: LEFT}
    ).executed == {0: IDLE}
    seek = Shield(DT, 10, margin=MARGIN, barrier_clearance=1.0, replacement="seek")
    assert seek.check(snap, ROAD, {0: LEFT}).executed == {0: FASTER}


def _same_step_changes(
    tmp_path: Path, ego_changes: bool, car_pos: float, ego_pos: float = 80.0, car_edge: str = "accel"
) -> list[str]:
    """Real SUMO on the shipped net: an AV (manual, lane-change mode 0) in the acceleration lane at
    ``ego_pos`` and a SUMO-driven car in road lane 2 of ``car_edge`` at ``car_pos``, both at 25 m/s;
    in one step the AV changes into lane 1 (if ``ego_changes``) and the car asks to (a request
    SUMO's own lane changer grants only past its gap test). Their lanes after that step."""
    sc = load_scenario("simple")
    routes = write_route_file(sc, tmp_path / "types.rou.xml")
    root = etree.Element("routes")
    etree.SubElement(root, "route", id="acc", edges="accel main decel downstream")
    etree.SubElement(root, "route", id="up", edges="upstream accel main decel downstream")
    etree.ElementTree(root).write(str(tmp_path / "acc.rou.xml"))
    sim = SumoSimulation(sc.net_files().net, [routes, tmp_path / "acc.rou.xml"], 0.1)
    sim.start(seed=0)
    lanes = {"accel": (2, 1), "upstream": (1, 0)}[car_edge]  # road lanes 2 and 1 of that edge
    try:
        sim.add_vehicle("ego", "acc", "av", 0, ego_pos, 25.0)
        sim.add_vehicle("car", "acc" if car_edge == "accel" else "up", "env", lanes[0], car_pos, 25.0)
        sim.step()
        sim.set_manual("ego")
        if ego_changes:
            sim.change_lane("ego", 1)
        sim.change_lane("car", lanes[1])
        sim.step()
        return sim.read_lanes(["ego", "car"])[0]
    finally:
        sim.close()


def test_sumo_decides_an_edge_s_lane_changes_front_to_back(tmp_path):
    # The premise of lane_change_order: a car behind the AV on its edge decides its change with
    # the AV already in the target lane (20 m behind at equal speed, short of its secure gap: it
    # stays), a car ahead decides first (both arrive in lane 1 in the same step).
    assert _same_step_changes(tmp_path, ego_changes=False, car_pos=60.0) == ["accel_0", "accel_1"]
    assert _same_step_changes(tmp_path, ego_changes=True, car_pos=60.0) == ["accel_1", "accel_2"]
    assert _same_step_changes(tmp_path, ego_changes=True, car_pos=100.0) == ["accel_1", "accel_1"]
    # a car 20 m behind on the edge before (upstream, s 290 against the AV's 310) does not see the
    # AV's change of that step and changes too: across edges the car still counts
    assert _same_step_changes(tmp_path, True, 290.0, ego_pos=10.0, car_edge="upstream") == ["accel_1", "upstream_0"]
