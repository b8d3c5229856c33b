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
   threshold, the TTC of all five actions (six with ``brake``: BRAKE) is evaluated and the
   highest wins (ties: keep the proposed action, then IDLE, then the lowest action index);
   the AV broadcasts the new plan;
4. the final TTC of every AV is evaluated against everyone's final plans.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ttc_sumo.kernels import ttc as ttc_kernels
from ttc_sumo.kernels.ttc import choose_action, plans_ttc_kernel, safety_check_kernel
from ttc_sumo.road.geometry import Road
from ttc_sumo.safety.base import SAFETY_LAYERS, LayerContext, Replacement, SafetyLayerType, SafetyResult, SafetySettings
from ttc_sumo.safety.v2v import Broadcasts
from ttc_sumo.state.actions import ACTION_STEPS, ACTION_TABLE, N_ACTIONS, N_ALL_ACTIONS, Action
from ttc_sumo.state.snapshot import TrafficSnapshot, snapshot_columns

#: The actions as plain ints, for callers of the safety check (defined in ttc_sumo.state.actions).
LANE_LEFT, IDLE, LANE_RIGHT, FASTER, SLOWER = (int(a) for a in Action)
#: Speed change (m/s) of the accelerating / decelerating circumstances of non-planned vehicles.
CIRCUMSTANCE_DV = 5.0
_TIE_RTOL = 1e-9
#: Road-frame lane offsets of the lane changes (LANE_DELTA +1 / -1): exist_left / exist_right.
_SIDE_OFFSETS = np.array([[1, -1]])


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
    FASTER / SLOWER move the target index by one (clamped); IDLE keeps both; the
    safety-only BRAKE (5) keeps both but aims at speed 0. The speed moves toward the target
    speed (capped at ``max_speed``) at ``+accel`` or ``-decel``.
    """
    i = int(av_index)
    action = int(action)
    if not 0 <= action < N_ALL_ACTIONS:
        raise ValueError(f"unknown action {action}")
    ts = np.asarray(road.target_speeds, dtype=float)
    lane_step, speed_step, stops = ACTION_STEPS[action]
    from_lane = int(snap.lane[i])
    lane = from_lane + lane_step
    last = ts.size - 1
    ti = min(max(min(max(int(snap.target_index[i]), 0), last) + speed_step, 0), last)  # as next_target_index
    v = float(snap.speed[i])
    vt = 0.0 if stops else min(float(ts[ti]), float(snap.max_speed[i]))
    accel = float(snap.accel[i]) if vt > v else (-float(snap.decel[i]) if vt < v else 0.0)
    lane_ok = lane == from_lane or bool(road.lane_exists(lane, snap.s[i]))
    return Plan(lane, v, accel, vt, ti, lane_ok, from_lane)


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


def _plan_columns(cands: list[list[Plan]]) -> tuple[np.ndarray, ...]:
    """The candidate plans' lane, start speed, acceleration, target speed and lane existence, ``(K, m)`` each."""
    rows = [[(p.lane, p.v0, p.accel, p.target_speed, p.lane_ok) for p in row] for row in cands]
    table = np.array(rows, dtype=object).reshape(len(cands), -1, 5)
    return (
        table[..., 0].astype(np.int64),
        table[..., 1].astype(float),
        table[..., 2].astype(float),
        table[..., 3].astype(float),
        table[..., 4].astype(bool),
    )


def _plans_ttc(snap, road, egos: list[int], cands: list[list[Plan]], world, horizon) -> np.ndarray:
    """TTC ``(K, m)`` of candidate plans ``cands[k]`` of ``egos[k]`` in ``world``."""
    lane_c, v_c, a_c, vt_c, ok = _plan_columns(cands)
    lane, pv, pa, pvt = world
    # Compiled equivalent of the numpy candidate_ttc (frozen in ttc_reference) and np.where(ok, ttc, 0).
    return plans_ttc_kernel(
        np.ascontiguousarray(snap.s, dtype=float),
        np.ascontiguousarray(snap.length, dtype=float),
        np.ascontiguousarray(road.barriers, dtype=float).reshape(-1),
        np.ascontiguousarray(egos, dtype=np.int64),
        lane_c,
        v_c,
        a_c,
        vt_c,
        ok,
        np.ascontiguousarray(lane, dtype=np.int64),
        np.ascontiguousarray(pv, dtype=float),
        np.ascontiguousarray(pa, dtype=float),
        np.ascontiguousarray(pvt, dtype=float),
        float(horizon),
    )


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


SCSResult = SafetyResult
"""The safety check's result (the name the SCS had before :mod:`ttc_sumo.safety.base`)."""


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
        brake: also consider the safety-only BRAKE (5): keep the lane and decelerate to a
            standstill. The paper's SCS (``False``) can only pick among the policy's five
            actions, whose lowest target speed (20 m/s by default) cannot avoid a stopped
            or slow vehicle ahead when the side lanes are unsafe. BRAKE wins only when its
            TTC is strictly the highest (ties keep the proposed action, then IDLE, ...).
    """

    def __init__(self, threshold: float = 3.0, horizon: float = 10.0, brake: bool = False) -> None:
        self.threshold = float(threshold)
        self.horizon = float(horizon)
        self.brake = bool(brake)

    @staticmethod
    def _choose(ttcs: np.ndarray, proposed: int) -> int:
        """Highest TTC; ties keep ``proposed``, then IDLE, then the lowest index (the
        kernel's own rule, :func:`ttc_sumo.kernels.ttc.choose_action`)."""
        return int(choose_action(np.asarray(ttcs, dtype=float), int(proposed), IDLE, _TIE_RTOL))

    def check(
        self, snap: TrafficSnapshot, road: Road, proposed: Mapping[int, int], broadcasts: Broadcasts | None = None
    ) -> SCSResult:
        """Run Algorithms 1-2 on ``proposed`` (AV snapshot index -> action); with ``broadcasts``
        (a lossy or late V2V channel), :meth:`_check_received`.

        The whole algorithm runs in one compiled call (:func:`ttc_sumo.kernels.ttc.safety_check_kernel`):
        the five plans of every AV are built once, lane existence is looked up once for all
        AVs, and only the pairs that matter are evaluated (vehicles in the plan's lane; one
        evaluation instead of three for vehicles whose circumstances coincide, e.g. planned
        AVs; the proposed action's TTC is reused while nothing has been re-broadcast). The
        result is the one of the step-by-step description in the module docstring.
        """
        prop = {int(i): int(a) for i, a in proposed.items()}
        if not prop:
            return SCSResult(executed={})
        for a in prop.values():
            if not 0 <= a < N_ACTIONS:
                raise ValueError(f"unknown action {a}")
        if broadcasts is not None:
            return self._check_received(snap, road, prop, broadcasts)
        avs = sorted(prop)
        out = _run_kernel(
            snap, road, prop, avs, N_ALL_ACTIONS if self.brake else N_ACTIONS, self.threshold, self.horizon
        )
        initial_a, order_a, executed_a, n_rec, rec_k, rec_chosen, rec_before, rec_after, final_a = out
        initial = dict(zip(avs, initial_a.tolist(), strict=True))
        order = tuple(avs[k] for k in order_a.tolist())
        executed = dict(prop)
        records: list[Replacement] = []
        for k, chosen, before, after in zip(
            rec_k[:n_rec].tolist(),
            rec_chosen[:n_rec].tolist(),
            rec_before[:n_rec].tolist(),
            rec_after[:n_rec].tolist(),
            strict=True,
        ):
            i = avs[k]
            executed[i] = chosen
            records.append(Replacement(i, prop[i], chosen, before, after))
        ttc = dict(zip(avs, final_a.tolist(), strict=True)) if records else dict(initial)
        return SCSResult(executed=executed, replacements=records, ttc=ttc, initial_ttc=initial, order=order)

    def _check_received(self, snap: TrafficSnapshot, road: Road, prop: dict[int, int], b: Broadcasts) -> SCSResult:
        """The algorithm with each AV knowing only the plans it received (:mod:`~ttc_sumo.safety.v2v`):
        a sender it did not hear is a vehicle without a plan (the three circumstances), a late one
        executes its old action. The same steps as the compiled one, per receiver (slower)."""
        n_act, h = N_ALL_ACTIONS if self.brake else N_ACTIONS, self.horizon
        avs = sorted(prop)
        initial = {i: action_ttc(snap, road, i, prop[i], _received_plans(snap, road, i, prop, b), h) for i in avs}
        order = tuple(sorted(avs, key=lambda i: (initial[i], avs.index(i))))
        current, records = dict(prop), []
        for i in order:
            plans = _received_plans(snap, road, i, current, b)
            before = action_ttc(snap, road, i, prop[i], plans, h)
            if before >= self.threshold:
                continue
            ttcs = [before if a == prop[i] else action_ttc(snap, road, i, a, plans, h) for a in range(n_act)]
            chosen = self._choose(np.array(ttcs), prop[i])
            if chosen != prop[i]:
                current[i] = chosen
                records.append(Replacement(i, prop[i], chosen, before, ttcs[chosen]))
        ttc = {i: action_ttc(snap, road, i, current[i], _received_plans(snap, road, i, current, b), h) for i in avs}
        return SCSResult(executed=current, replacements=records, ttc=ttc, initial_ttc=initial, order=order)


def _received_plans(
    snap: TrafficSnapshot, road: Road, i: int, current: Mapping[int, int], b: Broadcasts
) -> dict[int, Plan]:
    """The plans AV ``i`` has of the others: on time, their ``current`` ones it heard; late, the
    actions it heard they executed ``b.delay`` decisions ago (taken as what they do now)."""
    out = {}
    for j, action in current.items():
        if j == i or not b.heard[i, j]:
            continue
        a = b.stale.get(j) if b.delay > 0 else action
        if a is not None:
            out[j] = plan_for_action(snap, road, j, a)
    return out


def _run_kernel(
    snap: TrafficSnapshot,
    road: Road,
    prop: dict[int, int],
    avs: list[int],
    n_actions: int,
    threshold: float,
    horizon: float,
) -> tuple:
    """:func:`ttc_sumo.kernels.ttc.safety_check_kernel` on ``prop`` (AVs ``avs``, sorted)."""
    n = len(snap)
    if avs[0] < -n or avs[-1] >= n:
        raise IndexError(f"AV index out of range for a snapshot of {n} vehicles")
    pos = np.array([i + n if i < 0 else i for i in avs] if avs[0] < 0 else avs, dtype=np.int64)
    cols = snapshot_columns(snap, road)
    s, lane = cols[0], cols[2]
    # Whether lane + 1 / lane - 1 exists at each AV's s: one lookup for all AVs.
    exists = road.lane_exists(lane[pos][:, None] + _SIDE_OFFSETS, s[pos][:, None])
    return safety_check_kernel(
        *cols,
        pos,
        np.array([prop[i] for i in avs], dtype=np.int64),
        np.ascontiguousarray(exists[:, 0], dtype=bool),
        np.ascontiguousarray(exists[:, 1], dtype=bool),
        ACTION_TABLE,
        n_actions,
        IDLE,
        threshold,
        horizon,
        CIRCUMSTANCE_DV,
        _TIE_RTOL,
    )


def risk_order(
    snap: TrafficSnapshot, road: Road, actions: Mapping[int, int], horizon: float = 10.0
) -> tuple[dict[int, float], tuple[int, ...]]:
    """The paper's risk measure: every AV's TTC given everyone's plans for ``actions`` (BRAKE
    allowed), and the AVs ordered by it, lowest first (ties by index), in one compiled call."""
    prop = {int(i): int(a) for i, a in actions.items()}
    if not prop:
        return {}, ()
    avs = sorted(prop)
    initial_a, order_a, *_ = _run_kernel(snap, road, prop, avs, N_ALL_ACTIONS, 0.0, horizon)
    return dict(zip(avs, initial_a.tolist(), strict=True)), tuple(avs[k] for k in order_a.tolist())


def _scs_layer(description: str, brake: bool) -> SafetyLayerType:
    def build(ctx: LayerContext) -> SafetyCheck:
        return SafetyCheck(ctx.settings.ttc_threshold, ctx.settings.ttc_horizon, brake=brake)

    def label(settings: SafetySettings) -> str:
        return f"scs(threshold={settings.ttc_threshold}{', brake' if brake else ''})"

    return SafetyLayerType(
        description, build, label, uses_threshold=True, kernel_modules=(ttc_kernels.__file__,), v2v=True
    )


SAFETY_LAYERS.register("scs", _scs_layer("the paper's TTC safety check system (SCS)", brake=False))
SAFETY_LAYERS.register("scs-brake", _scs_layer("the SCS that may also brake to a standstill (not in the paper)", True))
