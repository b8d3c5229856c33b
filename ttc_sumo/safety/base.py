"""Safety layers between the policy and SUMO: the protocols, their results, and the registry.

A safety layer sees the road-frame :class:`~ttc_sumo.state.snapshot.TrafficSnapshot` of a
decision and the AVs' proposed actions, and returns the actions to execute
(:meth:`SafetyLayer.check`). A layer that also acts *between* decisions, at every SUMO
step, implements :meth:`Supervisor.supervise` too (the env then reads the traffic every
SUMO step for it). The shipped layers, by their ``--safety`` names:

* ``none`` -- no layer;
* ``scs`` / ``scs-brake`` -- the paper's safety check system (:mod:`ttc_sumo.safety.scs`), the
  second with a safety-only BRAKE;
* ``shield`` -- the fail-safe shield (:mod:`ttc_sumo.safety.shield`);
* ``sumo`` -- not an object: SUMO's own safety for the AVs (safe speed, lane changes that
  respect the others' gaps), set up by the env (:mod:`ttc_sumo.safety.sumo_safety`).

Every choice of ``EnvConfig.safety`` and ``--safety`` is a :class:`SafetyLayerType` in
:data:`SAFETY_LAYERS`. A layer of your own is a class with ``check`` (and ``supervise`` if it
acts between decisions) plus one registration::

    from ttc_sumo.safety import SAFETY_LAYERS, SafetyLayerType

    SAFETY_LAYERS.register(
        "keep", SafetyLayerType("keeps every action", build=lambda ctx: KeepEverything(), label=lambda s: "keep")
    )
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Literal, Protocol, runtime_checkable

import numpy as np

from ttc_sumo.registry import Registry
from ttc_sumo.road.geometry import Road
from ttc_sumo.state.snapshot import TrafficSnapshot

#: How a layer changed an action at a decision: ``replaced`` by another admissible
#: action, or ``fallback``: no action was admissible and the fail-safe runs.
ReplacementKind = Literal["replaced", "fallback"]


@dataclass(frozen=True)
class Replacement:
    """One action replaced by a safety layer (TTCs at the moment of the decision)."""

    av_index: int
    proposed: int
    chosen: int
    ttc_before: float
    ttc_after: float
    kind: ReplacementKind = "replaced"


@dataclass(frozen=True)
class SafetyResult:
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


def check_agents(
    layer: SafetyLayer,
    snap: TrafficSnapshot,
    road: Road,
    proposed: Mapping[str, int],
    row: Mapping[str, int],
    channel: Any = None,
) -> tuple[dict[str, int], dict[str, dict[str, Any]]]:
    """Run ``layer`` on the agents' ``proposed`` actions (``row``: each agent's snapshot row; an
    agent without one keeps its action; ``channel``: the V2V channel, see
    :mod:`ttc_sumo.safety.v2v`; a faulty one hands the layer its receptions): the actions to
    execute, and per agent whose action was replaced its record ``{proposed, chosen, ttc_before,
    ttc_after, kind}``."""
    executed = dict(proposed)
    idx = {a: row[a] for a in proposed if a in row}
    by_row = {i: proposed[a] for a, i in idx.items()}
    if channel is None or channel.perfect:
        result = layer.check(snap, road, by_row)
    else:
        got = channel.broadcasts(snap.ids, list(idx.values()))
        result = layer.check(snap, road, by_row, broadcasts=got)  # type: ignore[call-arg]
    replaced = result.replaced
    records: dict[str, dict[str, Any]] = {}
    for a, i in idx.items():
        executed[a] = int(result.executed.get(i, proposed[a]))
        if i in replaced:
            r = replaced[i]
            records[a] = {
                "proposed": r.proposed,
                "chosen": r.chosen,
                "ttc_before": float(r.ttc_before),
                "ttc_after": float(r.ttc_after),
                "kind": getattr(r, "kind", "replaced"),
            }
    if channel is not None:
        channel.record(executed)
    return executed, records


@runtime_checkable
class SafetyLayer(Protocol):
    """Anything that can veto/replace proposed actions of the AVs of a snapshot."""

    def check(self, snap: TrafficSnapshot, road: Road, proposed: Mapping[int, int]) -> SafetyResult:
        """Return the actions to execute for ``proposed`` (AV snapshot index -> action)."""
        ...


@runtime_checkable
class MaskingLayer(Protocol):
    """A layer that can say beforehand which actions it would keep (the preemptive shield's mask)."""

    def admissible(self, snap: TrafficSnapshot, road: Road, avs: np.ndarray) -> np.ndarray:
        """``(len(avs), N_ACTIONS)`` bool for the AVs at snapshot rows ``avs``."""
        ...


@dataclass(frozen=True)
class StepView:
    """Every vehicle at one SUMO step in the road frame, and the AVs to supervise.

    Attributes:
        s, lane, speed, length: every vehicle's front position (m), road-frame lane, speed
            (m/s) and length (m).
        worst_decel: the hardest braking (m/s^2) each vehicle may do (the worst-case model,
            see :mod:`ttc_sumo.safety.worst_case`).
        is_static: static obstacles (they never move).
        changer: vehicles SUMO may change lanes (background vehicles, AVs handed to SUMO).
        ego: rows of the supervised AVs; ``accel``, ``decel``, ``desired``: theirs (vType
            accel and decel, and the speed their command gives them at the next step).
        barrier: ``s`` of the end of the acceleration lane (lane 0 ends there in a wall).
        min_gap: the AVs' vType ``minGap`` (m): SUMO's lane changer never puts a vehicle's rear
            closer than that in front of one.
        vehicle_accel: every vehicle's vType ``accel`` (m/s^2), the most it speeds up in a step.
    """

    s: np.ndarray
    lane: np.ndarray
    speed: np.ndarray
    length: np.ndarray
    worst_decel: np.ndarray
    is_static: np.ndarray
    changer: np.ndarray
    ego: np.ndarray
    accel: np.ndarray
    decel: np.ndarray
    desired: np.ndarray
    barrier: float
    min_gap: np.ndarray
    vehicle_accel: np.ndarray


@dataclass(frozen=True)
class SupervisorStep:
    """A supervising layer's answer at one SUMO step, one entry per supervised AV.

    Attributes:
        speeds: the next speeds; an entry below ``desired`` is a braking command.
        gap: the smallest gap (m) of the AV's fail-safe in the state as it is now: the
            invariant holds while it stays above the layer's ``margin`` (the monitor's number).
        leader: row of the vehicle the AV follows (-1: none).
        block: per vehicle of the view, whether SUMO must not change it lanes this step (its
            change would break an AV's invariant).
    """

    speeds: np.ndarray
    gap: np.ndarray
    leader: np.ndarray
    block: np.ndarray


@runtime_checkable
class Supervisor(Protocol):
    """A safety layer that also acts at every SUMO step between decisions, keeping an
    invariant whose gap must stay above :attr:`margin` (the env monitors it)."""

    margin: float

    def supervise(self, view: StepView) -> SupervisorStep:
        """The next speeds of the AVs ``view.ego``, with the invariant's gap of each now."""
        ...


class SafetySettings(Protocol):
    """The options a safety layer may read (an :class:`~ttc_sumo.envs.config.EnvConfig`)."""

    @property
    def ttc_threshold(self) -> float: ...

    @property
    def ttc_horizon(self) -> float: ...


@dataclass(frozen=True)
class LayerContext:
    """What a layer is built from: the scenario's timing and the env's options."""

    step_length: float
    steps_per_decision: int
    settings: SafetySettings


@dataclass(frozen=True)
class SafetyLayerType:
    """One choice of ``--safety``.

    Attributes:
        description: one line for ``--help`` and the docs.
        build: the layer object for an env (``None``: no object, e.g. ``none`` and ``sumo``).
        label: the short description of logs, frame titles and tables (e.g. ``scs(threshold=3.0)``).
        uses_threshold: whether ``ttc_threshold`` (``--ttc-threshold``) means something to it.
        sumo_guarded: the AVs drive under SUMO's own safety instead (no layer object).
        kernel_modules: files of the compiled kernel modules it runs.
        v2v: it models a faulty V2V channel (its ``check`` takes ``broadcasts``; scenarios with
            ``v2v`` loss or delay need it).
        failsafe: its invariant needs the worst-case model of :mod:`ttc_sumo.safety.worst_case`
            to hold in SUMO: the env then bounds the AVs' braking, gives them the lane-change
            headway, starts every AV with a fail-safe (the layer's ``start_speeds``) and monitors
            the invariant at every step.
    """

    description: str
    build: Callable[[LayerContext], SafetyLayer | None]
    label: Callable[[SafetySettings], str]
    uses_threshold: bool = False
    sumo_guarded: bool = False
    kernel_modules: tuple[str, ...] = ()
    v2v: bool = False
    failsafe: bool = False


SAFETY_LAYERS: Registry[SafetyLayerType] = Registry("safety layer")
"""Every safety layer by name: ``none``, ``scs``, ``scs-brake``, ``sumo``, ``shield``."""
SAFETY_LAYERS.register(
    "none", SafetyLayerType("no layer: the policy's actions as they are", lambda ctx: None, lambda s: "no-scs")
)
