"""Route features of the goal-aware TTC observation (``obs="ttc_goal"``), pure numpy.

The paper's TTC grid says what threatens an AV but not where it is on its way to the exit.
These features add that, all in [0, 1]:

* ``to_diverge`` -- distance from the AV's front to the start of the deceleration lane,
  where it can begin to exit, / ``scale`` (clipped; 0 once there);
* ``to_exit_end`` -- distance to the end of the deceleration lane, the last point to
  leave the main road, / ``scale`` (0 past it);
* ``lane_0``, ``lane_1``, ``lane_2`` -- one-hot road-frame lane (0 auxiliary, 1 main right,
  2 main left; see :mod:`ttc_sumo.state.snapshot`);
* ``in_accel`` -- 1 on the on-ramp or in the acceleration lane (lane 0 before its end);
* ``to_accel_end`` -- distance to the end of the acceleration lane / ``scale`` when
  ``in_accel``, else 0.
"""

from __future__ import annotations

import numpy as np

from ttc_sumo.road.geometry import AUX_LANE, N_ROAD_LANES, Road

ROUTE_FEATURES = ("to_diverge", "to_exit_end", "lane_0", "lane_1", "lane_2", "in_accel", "to_accel_end")
#: Metres that map to 1.0 (the default road is 1.1 km long, its diverge 750 m from the start).
DISTANCE_SCALE = 1000.0


def route_features(s: np.ndarray, lane: np.ndarray, road: Road, scale: float = DISTANCE_SCALE) -> np.ndarray:
    """Features ``(n, 7)`` float32 of vehicles at road-frame ``s`` in ``lane`` (see module docstring)."""
    s = np.asarray(s, dtype=float)
    lane = np.asarray(lane, dtype=np.int64)
    exit_start, exit_end = road.exit_range
    merge_end = road.merge_range[1]
    out = np.zeros((s.size, len(ROUTE_FEATURES)), dtype=np.float32)
    if np.isfinite(exit_start):
        out[:, 0] = np.clip((exit_start - s) / scale, 0.0, 1.0)
        out[:, 1] = np.clip((exit_end - s) / scale, 0.0, 1.0)
    out[np.arange(s.size), 2 + np.clip(lane, 0, N_ROAD_LANES - 1)] = 1.0
    if np.isfinite(merge_end):
        in_accel = (lane == AUX_LANE) & (s <= merge_end)
        out[:, 5] = in_accel
        out[:, 6] = np.where(in_accel, np.clip((merge_end - s) / scale, 0.0, 1.0), 0.0)
    return out
