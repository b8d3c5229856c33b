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
    layer: SafetyLayer, snap: TrafficSnapshot, road: Road, proposed: Mapping[str, int], row: Mapping[str, int]
) -> tuple[dict[str, int], dict[str, dict[str, Any]]]:
    """Run ``layer`` on the agents' ``proposed`` actions (``row``: each agent's snapshot row; an
    agent without one keeps its action): the actions to execute, and per agent whose action was
    replaced its record ``{proposed, chosen, ttc_before, ttc_after, kind}``."""
    executed = dict(proposed)
    idx = {a: row[a] for a in proposed if a in row}
    result = layer.check(snap, road, {i: proposed[a] for a, i in idx.items()})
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
    return executed, records


@runtime_checkable
class SafetyLayer(Protocol):
    """Anything that can veto/replace proposed actions of the AVs of a snapshot."""

    def check(self, snap: TrafficSnapshot, road: Road, proposed: Mapping[int, int]) -> SafetyResult:
        """Return the actions to execute for ``proposed`` (AV snapshot index -> action)."""
        ...


@dataclass(frozen=True)
class Following:
    """What each supervised AV has ahead at one SUMO step (parallel arrays, one entry per AV).

    Attributes:
        gap: bumper-to-bumper gap (m) to its leader in its lane; ``inf`` if none.
        speed, accel, decel: the AV's speed (m/s) and its vType accel/decel (m/s^2).
        desired: the speed (m/s) its command would give it at the next step.
        lead_speed, lead_decel, lead_static: the leader's speed, vType decel, and whether
            it is a static obstacle.
        barrier_gap: distance (m) from its front to the end of its lane where that end is a
            barrier (the acceleration lane); ``inf`` otherwise.
    """

    gap: np.ndarray
    speed: np.ndarray
    accel: np.ndarray
    decel: np.ndarray
    desired: np.ndarray
    lead_speed: np.ndarray
    lead_decel: np.ndarray
    lead_static: np.ndarray
    barrier_gap: np.ndarray


@runtime_checkable
class Supervisor(Protocol):
    """A safety layer that also acts at every SUMO step between decisions."""

    def supervise(self, following: Following) -> np.ndarray:
        """Next-step speeds, one per AV of ``following``; an entry below ``desired`` is a
        braking command."""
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
    """

    description: str
    build: Callable[[LayerContext], SafetyLayer | None]
    label: Callable[[SafetySettings], str]
    uses_threshold: bool = False
    sumo_guarded: bool = False
    kernel_modules: tuple[str, ...] = ()


SAFETY_LAYERS: Registry[SafetyLayerType] = Registry("safety layer")
"""Every safety layer by name: ``none``, ``scs``, ``scs-brake``, ``sumo``, ``shield``."""
SAFETY_LAYERS.register(
    "none", SafetyLayerType("no layer: the policy's actions as they are", lambda ctx: None, lambda s: "no-scs")
)
