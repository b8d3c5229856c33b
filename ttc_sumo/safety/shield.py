"""The fail-safe shield (``--safety shield``): a safety layer that keeps every AV able to stop.

**Invariant.** At every SUMO step every AV keeps a fail-safe manoeuvre: braking in its lane at
its own ``decel`` to a standstill without touching anything ahead, even if that vehicle brakes
from now on at the hardest the worst-case model of :mod:`ttc_sumo.safety.worst_case` allows it
(a background car at its ``emergencyDecel``, an AV at its ``decel``); static obstacles and the
end of the acceleration lane (``barrier_clearance`` before it, so that a waiting AV is not
counted as a barrier hit) are walls. The math is in :mod:`ttc_sumo.kernels.failsafe`, at
SUMO-step resolution with SUMO's own update rule. The env enforces the model's premises and
monitors the invariant at every step (:mod:`ttc_sumo.safety.supervision`); the induction base
is :meth:`Shield.start_speeds`.

**At a decision** (:meth:`Shield.check`), AVs are resolved in the paper's priority order
(the TTC of their proposed plans, lowest first, as the SCS orders them) with V2V
broadcast: the plans of resolved AVs are final, the others' are their proposed ones (an
unresolved AV counts in its lane). An action is *admissible* if, executed for the whole
decision period step by step, the fail-safe exists at every step; a lane change also needs it
in the target lane toward the new leader, no contact in its first step (still in the old lane),
to leave lane 0 before that step's move would reach the lane's end, and the new follower must
keep its gap: a planned AV its own fail-safe toward the AV, a SUMO-driven vehicle the secure
gap of its own car-following model (SUMO's ``getSecureGap`` formula for Krauss or IDM) and a
gap in which it stops braking at its ``decel``. With a faulty V2V channel
(:mod:`ttc_sumo.safety.v2v`), an AV whose plan was not heard in time may do the worst its
dynamics allow (any lane it can reach; braking ahead, accelerating behind). The proposed action
stays if admissible; otherwise the admissible action closest to it that does not lead away
from the exit wins (ties: one toward the exit, then the faster one); if none is admissible,
the fail-safe itself (``BRAKE``, a ``fallback``). ``--safety shield-yield`` replaces a blocked
change toward the exit by the slowest admissible action instead (the AV drops back behind what
blocks it); ``--safety shield-seek`` by the fastest admissible in-lane action after which the
change is predicted admissible, and does not count a SUMO car behind the AV on its edge as
changing into the AV's target lane in the same step (SUMO decides it after the AV's change:
``Shield(lane_change_order=True)``); ``--safety shield-least`` falls back more
cheaply: the AV keeps its lane (its proposal if that keeps it, else ``IDLE``) and the step
supervision below brakes it only as much as each SUMO step needs. The invariant's induction
step is that supervision (braking at ``decel`` always keeps a fail-safe that held one step
before), so the proof is the same; only the speed thrown away differs.

**Between decisions** (:meth:`Shield.supervise`, every SUMO step), an AV whose next step
would break the invariant gets the least braking that keeps it (RSS's proper response), at
most its ``decel``; and a vehicle SUMO drives that would change lanes in front of an AV closer
than its fail-safe allows is held in its lane for that step.

A ramp AV that cannot merge therefore stops before the end of the acceleration lane (the
wall) and changes lanes when a gap admits it; it waits at most until the episode's time
limit, and then counts as a timeout.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from ttc_sumo.kernels import failsafe
from ttc_sumo.kernels.failsafe import (
    failsafe_start_speeds,
    failsafe_step,
    plan_speeds,
    shield_candidates,
    shield_masks,
    shield_resolve,
)
from ttc_sumo.road.geometry import MAIN_RIGHT, Road
from ttc_sumo.safety.base import (
    SAFETY_LAYERS,
    Replacement,
    ReplacementKind,
    SafetyLayerType,
    SafetyResult,
    StepView,
    SupervisorStep,
)
from ttc_sumo.safety.scs import risk_order
from ttc_sumo.safety.v2v import Broadcasts
from ttc_sumo.state.actions import BRAKE, LANE_DELTA, N_ACTIONS, SPEED_DELTA, STOPS, Action
from ttc_sumo.state.snapshot import TrafficSnapshot

#: Default gap (m) kept above contact in every fail-safe check.
DEFAULT_MARGIN = 0.5
#: Default distance (m) before the end of the acceleration lane that counts as its wall
#: (the env calls an AV whose front comes within 1 m of the end a barrier hit).
DEFAULT_BARRIER_CLEARANCE = 1.0
#: Slack (m) of the start check: SUMO takes start positions and speeds to the millimetre.
START_ROUNDING = 0.005
#: SUMO's default ``tau`` (s): our vTypes do not set it.
SUMO_HEADWAY = 1.0
_KINDS: dict[int, ReplacementKind] = {1: "replaced", 2: "fallback"}


class Shield:
    """The fail-safe safety layer (see the module docstring).

    Args:
        step_length: SUMO step (s).
        steps_per_decision: SUMO steps between two decisions.
        margin: gap (m) kept above contact in every check.
        barrier_clearance: the wall of the acceleration lane stands this far (m) before its end.
        headway: SUMO-driven followers' ``tau`` (s).
        speed_tol: resolution (m/s) of the least braking between decisions.
        fallback: ``"brake"`` (``BRAKE`` for the whole decision period) or ``"least"`` (keep the
            lane, the step supervision brakes as needed): with no admissible action.
        replacement: ``"nearest"`` (the admissible action nearest the proposal, faster first) or
            ``"yield"`` (a blocked lane change toward the exit becomes the slowest admissible
            action: the AV drops back to let the blocker pass) or ``"seek"`` (such a change becomes
            the fastest admissible in-lane action after which, in a constant-speed prediction of
            the others, the change would be admissible; else as ``"yield"``). Which admissible
            action replaces a proposal never touches the proof.
        lane_change_order: count on SUMO's lane-change order. A SUMO-driven car in the lane
            beyond the target of an AV's change counts in the target (it may change there in the
            same step) unless, after the step's move, it is behind the AV on the same multi-lane
            edge: SUMO's lane changer takes an edge's vehicles front to back, so that car decides
            with the AV already in the target lane and changes behind it only past its own gap
            test, as at any other step (the premise the new-follower check rests on anyway).
    """

    name = "shield"

    def __init__(
        self,
        step_length: float,
        steps_per_decision: int,
        *,
        margin: float = DEFAULT_MARGIN,
        barrier_clearance: float = DEFAULT_BARRIER_CLEARANCE,
        headway: float = SUMO_HEADWAY,
        speed_tol: float = 0.01,
        fallback: Literal["brake", "least"] = "brake",
        replacement: Literal["nearest", "yield", "seek"] = "nearest",
        lane_change_order: bool = False,
    ) -> None:
        if step_length <= 0 or steps_per_decision < 1:
            raise ValueError(
                f"need step_length > 0 and steps_per_decision >= 1, got {step_length}, {steps_per_decision}"
            )
        if margin < 0 or barrier_clearance < 0 or speed_tol <= 0:
            raise ValueError("margin and barrier_clearance must be >= 0 and speed_tol > 0")
        if fallback not in ("brake", "least"):
            raise ValueError(f"fallback must be 'brake' or 'least', got {fallback!r}")
        if replacement not in ("nearest", "yield", "seek"):
            raise ValueError(f"replacement must be 'nearest', 'yield' or 'seek', got {replacement!r}")
        self.fallback = fallback
        self.replacement = replacement
        self.lane_change_order = bool(lane_change_order)
        self.dt = float(step_length)
        self.steps = int(steps_per_decision)
        self.margin = float(margin)
        self.barrier_clearance = float(barrier_clearance)
        self.headway = float(headway)
        self.speed_tol = float(speed_tol)
        self._prepared: tuple[TrafficSnapshot, bytes, _Prepared] | None = None

    def _prepare(self, snap: TrafficSnapshot, road: Road, avs: np.ndarray) -> _Prepared:
        """The columns, every AV's candidate plans and the worst prefixes of one snapshot, kept
        for the next call on the same snapshot and AVs (the mask, then the decision's check)."""
        key = avs.tobytes()
        if self._prepared is not None and self._prepared[0] is snap and self._prepared[1] == key:
            return self._prepared[2]
        cols = _columns(snap)
        candidates = self._candidates(snap, road, avs, cols)
        prep = _Prepared(cols, *candidates, _worst_prefixes(cols, self.dt, candidates[3].shape[2]))
        self._prepared = (snap, key, prep)
        return prep

    def check(
        self, snap: TrafficSnapshot, road: Road, proposed: Mapping[int, int], broadcasts: Broadcasts | None = None
    ) -> SafetyResult:
        """Resolve the proposed actions (AV snapshot index -> action) in priority order; with
        ``broadcasts`` (a lossy or late V2V channel), each AV only against the plans it received
        on time, the worst its dynamics allow for the others."""
        prop = _validated(proposed, len(snap))
        if not prop:
            return SafetyResult(executed={})
        # The paper's priority order: the TTC of the proposed plans.
        initial, order = risk_order(snap, road, prop)
        avs = np.array(sorted(prop), dtype=np.int64)
        position = {int(i): k for k, i in enumerate(avs)}
        prep = self._prepare(snap, road, avs)
        cols, lane_to, tindex, vt, prefix = prep.cols, prep.lane_to, prep.tindex, prep.vt, prep.prefix
        s, lane, speed = cols["s"], cols["lane"], cols["speed"]
        exit_start = road.exit_range[0]
        goal = np.where(np.isfinite(exit_start) & (s[avs] >= exit_start), 0, MAIN_RIGHT).astype(np.int64)
        executed_a, kind = shield_resolve(
            np.array([position[i] for i in order], dtype=np.int64),
            avs,
            np.array([prop[int(i)] for i in avs], dtype=np.int64),
            goal,
            lane_to,
            tindex,
            vt,
            prefix,
            N_ACTIONS,
            BRAKE,
            int(Action.IDLE) if self.fallback == "least" else -1,
            self.replacement in ("yield", "seek"),
            self.replacement == "seek",
            s,
            cols["length"],
            speed,
            cols["accel"],
            cols["decel"],
            cols["worst"],
            cols["max_speed"],
            cols["is_static"],
            cols["min_gap"],
            cols["idm"],
            lane,
            _heard(broadcasts, avs, len(snap)),
            prep.worst_prefix,
            _barriers(road),
            self._edges(road),
            self.barrier_clearance,
            _exit_end(road),
            self.headway,
            self.dt,
            self.margin,
        )
        executed = {int(i): int(a) for i, a in zip(avs, executed_a, strict=True)}
        return _result(
            snap, road, prop, executed, {int(i): int(k) for i, k in zip(avs, kind, strict=True)}, initial, order
        )

    def admissible(self, snap: TrafficSnapshot, road: Road, avs: np.ndarray) -> np.ndarray:
        """``(len(avs), N_ACTIONS)`` bool: the actions of the AVs at snapshot rows ``avs`` that the
        shield keeps whatever the other AVs choose (no plan heard: each may do the worst its
        dynamics allow), the preemptive shield's mask. An action outside it may still be kept at
        the decision (under the plans actually proposed); one inside it is replaced only if a
        plan broadcast at the decision needs it (counted as an intervention)."""
        avs = np.asarray(avs, dtype=np.int64)
        if avs.size == 0:
            return np.zeros((0, N_ACTIONS), dtype=bool)
        order = np.argsort(avs, kind="stable")  # the check's AV order: its next call reuses the plans
        p = self._prepare(snap, road, np.ascontiguousarray(avs[order]))
        c = p.cols
        sorted_masks = shield_masks(
            np.ascontiguousarray(avs[order]), p.lane_to, p.prefix, N_ACTIONS, c["s"], c["length"], c["speed"],
            c["accel"], c["decel"], c["worst"], c["max_speed"], c["is_static"], c["min_gap"], c["idm"], c["lane"],
            p.worst_prefix, _barriers(road), self._edges(road), self.barrier_clearance, _exit_end(road), self.headway,
            self.dt, self.margin,
        )  # fmt: skip
        out = np.empty_like(sorted_masks)
        out[order] = sorted_masks
        return out

    def _edges(self, road: Road) -> np.ndarray:
        """The multi-lane edges where SUMO's lane-change order counts (none unless ``lane_change_order``)."""
        if not self.lane_change_order:
            return np.zeros((0, 2))
        return np.ascontiguousarray(road.adjacent_ranges, dtype=float).reshape(-1, 2)

    def _candidates(
        self, snap: TrafficSnapshot, road: Road, avs: np.ndarray, cols: dict[str, np.ndarray]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Every AV's plan for every action (:func:`~ttc_sumo.kernels.failsafe.shield_candidates`)."""
        return shield_candidates(
            avs,
            cols["s"],
            cols["lane"],
            cols["speed"],
            cols["accel"],
            cols["decel"],
            cols["max_speed"],
            np.ascontiguousarray(snap.target_index, dtype=np.int64),
            np.ascontiguousarray(road.target_speeds, dtype=float),
            np.ascontiguousarray(road.adjacent_ranges, dtype=float).reshape(-1, 2),
            LANE_DELTA,
            SPEED_DELTA,
            STOPS,
            self.dt,
            self.steps,
        )

    def supervise(self, view: StepView) -> SupervisorStep:
        """The least braking of each AV that keeps its fail-safe, and its fail-safe gap now
        (see the module docstring). The view's arrays go to the compiled kernel as they are:
        contiguous, float (``ego``, ``lane``: int64; ``is_static``, ``changer``: bool)."""
        v = view
        if v.ego.size == 0:
            return SupervisorStep(np.zeros(0), np.zeros(0), np.zeros(0, dtype=np.int64), np.zeros(v.s.size, dtype=bool))
        leader, gap, speeds, block = failsafe_step(
            v.ego,
            v.s,
            v.lane,
            v.speed,
            v.length,
            v.worst_decel,
            v.is_static,
            v.changer,
            v.accel,
            v.decel,
            v.desired,
            v.min_gap,
            v.vehicle_accel,
            float(v.barrier),
            self.barrier_clearance,
            self.dt,
            self.margin,
            self.speed_tol,
        )
        return SupervisorStep(speeds, gap, leader, block)

    def start_speeds(self, view: StepView) -> np.ndarray:
        """The induction base: the highest start speed up to its spawn speed (``view.speed``) with
        which each vehicle ``view.ego`` starts with a fail-safe (braking at its ``view.decel``);
        ``-1`` for one that has none even standing (:func:`~ttc_sumo.kernels.failsafe.failsafe_start_speeds`)."""
        v, f, i = view, _floats, np.ascontiguousarray
        return failsafe_start_speeds(
            i(v.ego, dtype=np.int64),
            f(v.s),
            i(v.lane, dtype=np.int64),
            f(v.speed),
            f(v.length),
            f(v.worst_decel),
            i(v.is_static, dtype=bool),
            f(_scatter(v.ego, v.decel, v.s.size)),
            f(_wall(v, self.barrier_clearance)),
            self.dt,
            self.margin + START_ROUNDING,
            self.speed_tol,
        )


@dataclass(frozen=True)
class _Prepared:
    cols: dict[str, np.ndarray]
    lane_to: np.ndarray
    tindex: np.ndarray
    vt: np.ndarray
    prefix: np.ndarray
    worst_prefix: np.ndarray


def _result(
    snap: TrafficSnapshot,
    road: Road,
    prop: dict[int, int],
    executed: dict[int, int],
    kind: dict[int, int],
    initial: dict[int, float],
    order: tuple[int, ...],
) -> SafetyResult:
    """The check's result: the replacements (``kind``: 0 kept, 1 replaced, 2 fallback) with their TTCs."""
    changed = {i for i, k in kind.items() if k}
    final = risk_order(snap, road, executed)[0] if changed else dict(initial)
    records = [
        Replacement(i, prop[i], executed[i], initial[i], final[i], _KINDS[kind[i]]) for i in order if i in changed
    ]
    return SafetyResult(executed=executed, replacements=records, ttc=final, initial_ttc=initial, order=order)


def _heard(broadcasts: Broadcasts | None, avs: np.ndarray, n: int) -> np.ndarray:
    """``(len(avs), n)``: whose current plans each AV received (late messages carry none)."""
    if broadcasts is None:
        return np.ones((avs.size, n), dtype=bool)
    if broadcasts.delay > 0:
        out = np.zeros((avs.size, n), dtype=bool)
        out[np.arange(avs.size), avs] = True
        return out
    return np.ascontiguousarray(broadcasts.heard[avs], dtype=bool)


def _worst_prefixes(cols: dict[str, np.ndarray], dt: float, steps: int) -> np.ndarray:
    """Per vehicle, its speeds over a decision period accelerating toward its top speed: what an
    AV whose plan was not heard may do behind another (the worst its dynamics allow)."""
    out = np.zeros((cols["s"].size, steps))
    for j in range(out.shape[0]):
        plan_speeds(cols["speed"][j], cols["max_speed"][j], cols["accel"][j], cols["decel"][j], dt, out[j])
    return out


def _barriers(road: Road) -> np.ndarray:
    return np.ascontiguousarray(road.barriers, dtype=float).reshape(-1)


def _exit_end(road: Road) -> float:
    """``s`` of the end of the deceleration lane (-inf without an exit)."""
    return float(road.exit_range[1]) if np.isfinite(road.exit_range[1]) else -np.inf


def _wall(view: StepView, clearance: float) -> np.ndarray:
    """Per AV of the view, the wall ``clearance`` before the end of the acceleration lane if it is
    in lane 0 before that end, else inf."""
    ego_s, ego_lane = view.s[view.ego], view.lane[view.ego]
    return np.where((ego_lane == 0) & (ego_s <= view.barrier), view.barrier - clearance, np.inf)


def _scatter(rows: np.ndarray, values: np.ndarray, n: int) -> np.ndarray:
    out = np.zeros(n)
    out[rows] = values
    return out


def _floats(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=float)


def _validated(proposed: Mapping[int, int], n: int) -> dict[int, int]:
    out = {}
    for i, a in proposed.items():
        if not 0 <= int(a) < N_ACTIONS:
            raise ValueError(f"unknown action {a}")
        if not -n <= int(i) < n:
            raise IndexError(f"AV index {i} out of range for a snapshot of {n} vehicles")
        out[int(i) % n] = int(a)
    return out


def _columns(snap: TrafficSnapshot) -> dict[str, np.ndarray]:
    n = len(snap)
    return {
        "s": np.ascontiguousarray(snap.s, dtype=float),
        "length": np.ascontiguousarray(snap.length, dtype=float),
        "lane": np.ascontiguousarray(snap.lane, dtype=np.int64),
        "speed": np.ascontiguousarray(snap.speed, dtype=float),
        "accel": np.ascontiguousarray(snap.accel, dtype=float),
        "decel": np.ascontiguousarray(snap.decel, dtype=float),
        "worst": np.ascontiguousarray(snap.worst_decel if snap.worst_decel is not None else snap.decel, dtype=float),
        "max_speed": np.ascontiguousarray(snap.max_speed, dtype=float),
        "is_static": np.ascontiguousarray(snap.is_static, dtype=bool),
        "min_gap": np.ascontiguousarray(snap.min_gap if snap.min_gap is not None else np.full(n, 2.5), dtype=float),
        "idm": np.ascontiguousarray(snap.idm if snap.idm is not None else np.zeros(n, dtype=bool), dtype=bool),
    }


def _shield_layer(name: str, description: str, **options: Any) -> SafetyLayerType:
    """The registry entry of a shield variant: a :class:`Shield` built with ``options``."""
    return SafetyLayerType(
        description,
        build=lambda ctx: Shield(ctx.step_length, ctx.steps_per_decision, **options),
        label=lambda s: name,
        kernel_modules=(failsafe.__file__,),
        v2v=True,
        failsafe=True,
    )


for _name, _description, _options in (
    ("shield", "the fail-safe shield: every AV keeps a way to stop at every SUMO step (beyond the paper)", {}),
    (
        "shield-least",
        "the shield with a cheaper fallback: no admissible action keeps the lane and brakes only as much as each "
        "SUMO step needs (beyond the paper)",
        {"fallback": "least"},
    ),
    (
        "shield-yield",
        "the shield whose replacement of a blocked lane change toward the exit slows the AV down, so it drops "
        "back behind what blocks it (beyond the paper)",
        {"replacement": "yield"},
    ),
    (
        "shield-seek",
        "the yielding shield that seeks the gap: a blocked lane change toward the exit becomes the fastest action "
        "after which the change is predicted to be admissible, and a car behind the AV on the same edge counts as "
        "SUMO orders it, after the AV's change (beyond the paper)",
        {"replacement": "seek", "lane_change_order": True},
    ),
):
    SAFETY_LAYERS.register(_name, _shield_layer(_name, _description, **_options))
