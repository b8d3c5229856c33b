"""The multi-AV safety check system (Algorithms 1-2)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.snapshots import make_snapshot
from ttc_sumo.road.geometry import Road
from ttc_sumo.safety.base import SafetyLayer
from ttc_sumo.safety.scs import (
    FASTER,
    IDLE,
    LANE_LEFT,
    LANE_RIGHT,
    SLOWER,
    NoSafety,
    SafetyCheck,
    action_ttc,
    plan_for_action,
    plans_ttc,
)
from ttc_sumo.state.actions import BRAKE, N_ACTIONS, N_ALL_ACTIONS
from ttc_sumo.state.snapshot import TrafficSnapshot

INF = math.inf
# Two main lanes only (no auxiliary lane anywhere): lane 0 never exists.
ROAD = Road(aux_segments=np.zeros((0, 2)), barriers=np.zeros(0), target_speeds=np.array([20.0, 25.0, 30.0]))


def test_plan_for_action():
    snap = make_snapshot(dict(s=100, lane=1, speed=25, av=True, ti=1))
    p = plan_for_action(snap, ROAD, 0, FASTER)
    assert (p.lane, p.accel, p.target_speed, p.target_index) == (1, 3.0, 30.0, 2)
    p = plan_for_action(snap, ROAD, 0, SLOWER)
    assert (p.lane, p.accel, p.target_speed, p.target_index) == (1, -5.0, 20.0, 0)
    p = plan_for_action(snap, ROAD, 0, IDLE)
    assert (p.lane, p.accel, p.target_speed, p.lane_ok) == (1, 0.0, 25.0, True)
    assert plan_for_action(snap, ROAD, 0, LANE_LEFT).lane == 2
    right = plan_for_action(snap, ROAD, 0, LANE_RIGHT)
    assert (right.lane, right.lane_ok) == (0, False)  # lane 0 does not exist here
    assert right.occupied_lane == 1  # the simulator ignores it: broadcast as staying put
    brake = plan_for_action(snap, ROAD, 0, BRAKE)  # safety-only: same lane, decelerate to a stop
    assert (brake.lane, brake.accel, brake.target_speed, brake.target_index) == (1, -5.0, 0.0, 1)
    with pytest.raises(ValueError):
        plan_for_action(snap, ROAD, 0, N_ALL_ACTIONS)


def test_brake_is_chosen_only_when_enabled_and_strictly_safer():
    # AV at the lowest target speed (20 m/s) 30 m behind a stopped car (front 135, rear 130),
    # a car alongside in the left lane (overlap: TTC 0), no right lane. IDLE and SLOWER
    # (already at 20) hit after 30 / 20 = 1.5 s, FASTER (+3 toward 25) sooner; braking at
    # 5 m/s^2 still hits, later: 30 = 20 t - 2.5 t^2 -> t = 2 s.
    snap = make_snapshot(
        dict(s=100, lane=1, speed=20, av=True, ti=0),
        dict(s=135, lane=1, speed=0, static=True),
        dict(s=102, lane=2, speed=20),
    )
    paper = SafetyCheck(threshold=3.0).check(snap, ROAD, {0: IDLE})
    assert paper.executed == {0: IDLE} and not paper.replacements  # IDLE ties SLOWER: kept
    assert paper.ttc[0] == pytest.approx(1.5)
    braking = SafetyCheck(threshold=3.0, brake=True).check(snap, ROAD, {0: IDLE})
    assert braking.executed == {0: BRAKE}
    (rec,) = braking.replacements
    assert (rec.proposed, rec.chosen) == (IDLE, BRAKE)
    assert rec.ttc_before == pytest.approx(1.5) and rec.ttc_after == pytest.approx(2.0)
    # 50 m ahead the brake stops in time (40 m): TTC inf; nothing to replace when safe already
    far = make_snapshot(dict(s=100, lane=1, speed=20, av=True, ti=0), dict(s=155, lane=1, speed=0, static=True))
    assert SafetyCheck(threshold=3.0, brake=True).check(far, ROAD, {0: IDLE}).executed == {0: LANE_LEFT}
    free = make_snapshot(dict(s=100, lane=1, speed=20, av=True, ti=0))
    assert SafetyCheck(threshold=3.0, brake=True).check(free, ROAD, {0: IDLE}).executed == {0: IDLE}


def test_action_ttc_nonexistent_lane_and_circumstances():
    # AV 25 m/s right behind a 25 m/s background car, gap 2 m (front 107, rear 102):
    # uniform never collides, but the car's decelerating circumstance (-5 toward 20)
    # gives gap = 2 - 2.5 t^2 -> t = sqrt(0.8) = 0.894 s; min over circumstances counts.
    snap = make_snapshot(dict(s=100, lane=1, speed=25, av=True), dict(s=107, lane=1, speed=25))
    assert action_ttc(snap, ROAD, 0, IDLE, {}) == pytest.approx(math.sqrt(0.8))
    assert action_ttc(snap, ROAD, 0, LANE_RIGHT, {}) == 0.0  # lane 0 does not exist
    assert action_ttc(snap, ROAD, 0, LANE_LEFT, {}) == INF  # lane 2 empty
    # The same car as an AV with a broadcast IDLE plan keeps 25 m/s: no collision.
    snap_av = make_snapshot(dict(s=100, lane=1, speed=25, av=True), dict(s=107, lane=1, speed=25, av=True))
    plans = {1: plan_for_action(snap_av, ROAD, 1, IDLE)}
    assert action_ttc(snap_av, ROAD, 0, IDLE, plans) == INF
    # ...but with a broadcast SLOWER plan (-5 toward 20) it is the decelerating case again
    plans = {1: plan_for_action(snap_av, ROAD, 1, SLOWER)}
    assert action_ttc(snap_av, ROAD, 0, IDLE, plans) == pytest.approx(math.sqrt(0.8))
    # a planned lane change of the car out of lane 1 removes it from the AV's lane
    plans = {1: plan_for_action(snap_av, ROAD, 1, LANE_LEFT)}
    assert action_ttc(snap_av, ROAD, 0, IDLE, plans) == INF
    # both into lane 2, 2 m apart at equal planned speeds: planned AVs get no circumstances
    assert action_ttc(snap_av, ROAD, 0, LANE_LEFT, plans) == INF


def test_riskier_av_yields_first():
    # lane 1: A (AV 0) at 100, 30 m/s (ti 2, IDLE); B (AV 1) at 117, 25 m/s (IDLE);
    # background C at 140 (rear 135), 20 m/s. Lane 2 empty, lane 0 absent.
    #  A vs B: gap 117 - 5 - 100 = 12, 5 m/s closing          -> 2.4 s
    #  B vs C: gap 135 - 117 = 18, C braking (-5 toward 15):
    #          18 - 5 t - 2.5 t^2 -> 10.5 at t = 1, then 10 m/s -> 2.05 s
    #  => B is riskier (2.05 < 2.4) and decides first: LANE_LEFT -> inf (empty lane 2).
    #  A then only has C ahead: gap 135 - 100 = 35, C braking: 35 - 10 t - 2.5 t^2 -> 22.5
    #  at t = 1, then 15 m/s -> 1 + 1.5 = 2.5 s ... below 3 too, so A is re-examined:
    #  LANE_LEFT puts it in lane 2 behind B (gap 12, B keeps 25 by its plan) -> 2.4;
    #  SLOWER (-5 toward 25 for 1 s) vs C braking: same decelerations -> gap(1) = 25,
    #  then 10 m/s -> 3.5 s, the best -> A slows down.
    snap = make_snapshot(
        dict(s=100, lane=1, speed=30, av=True, ti=2),
        dict(s=117, lane=1, speed=25, av=True, ti=1),
        dict(s=140, lane=1, speed=20),
    )
    res = SafetyCheck(threshold=3.0).check(snap, ROAD, {0: IDLE, 1: IDLE})
    assert res.initial_ttc[0] == pytest.approx(2.4)
    assert res.initial_ttc[1] == pytest.approx(2.05)
    assert res.order == (1, 0)
    assert res.executed == {0: SLOWER, 1: LANE_LEFT}
    first, second = res.replacements
    assert (first.av_index, first.proposed, first.chosen) == (1, IDLE, LANE_LEFT)
    assert first.ttc_before == pytest.approx(2.05) and first.ttc_after == INF
    assert (second.av_index, second.proposed, second.chosen) == (0, IDLE, SLOWER)
    assert second.ttc_before == pytest.approx(2.5)  # recomputed after B's new plan
    assert second.ttc_after == pytest.approx(3.5)
    assert res.ttc == {0: pytest.approx(3.5), 1: INF}


def test_resolved_av_frees_the_other():
    # Same lane-1 trio, C farther at 150 (rear 145), B proposes SLOWER (-5 toward 20):
    #  A vs B: 12 - 5 t - 2.5 t^2 > 0 on [0, 1] (gap(1) = 4.5), then 10 m/s -> 1.45 s,
    #  the pair TTC of both AVs -> tie -> index order: A first.
    #  A: LANE_LEFT into the empty lane 2 -> inf.
    #  B then only has C: both brake at -5 for 1 s, gap 28 - 5 = 23 at t = 1, then
    #  B 20 vs C 15 -> 1 + 23 / 5 = 5.6 s >= 3 -> B keeps SLOWER.
    snap = make_snapshot(
        dict(s=100, lane=1, speed=30, av=True, ti=2),
        dict(s=117, lane=1, speed=25, av=True, ti=1),
        dict(s=150, lane=1, speed=20),
    )
    res = SafetyCheck().check(snap, ROAD, {0: IDLE, 1: SLOWER})
    assert res.initial_ttc[0] == pytest.approx(1.45)
    assert res.initial_ttc[1] == pytest.approx(1.45)
    assert res.order == (0, 1)  # tie broken by index
    assert res.executed == {0: LANE_LEFT, 1: SLOWER}
    assert [r.av_index for r in res.replacements] == [0]
    assert res.ttc[1] == pytest.approx(5.6)


def test_lane_change_into_occupied_gap_is_replaced():
    # AV at 100 in lane 1 wants LANE_LEFT; a background car is alongside in lane 2
    # (front 103, overlaps [95, 100]) -> TTC 0. IDLE / FASTER / SLOWER are all inf
    # (lane 1 empty) -> tie -> IDLE.
    snap = make_snapshot(dict(s=100, lane=1, speed=25, av=True), dict(s=103, lane=2, speed=25))
    res = SafetyCheck().check(snap, ROAD, {0: LANE_LEFT})
    assert res.executed == {0: IDLE}
    (r,) = res.replacements
    assert (r.av_index, r.proposed, r.chosen, r.ttc_before, r.ttc_after) == (0, LANE_LEFT, IDLE, 0.0, INF)
    # a fast follower in the target lane: front 80 at 35 m/s, gap 95 - 80 = 15, closing 10
    # -> 1.5 s (its accelerating circumstance is capped at max_speed 35) -> replaced too
    snap = make_snapshot(dict(s=100, lane=1, speed=25, av=True), dict(s=80, lane=2, speed=35))
    res = SafetyCheck().check(snap, ROAD, {0: LANE_LEFT})
    assert res.replacements[0].ttc_before == pytest.approx(1.5)
    assert res.executed == {0: IDLE}
    # lane change to a lane that does not exist (lane 0 here) -> replaced
    res = SafetyCheck().check(snap, ROAD, {0: LANE_RIGHT})
    assert res.replacements[0].ttc_before == 0.0
    assert res.executed == {0: IDLE}


def test_no_threat_changes_nothing():
    snap = make_snapshot(
        dict(s=100, lane=1, speed=25, av=True),
        dict(s=100, lane=2, speed=25, av=True),
        dict(s=400, lane=1, speed=25),
    )
    proposed = {0: FASTER, 1: SLOWER}
    res = SafetyCheck().check(snap, ROAD, proposed)
    assert res.executed == proposed
    assert res.replacements == []
    # AV 0 speeding up to 30 still reaches the 25 m/s car (gap 295) only after > 10 s
    assert res.ttc == {0: INF, 1: INF}


def test_tie_keeps_proposed_action():
    # AV at 100 (rear 95), 30 m/s, already at the top target (ti 2): FASTER == IDLE.
    # Follower at 75 (front) doing 40 with max_speed 40: gap 20, closing 10 -> 2 s under
    # uniform and accelerating (capped) circumstances. Lane 2 blocked alongside (0), lane 0
    # absent (0). SLOWER (-5 toward 25): 20 - 10 t - 2.5 t^2 -> 7.5 at t = 1, then 15 m/s
    # -> 1.5 s. So TTCs: LEFT 0, IDLE 2, RIGHT 0, FASTER 2, SLOWER 1.5.
    snap = make_snapshot(
        dict(s=100, lane=1, speed=30, av=True, ti=2),
        dict(s=75, lane=1, speed=40, max_speed=40),
        dict(s=101, lane=2, speed=30),
    )
    res = SafetyCheck().check(snap, ROAD, {0: FASTER})
    assert res.executed == {0: FASTER}  # tie with IDLE at 2 s: the proposed action stays
    assert res.replacements == []
    assert res.ttc[0] == pytest.approx(2.0)
    res = SafetyCheck().check(snap, ROAD, {0: SLOWER})
    assert res.executed == {0: IDLE}  # IDLE/FASTER tie at 2 s: IDLE preferred
    assert res.replacements[0].ttc_before == pytest.approx(1.5)
    assert SafetyCheck._choose(np.array([5.0, 1.0, 2.0, 5.0, 0.0]), SLOWER) == LANE_LEFT  # lowest index
    assert SafetyCheck._choose(np.array([INF, INF, 0.0, 1.0, 1.0]), LANE_RIGHT) == IDLE


def _dense_snapshot(seed: int) -> TrafficSnapshot:
    rng = np.random.default_rng(seed)
    lanes = rng.integers(1, 3, 16)
    s, v, ti = np.sort(rng.uniform(0, 300, 16)), rng.uniform(15, 30, 16), rng.integers(0, 3, 16)
    return make_snapshot(
        *[dict(s=float(s[i]), lane=int(lanes[i]), speed=float(v[i]), av=i % 2 == 0, ti=int(ti[i])) for i in range(16)]
    )


def test_deterministic_and_order_independent():
    snap = _dense_snapshot(7)
    avs = [int(i) for i in np.flatnonzero(snap.is_av)]
    rng = np.random.default_rng(0)
    proposed = {i: int(rng.integers(0, N_ACTIONS)) for i in avs}
    sc = SafetyCheck()
    a = sc.check(snap, ROAD, proposed)
    b = sc.check(snap, ROAD, dict(reversed(list(proposed.items()))))
    assert a == b
    assert a.replacements  # the dense random scene does trigger replacements
    assert set(a.executed) == set(avs)


def test_safety_layers_are_pluggable():
    snap = _dense_snapshot(7)
    proposed = {int(i): LANE_RIGHT for i in np.flatnonzero(snap.is_av)}
    assert isinstance(SafetyCheck(), SafetyLayer)
    assert isinstance(NoSafety(), SafetyLayer)
    res = NoSafety().check(snap, ROAD, proposed)
    assert res.executed == proposed and res.replacements == []
    plans = {i: plan_for_action(snap, ROAD, i, a) for i, a in proposed.items()}
    assert res.ttc == plans_ttc(snap, ROAD, plans)
    assert all(t == 0.0 for i, t in res.ttc.items() if snap.lane[i] == 1)  # lane 0 does not exist
    assert SafetyCheck().check(snap, ROAD, {}).executed == {}


def test_compiled_plans_match_plan_for_action_for_every_action():
    """The compiled check and plan_for_action both follow actions.ACTION_TABLE: for a lone
    proposing AV, re-examined at any finite TTC, the executed action is the choice among the
    action_ttc of all six actions (BRAKE included)."""
    rng = np.random.default_rng(3)
    checked = 0
    for seed in range(30):
        snap = _dense_snapshot(seed)
        for i in np.flatnonzero(snap.is_av)[:3].tolist():
            proposed = int(rng.integers(N_ACTIONS))
            res = SafetyCheck(threshold=INF, brake=True).check(snap, ROAD, {i: proposed})
            ttcs = np.array([action_ttc(snap, ROAD, i, a, {}) for a in range(N_ALL_ACTIONS)])
            assert res.initial_ttc[i] == ttcs[proposed]
            if ttcs[proposed] < INF:
                assert res.executed[i] == SafetyCheck._choose(ttcs, proposed)
                checked += 1
    assert checked > 20
