"""Every vehicle as read from SUMO at one decision: one frozen frame per step."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np


class VehicleParams(NamedTuple):
    """A vehicle's physical parameters and role, fixed for an episode (``min_gap`` and
    ``idm``: how SUMO drives it when it does, see :class:`~ttc_sumo.state.snapshot.TrafficSnapshot`;
    ``worst_decel``: the worst-case model's bound on its braking)."""

    length: float
    accel: float
    decel: float
    max_speed: float
    is_av: bool
    is_static: bool
    min_gap: float = 2.5
    idm: bool = False
    #: the hardest braking it may do (m/s^2; :mod:`ttc_sumo.safety.worst_case`); unknown: inf
    worst_decel: float = math.inf


@dataclass(frozen=True)
class VehicleReadings:
    """Parallel arrays over the vehicles in SUMO at one decision (SUMO's id order).

    Attributes:
        ids: SUMO vehicle ids; ``index`` maps an id to its row.
        lanes: SUMO lane ids; ``pos`` lane positions (front bumper, m); ``speed`` (m/s).
        s, road_lane: road-frame position and lane (see :mod:`ttc_sumo.state.snapshot`).
        xy, heading: Cartesian front-bumper position ``(n, 2)`` and heading (rad, 0 = +x,
            counter-clockwise); only read when an observation or the renderer needs them.
    """

    ids: tuple[str, ...] = ()
    lanes: tuple[str, ...] = ()
    pos: np.ndarray = field(default_factory=lambda: np.zeros(0))
    speed: np.ndarray = field(default_factory=lambda: np.zeros(0))
    s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    road_lane: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    xy: np.ndarray | None = None
    heading: np.ndarray | None = None
    index: Mapping[str, int] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "index", {vid: i for i, vid in enumerate(self.ids)})

    def __len__(self) -> int:
        return len(self.ids)

    @property
    def velocity(self) -> np.ndarray:
        """Cartesian velocity ``(n, 2)`` (needs ``heading``)."""
        if self.heading is None:
            raise ValueError("this frame was read without positions (xy, heading)")
        return self.speed[:, None] * np.stack([np.cos(self.heading), np.sin(self.heading)], axis=1)

    def lane_of(self, vid: str) -> str | None:
        """SUMO lane of ``vid``; None if it is not in the simulation."""
        i = self.index.get(vid)
        return None if i is None else self.lanes[i]

    def speed_of(self, vid: str) -> float:
        """Speed of ``vid``; 0 if it is not in the simulation."""
        i = self.index.get(vid)
        return 0.0 if i is None else float(self.speed[i])

    def road_lane_changed(self, before: VehicleReadings, vid: str) -> bool:
        """Whether ``vid`` is in another road-frame lane than in ``before`` (False if it is in neither)."""
        i, j = before.index.get(vid), self.index.get(vid)
        return i is not None and j is not None and int(before.road_lane[i]) != int(self.road_lane[j])

    def where(self, vid: str) -> dict[str, Any]:
        """Road-frame lane and position of ``vid`` and ``on_road`` 1 (-1, -1.0 and 0 once it has gone)."""
        i = self.index.get(vid)
        if i is None:
            return {"lane": -1, "position": -1.0, "on_road": 0}
        return {"lane": int(self.road_lane[i]), "position": float(self.s[i]), "on_road": 1}

    def as_lists(self) -> dict[str, list]:
        """Ids, SUMO lanes, lane positions, speeds and road-frame positions (for traces)."""
        return {
            "ids": list(self.ids),
            "lane": list(self.lanes),
            "pos": [round(float(x), 6) for x in self.pos],
            "speed": [round(float(x), 6) for x in self.speed],
            "s": [round(float(x), 6) for x in self.s],
        }
