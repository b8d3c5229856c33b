"""The paper's TTC-based safety check system (SCS, Algorithms 1-2), policy-agnostic.

Every AV turns its proposed discrete action into a *plan*: a road-frame target lane
(lane changes are immediate) and a speed profile (start speed, signed acceleration,
target speed held once reached). The TTC of a plan is the minimum, over every other
vehicle in the target lane (the ones ahead it may run into and the ones behind that may
run into it; a longitudinal overlap is TTC 0) and the lane-0 barrier ahead, of the
exact piecewise-quadratic :func:`ttc_reference.ttc.gap_ttc`. Other vehicles move as follows:

* AVs with a broadcast plan follow it (target lane and speed profile);
* any other vehicle (background traffic, AVs without a plan) is evaluated under the
  paper's three driving circumstances -- uniform speed, accelerating at ``+accel`` toward
  ``min(speed + 5, max_speed)``, decelerating at ``-decel`` toward ``max(speed - 5, 0)``
  -- and the minimum TTC over them counts (this catches two vehicles at nearly equal
  speed with a tiny gap). It stays in its current lane.
* static obstacles never move.

A lane change into a lane that does not exist at the AV's ``s`` is certain collision
(TTC 0) for that action; if such a plan is nevertheless broadcast (every action had TTC
0), the others see the AV in its current lane, as the simulator ignores the change.

:class:`SafetyCheck` algorithm (deterministic, pure):

1. each AV's plan from its proposed action; its TTC given every other AV's proposed plan;
2. AVs sorted by that TTC ascending (ties by snapshot index);
3. in that order: recompute the AV's TTC given the plans currently broadcast (final plans
   of higher-priority AVs, proposed plans of lower-priority ones); if below the
   threshold, the TTC of all five actions is evaluated and the highest wins (ties: keep
   the proposed action, then IDLE, then the lowest action index); the AV broadcasts the
   new plan;
4. the final TTC of every AV is evaluated against everyone's final plans.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from ttc_reference.ttc_observation import candidate_ttc
from ttc_sumo.road.geometry import Road
from ttc_sumo.state.snapshot import TrafficSnapshot

LANE_LEFT, IDLE, LANE_RIGHT, FASTER, SLOWER = 0, 1, 2, 3, 4
N_ACTIONS = 5
ACTION_NAMES = ("LANE_LEFT", "IDLE", "LANE_RIGHT", "FASTER", "SLOWER")
#: Speed change (m/s) of the accelerating / decelerating circumstances of non-planned vehicles.
CIRCUMSTANCE_DV = 5.0
_TIE_RTOL = 1e-9


@dataclass(frozen=True)
class Plan:
    """What an AV will do after an action: target lane and speed profile.

    Attributes:
        lane: road-frame target lane (may be outside 0..2 for an impossible lane change).
        v0: current speed (m/s).
        accel: signed acceleration applied until ``target_speed`` is reached (m/s^2).
        target_speed: speed held afterwards (m/s).
        target_index: index into ``Road.target_speeds`` after the action.
        lane_ok: False if the plan changes into a lane that does not exist (TTC 0).
        from_lane: lane before the action.
    """

    lane: int
    v0: float
    accel: float
    target_speed: float
    target_index: int
    lane_ok: bool = True
    from_lane: int | None = None

    @property
    def occupied_lane(self) -> int:
        """Lane the AV is in after the action, as broadcast to the others: the simulator
        ignores a lane change toward a lane that does not exist, so the AV stays put."""
        return self.lane if self.lane_ok or self.from_lane is None else self.from_lane


def plan_for_action(snap: TrafficSnapshot, road: Road, av_index: int, action: int) -> Plan:
    """The plan of AV ``av_index`` executing ``action`` (DiscreteMetaAction indices).

    LANE_LEFT / LANE_RIGHT go to ``lane + 1`` / ``lane - 1`` keeping the target speed;
    FASTER / SLOWER move the target index by one (clamped); IDLE keeps both. The speed
    moves toward the target speed (capped at ``max_speed``) at ``+accel`` or ``-decel``.
    """
    i = int(av_index)
    action = int(action)
    if not 0 <= action < N_ACTIONS:
        raise ValueError(f"unknown action {action}")
    ts = np.asarray(road.target_speeds, dtype=float)
    lane = int(snap.lane[i])
    ti = min(max(int(snap.target_index[i]), 0), ts.size - 1)
    if action == LANE_LEFT:
        lane += 1
    elif action == LANE_RIGHT:
        lane -= 1
    elif action == FASTER:
        ti = min(ti + 1, ts.size - 1)
    elif action == SLOWER:
        ti = max(ti - 1, 0)
    v = float(snap.speed[i])
    vt = min(float(ts[ti]), float(snap.max_speed[i]))
    accel = float(snap.accel[i]) if vt > v else (-float(snap.decel[i]) if vt < v else 0.0)
    lane_ok = lane == int(snap.lane[i]) or bool(road.lane_exists(lane, snap.s[i]))
    return Plan(lane, v, accel, vt, ti, lane_ok, int(snap.lane[i]))


def _world(snap: TrafficSnapshot, plans: Mapping[int, Plan]):
    """Lanes ``(n,)`` and speed profiles ``(3, n)`` of every vehicle given ``plans``."""
    v = np.where(snap.is_static, 0.0, snap.speed).astype(float)
    moving = ~np.asarray(snap.is_static, dtype=bool)
    lane = np.array(snap.lane, dtype=np.int64, copy=True)
    pv = np.stack([v, v, v])
    pa = np.zeros((3, len(snap)))
    pa[1] = np.where(moving, snap.accel, 0.0)
    pa[2] = np.where(moving, -snap.decel, 0.0)
    pvt = np.stack([v, np.minimum(v + CIRCUMSTANCE_DV, snap.max_speed), np.maximum(v - CIRCUMSTANCE_DV, 0.0)])
    for j, p in plans.items():
        _set_plan(lane, pv, pa, pvt, j, p)
    return lane, pv, pa, pvt


def _set_plan(lane, pv, pa, pvt, j: int, p: Plan) -> None:
    """Overwrite vehicle ``j``'s lane and profiles with a broadcast plan."""
    lane[j] = p.occupied_lane
    pv[:, j] = p.v0
    pa[:, j] = p.accel
    pvt[:, j] = p.target_speed


def _plans_ttc(snap, road, egos: list[int], cands: list[list[Plan]], world, horizon) -> np.ndarray:
    """TTC ``(K, m)`` of candidate plans ``cands[k]`` of ``egos[k]`` in ``world``."""
    lane_c = np.array([[p.lane for p in row] for row in cands], dtype=np.int64)
    v_c = np.array([[p.v0 for p in row] for row in cands], dtype=float)
    a_c = np.array([[p.accel for p in row] for row in cands], dtype=float)
    vt_c = np.array([[p.target_speed for p in row] for row in cands], dtype=float)
    ok = np.array([[p.lane_ok for p in row] for row in cands], dtype=bool)
    lane, pv, pa, pvt = world
    egos_a = np.asarray(egos, dtype=np.int64)
    ttc = candidate_ttc(snap, road, egos_a, lane_c, v_c, a_c, vt_c, lane, pv, pa, pvt, horizon)
    return np.where(ok, ttc, 0.0)


def action_ttc(
    snap: TrafficSnapshot,
    road: Road,
    av_index: int,
    action: int,
    plans: Mapping[int, Plan],
    horizon: float = 10.0,
) -> float:
    """TTC of AV ``av_index`` executing ``action`` while the AVs in ``plans`` follow theirs.

    Vehicles without a plan are evaluated under the three circumstances (minimum counts);
    ``plans[av_index]``, if present, is ignored. ``inf`` means no collision within
    ``horizon``.
    """
    plan = plan_for_action(snap, road, av_index, action)
    return float(_plans_ttc(snap, road, [int(av_index)], [[plan]], _world(snap, plans), horizon)[0, 0])


def plans_ttc(snap: TrafficSnapshot, road: Road, plans: Mapping[int, Plan], horizon: float = 10.0) -> dict[int, float]:
    """TTC of every planned AV given everyone's plans (one vectorised evaluation)."""
    egos = sorted(int(i) for i in plans)
    if not egos:
        return {}
    ttc = _plans_ttc(snap, road, egos, [[plans[i]] for i in egos], _world(snap, plans), horizon)
    return {i: float(t) for i, t in zip(egos, ttc[:, 0], strict=True)}


@dataclass(frozen=True)
class Replacement:
    """One action replaced by the safety check (TTCs at the moment of the decision)."""

    av_index: int
    proposed: int
    chosen: int
    ttc_before: float
    ttc_after: float


@dataclass(frozen=True)
class SCSResult:
    """Outcome of a safety check.

    Attributes:
        executed: AV index -> action to execute.
        replacements: records of the replaced actions, in priority order.
        ttc: AV index -> TTC of its executed action given every AV's final plan.
        initial_ttc: AV index -> TTC of its proposed action given all proposed plans.
        order: AV indices in priority order (riskiest first).
    """

    executed: dict[int, int]
    replacements: list[Replacement] = field(default_factory=list)
    ttc: dict[int, float] = field(default_factory=dict)
    initial_ttc: dict[int, float] = field(default_factory=dict)
    order: tuple[int, ...] = ()

    @property
    def replaced(self) -> dict[int, Replacement]:
        """Replacement records keyed by AV index."""
        return {r.av_index: r for r in self.replacements}


@runtime_checkable
class SafetyLayer(Protocol):
    """Anything that can veto/replace proposed actions of the AVs of a snapshot."""

    def check(self, snap: TrafficSnapshot, road: Road, proposed: Mapping[int, int]) -> SCSResult:
        """Return the actions to execute for ``proposed`` (AV snapshot index -> action)."""
        ...


class NoSafety:
    """Pass-through safety layer: executes the proposed actions unchanged.

    With ``compute_ttc`` the result still reports each AV's TTC (for logging/metrics).
    """

    def __init__(self, horizon: float = 10.0, compute_ttc: bool = True) -> None:
        self.horizon = horizon
        self.compute_ttc = compute_ttc

    def check(self, snap: TrafficSnapshot, road: Road, proposed: Mapping[int, int]) -> SCSResult:
        """Return ``proposed`` unchanged (plus TTCs if enabled)."""
        executed = {int(i): int(a) for i, a in proposed.items()}
        ttc: dict[int, float] = {}
        if self.compute_ttc and executed:
            plans = {i: plan_for_action(snap, road, i, a) for i, a in executed.items()}
            ttc = plans_ttc(snap, road, plans, self.horizon)
        return SCSResult(executed=executed, ttc=ttc, initial_ttc=dict(ttc), order=tuple(sorted(executed)))


class SafetyCheck:
    """The paper's multi-AV safety check (see module docstring).

    Args:
        threshold: TTC (s) below which an AV's proposed action is re-examined.
        horizon: TTC look-ahead (s); collisions later than this count as ``inf``.
    """

    def __init__(self, threshold: float = 3.0, horizon: float = 10.0) -> None:
        self.threshold = float(threshold)
        self.horizon = float(horizon)

    @staticmethod
    def _choose(ttcs: np.ndarray, proposed: int) -> int:
        """Highest TTC; ties keep ``proposed``, then IDLE, then the lowest index."""
        best = float(ttcs.max())
        tie = ttcs == best if math.isinf(best) else ttcs >= best - _TIE_RTOL * max(1.0, abs(best))
        if tie[proposed]:
            return proposed
        if tie[IDLE]:
            return IDLE
        return int(np.flatnonzero(tie)[0])

    def check(self, snap: TrafficSnapshot, road: Road, proposed: Mapping[int, int]) -> SCSResult:
        """Run Algorithms 1-2 on ``proposed`` (AV snapshot index -> action)."""
        prop = {int(i): int(a) for i, a in proposed.items()}
        if not prop:
            return SCSResult(executed={})
        avs = sorted(prop)
        plans = {i: plan_for_action(snap, road, i, prop[i]) for i in avs}
        world = _world(snap, plans)
        ttc0 = _plans_ttc(snap, road, avs, [[plans[i]] for i in avs], world, self.horizon)[:, 0]
        initial = {i: float(t) for i, t in zip(avs, ttc0, strict=True)}
        order = tuple(sorted(avs, key=lambda i: (initial[i], i)))

        executed = dict(prop)
        records: list[Replacement] = []
        for i in order:
            if not records and initial[i] >= self.threshold:
                # Nothing was re-broadcast yet, so the TTC is still the initial one; the
                # order is ascending, hence no later AV is below the threshold either.
                break
            cands = [plan_for_action(snap, road, i, a) for a in range(N_ACTIONS)]
            # One vectorised call gives the current TTC (proposed action) and all others.
            ttcs = _plans_ttc(snap, road, [i], [cands], world, self.horizon)[0]
            before = float(ttcs[prop[i]])
            if before >= self.threshold:
                continue
            chosen = self._choose(ttcs, prop[i])
            if chosen != prop[i]:
                executed[i] = chosen
                plans[i] = cands[chosen]
                _set_plan(*world, i, cands[chosen])
                records.append(Replacement(i, prop[i], chosen, before, float(ttcs[chosen])))

        if records:
            final = _plans_ttc(snap, road, avs, [[plans[i]] for i in avs], world, self.horizon)[:, 0]
            ttc = {i: float(t) for i, t in zip(avs, final, strict=True)}
        else:
            ttc = dict(initial)
        return SCSResult(executed=executed, replacements=records, ttc=ttc, initial_ttc=initial, order=order)
