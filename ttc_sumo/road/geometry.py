"""The road frame: one longitudinal coordinate ``s`` and three lanes (see :mod:`ttc_sumo.state.snapshot`).

:class:`Road` is the static geometry of that frame (where lane 0 exists, where it ends in a
barrier, the AVs' target speeds); :class:`ttc_sumo.road.lanes.LaneMap` builds it from a net.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

AUX_LANE = 0
MAIN_RIGHT = 1
MAIN_LEFT = 2
N_ROAD_LANES = 3


@dataclass(frozen=True)
class Road:
    """Static description of the road frame.

    Attributes:
        aux_segments: ``(k, 2)`` array of ``[s_start, s_end]`` ranges where lane 0 exists.
        barriers: ``(m,)`` array of ``s`` positions in lane 0 where the lane ends in a
            barrier (end of the acceleration lane). A barrier is a static obstacle of
            zero length: a vehicle whose front reaches it has crashed.
        target_speeds: sorted AV target speeds (m/s) used by FASTER/SLOWER.
    """

    aux_segments: np.ndarray
    barriers: np.ndarray
    target_speeds: np.ndarray
    adjacent: np.ndarray | None = None
    """``(k, 2)`` ranges of ``s`` where lane 0 runs beside lane 1, so that a vehicle can change
    between them (the acceleration and deceleration lanes; not the on-ramp before the merge
    nor the off-ramp). ``None``: all of :attr:`aux_segments` (what the TTC observation and
    the SCS assume)."""

    @property
    def adjacent_ranges(self) -> np.ndarray:
        return self.aux_segments if self.adjacent is None else self.adjacent

    @functools.cached_property
    def merge_range(self) -> np.ndarray:
        """``[start, end]`` of the adjacent range that ends in a barrier (the acceleration
        lane); ``[nan, nan]`` if there is none."""
        return self._range(ends_in_barrier=True)

    @functools.cached_property
    def exit_range(self) -> np.ndarray:
        """``[start, end]`` of the adjacent range that does not end in a barrier (the
        deceleration lane toward the off-ramp); ``[nan, nan]`` if there is none."""
        return self._range(ends_in_barrier=False)

    def _range(self, ends_in_barrier: bool) -> np.ndarray:
        for start, end in self.adjacent_ranges:
            in_barrier = bool(np.any(np.isclose(self.barriers, end)))
            if in_barrier == ends_in_barrier:
                return np.array([start, end], dtype=float)
        return np.array([np.nan, np.nan])

    @functools.cached_property
    def _aux_bounds(self) -> tuple[tuple[float, float], ...]:
        return tuple((float(a), float(b)) for a, b in np.asarray(self.aux_segments, dtype=float).reshape(-1, 2))

    def lane_exists(self, lane: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Whether road-frame ``lane`` exists at position ``s`` (broadcasting)."""
        lane = np.asarray(lane)
        s = np.asarray(s, dtype=float)
        in_aux = np.zeros(s.shape, dtype=bool)
        for start, end in self._aux_bounds:  # one range at a time: a few, on a handful of AVs
            in_aux |= (s >= start) & (s <= end)
        return (lane == MAIN_RIGHT) | (lane == MAIN_LEFT) | ((lane == AUX_LANE) & in_aux)
