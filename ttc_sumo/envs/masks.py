"""Each AV's action mask: which of its actions the safety layer would keep, known before it acts.

``info[agent]["action_mask"]`` (every reset and step, ``int8``, ``N_ACTIONS`` long) and the
``*_mask`` observations carry it. A layer that can say so beforehand (a
:class:`~ttc_sumo.safety.base.MaskingLayer`: the shields) gives its admissible set (the
preemptive shield); under any other layer, and for an AV that has left, every action is 1.
An AV whose mask is all 0 has no action admissible whatever the others do: the layer's
fallback runs whatever it proposes (masked policies then sample from every action).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ttc_sumo.road.geometry import Road
from ttc_sumo.safety.base import MaskingLayer, SafetyLayer
from ttc_sumo.state.actions import N_ACTIONS
from ttc_sumo.state.readings import VehicleReadings
from ttc_sumo.state.snapshot import TrafficSnapshot


class ActionMasks:
    """The AVs' masks of one decision, computed once per reading of SUMO, for every AV at once
    (each AV's mask counts the others as AVs that may do their worst)."""

    def __init__(self, layer: SafetyLayer | None, road: Road) -> None:
        self.layer = layer if isinstance(layer, MaskingLayer) else None
        self.road = road
        self._of: VehicleReadings | None = None
        self._by_row: dict[int, np.ndarray] = {}

    def of(
        self, agents: list[str], readings: VehicleReadings, snapshot: Callable[[], TrafficSnapshot]
    ) -> dict[str, np.ndarray]:
        """Each agent's mask (the decision's driving AVs); all 1 for one no longer in ``readings``."""
        index = readings.index
        live = np.array([index[a] for a in agents if a in index], dtype=np.int64)
        if self._of is not readings:
            masks = np.ones((live.size, N_ACTIONS), dtype=np.int8)
            if self.layer is not None and live.size:
                masks = self.layer.admissible(snapshot(), self.road, live).astype(np.int8)
            self._of, self._by_row = readings, dict(zip(live.tolist(), masks, strict=True))
        ones = np.ones(N_ACTIONS, dtype=np.int8)
        return {a: self._by_row.get(index[a], ones) if a in index else ones for a in agents}

    def rows(self, readings: VehicleReadings, ego: np.ndarray) -> np.ndarray:
        """``(len(ego), N_ACTIONS)`` float32 masks of the AVs at rows ``ego`` (after :meth:`of`)."""
        if self._of is not readings:
            raise RuntimeError("ActionMasks.rows before ActionMasks.of for this decision")
        out = np.ones((len(ego), N_ACTIONS), dtype=np.float32)
        for k, i in enumerate(np.asarray(ego).tolist()):
            if i in self._by_row:
                out[k] = self._by_row[i]
        return out
