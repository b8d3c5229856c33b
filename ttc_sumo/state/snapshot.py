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

from dataclasses import dataclass

import numpy as np

from ttc_sumo.road.geometry import Road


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
        worst_decel: the hardest braking (m/s^2) each vehicle may do, the worst-case model of
            :mod:`ttc_sumo.safety.worst_case` (``None``: its ``decel``).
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
    worst_decel: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.ids)

    @property
    def rear(self) -> np.ndarray:
        """Rear-bumper position (m)."""
        return self.s - self.length


def snapshot_columns(snap: TrafficSnapshot, road: Road) -> tuple[np.ndarray, ...]:
    """The snapshot and road columns every compiled kernel takes, contiguous and typed:
    s, length, lane, speed, accel, decel, max_speed, is_static, target_index,
    target_speeds, barriers."""
    return (
        np.ascontiguousarray(snap.s, dtype=float),
        np.ascontiguousarray(snap.length, dtype=float),
        np.ascontiguousarray(snap.lane, dtype=np.int64),
        np.ascontiguousarray(snap.speed, dtype=float),
        np.ascontiguousarray(snap.accel, dtype=float),
        np.ascontiguousarray(snap.decel, dtype=float),
        np.ascontiguousarray(snap.max_speed, dtype=float),
        np.ascontiguousarray(snap.is_static, dtype=bool),
        np.ascontiguousarray(snap.target_index, dtype=np.int64),
        np.ascontiguousarray(road.target_speeds, dtype=float),
        np.ascontiguousarray(road.barriers, dtype=float).reshape(-1),
    )
