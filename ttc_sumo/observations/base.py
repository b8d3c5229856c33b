"""What an observation type is, and the registry of them (:data:`OBSERVATIONS`).

An observation type turns one decision's state into one observation per AV. It is an object
with a :attr:`~ObservationType.description`, a :meth:`~ObservationType.space` and an
:meth:`~ObservationType.observe`; registered under a name, it becomes a choice of
``EnvConfig.obs`` and of the CLI's ``--obs`` (see :mod:`ttc_sumo.registry`)::

    from ttc_sumo.observations import OBSERVATIONS, ObservationInput

    class Speeds:
        description = "each AV's own speed / 40 m/s"
        needs_positions = False
        kernel_modules = ()

        def space(self, settings):
            return gymnasium.spaces.Box(0.0, 1.0, (1,), dtype=np.float32)

        def observe(self, inp: ObservationInput) -> np.ndarray:
            return (inp.readings.speed[inp.ego, None] / 40.0).astype(np.float32)

    OBSERVATIONS.register("speeds", Speeds())
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from gymnasium import spaces

from ttc_sumo.registry import Registry
from ttc_sumo.road.lanes import LaneMap
from ttc_sumo.state.actions import N_ACTIONS
from ttc_sumo.state.readings import VehicleReadings
from ttc_sumo.state.snapshot import TrafficSnapshot


class ObservationSettings(Protocol):
    """The options an observation type may read (an :class:`~ttc_sumo.envs.config.EnvConfig`)."""

    @property
    def ttc_horizon(self) -> float: ...

    @property
    def ttc_bin_width(self) -> float: ...


@dataclass(frozen=True)
class ObservationInput:
    """What one decision offers an observation type.

    Attributes:
        readings: every vehicle as read from SUMO (positions and headings only if the type
            :attr:`~ObservationType.needs_positions`).
        snapshot: builds the decision's road-frame :class:`TrafficSnapshot` (once, on demand).
        lane_map: the net's lanes in the road frame, and its :class:`~ttc_sumo.road.geometry.Road`.
        ego: rows of ``readings`` (and of the snapshot) of the AVs to observe.
        settings: the env's options.
        action_mask: the ``(len(ego), N_ACTIONS)`` action masks of those AVs
            (:mod:`ttc_sumo.envs.masks`; all 1 where the env has none).
    """

    readings: VehicleReadings
    snapshot: Callable[[], TrafficSnapshot]
    lane_map: LaneMap
    ego: np.ndarray
    settings: ObservationSettings
    action_mask: Callable[[], np.ndarray] | None = None

    def masks(self) -> np.ndarray:
        """The AVs' action masks, float32 (all 1 without any)."""
        if self.action_mask is None:
            return np.ones((len(self.ego), N_ACTIONS), dtype=np.float32)
        return np.asarray(self.action_mask(), dtype=np.float32)


class ObservationType(Protocol):
    """One kind of observation (see the module docstring)."""

    #: One line for ``--help`` and the docs.
    description: str
    #: Whether it needs Cartesian positions and headings (extra SUMO reads per decision).
    needs_positions: bool
    #: Files of the compiled kernel modules it runs (the env says when they compile first).
    kernel_modules: tuple[str, ...]

    def space(self, settings: ObservationSettings) -> spaces.Box:
        """The space of one AV's observation (no SUMO needed)."""
        ...

    def observe(self, inp: ObservationInput) -> np.ndarray:
        """Observations ``(len(inp.ego), *space.shape)`` of the AVs at rows ``inp.ego``."""
        ...


OBSERVATIONS: Registry[ObservationType] = Registry("observation")
"""Every observation type by name; the shipped ones: ``kinematic``, ``ttc``, ``ttc_goal``."""


def observe_agents(
    kind: ObservationType,
    shape: tuple[int, ...],
    agents: list[str],
    readings: VehicleReadings,
    snapshot: Callable[[], TrafficSnapshot],
    lane_map: LaneMap,
    settings: ObservationSettings,
    action_mask: Callable[[np.ndarray], np.ndarray] | None = None,
) -> dict[str, np.ndarray]:
    """Each agent's observation of ``kind``; an agent no longer in ``readings`` (it left) gets
    zeros of ``shape`` (the space's). In the agents' order. ``action_mask(ego)``: the masks of
    the AVs at rows ``ego``."""
    index = readings.index
    live = [a for a in agents if a in index]
    out: dict[str, np.ndarray] = {}
    if live:
        ego = np.array([index[a] for a in live], dtype=np.int64)
        masks = None if action_mask is None else lambda: action_mask(ego)
        inp = ObservationInput(readings, snapshot, lane_map, ego, settings, masks)
        out = dict(zip(live, kind.observe(inp), strict=True))
    if len(live) < len(agents):
        out = {a: out[a] if a in out else np.zeros(shape, dtype=np.float32) for a in agents}
    return out
