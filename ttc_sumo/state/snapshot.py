"""Road-frame snapshot of the traffic: the only state the pure TTC/SCS math sees.

The highway is flattened into one longitudinal coordinate ``s`` (metres along the main
road, measured at a vehicle's *front bumper*) and three road-frame lanes:

* lane 0 -- the auxiliary lane: on-ramp, acceleration lane (ends in a barrier),
  deceleration lane and off-ramp. It exists only on the ``s`` ranges in
  :attr:`Road.aux_segments`.
* lane 1 -- main road, right lane.
* lane 2 -- main road, left lane.

A vehicle on the on-ramp is placed at the ``s`` where it will join lane 0 of the
acceleration lane, so ramp traffic counts for the lane it will share with an AV.
Built once per decision by the SUMO adapter; no SUMO types here.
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


@dataclass(frozen=True)
class TrafficSnapshot:
    """State of every vehicle at one decision, as parallel numpy arrays of length n.

    Attributes:
        ids: SUMO vehicle ids.
        s: front-bumper position along the road frame (m).
        lane: road-frame lane index (0 aux, 1 main right, 2 main left).
        speed: longitudinal speed (m/s), >= 0.
        length: vehicle length (m).
        accel: maximum acceleration (m/s^2), > 0.
        decel: (comfortable) maximum deceleration (m/s^2), > 0.
        max_speed: speed the vehicle cannot exceed (m/s).
        is_av: True for autonomous vehicles.
        is_static: True for static obstacles (never move).
        target_index: for AVs the index into ``Road.target_speeds`` of the current target
            speed; -1 for other vehicles.
        min_gap: SUMO ``minGap`` (m) the vehicle keeps when SUMO drives it (``None``: 2.5).
        idm: True where SUMO drives the vehicle with IDM, else Krauss (``None``: all Krauss).
    """

    ids: tuple[str, ...]
    s: np.ndarray
    lane: np.ndarray
    speed: np.ndarray
    length: np.ndarray
    accel: np.ndarray
    decel: np.ndarray
    max_speed: np.ndarray
    is_av: np.ndarray
    is_static: np.ndarray
    target_index: np.ndarray
    min_gap: np.ndarray | None = None
    idm: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.ids)

    @property
    def rear(self) -> np.ndarray:
        """Rear-bumper position (m)."""
        return self.s - self.length
