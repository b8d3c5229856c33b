"""Map SUMO lanes to the road frame of :mod:`ttc_sumo.state.snapshot` (read once from the net)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import sumolib

from ttc_sumo.road.geometry import AUX_LANE, Road
from ttc_sumo.road.network import check_net_roles


@dataclass(frozen=True)
class LaneInfo:
    """A SUMO lane's place in the road frame."""

    edge: str
    index: int
    n_lanes: int
    road_lane: int
    offset: float
    length: float


class LaneMap:
    """Lane table and :class:`~ttc_sumo.road.geometry.Road` of a ramp-merge net."""

    def __init__(self, lanes: dict[str, LaneInfo], road: Road, end_s: float) -> None:
        self.lanes = lanes
        self.road = road
        self.end_s = end_s
        # per lane id its row in two columns, so that locate is one gather per column
        self._row = {lane: k for k, lane in enumerate(lanes)}
        self._offset = np.array([i.offset for i in lanes.values()], dtype=float)
        self._road_lane = np.array([i.road_lane for i in lanes.values()], dtype=np.int64)

    @classmethod
    def from_net(cls, net_path: Path, target_speeds: np.ndarray) -> LaneMap:
        check_net_roles(net_path)
        net = sumolib.net.readNet(str(net_path))
        offsets: dict[str, float] = {}
        for eid in ("upstream", "accel", "main", "decel", "downstream", "offramp"):
            offsets[eid] = float(net.getEdge(eid).getFromNode().getCoord()[0])
        ramp = net.getEdge("onramp")
        offsets["onramp"] = float(ramp.getToNode().getCoord()[0]) - ramp.getLength()
        lanes: dict[str, LaneInfo] = {}
        for eid, off in offsets.items():
            edge = net.getEdge(eid)
            n = edge.getLaneNumber()
            for lane in edge.getLanes():
                idx = lane.getIndex()
                road_lane = idx if n == 3 else (idx + 1 if n == 2 else AUX_LANE)
                lanes[lane.getID()] = LaneInfo(eid, idx, n, road_lane, off, float(lane.getLength()))
        accel_end = offsets["accel"] + net.getEdge("accel").getLength()
        decel_end = offsets["decel"] + net.getEdge("decel").getLength()
        off_end = offsets["offramp"] + net.getEdge("offramp").getLength()
        road = Road(
            aux_segments=np.array([[offsets["onramp"], accel_end], [offsets["decel"], off_end]]),
            barriers=np.array([accel_end]),
            target_speeds=np.asarray(target_speeds, dtype=float),
            adjacent=np.array([[offsets["accel"], accel_end], [offsets["decel"], decel_end]]),
        )
        end_s = offsets["downstream"] + net.getEdge("downstream").getLength()
        return cls(lanes, road, end_s)

    def locate(self, lane_ids: list[str], pos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Road-frame ``s`` and lane of vehicles on SUMO lanes ``lane_ids`` at ``pos``."""
        return self.at(self.rows(lane_ids), pos)

    def rows(self, lane_ids: list[str]) -> np.ndarray:
        """The table rows of SUMO lanes ``lane_ids`` (for :meth:`at`; a caller may keep them while
        the lanes stay the same)."""
        return np.array([self._row[lane] for lane in lane_ids], dtype=np.intp)

    def at(self, rows: np.ndarray, pos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Road-frame ``s`` and lane at lane positions ``pos`` on the lanes of ``rows``."""
        return self._offset[rows] + pos, self._road_lane[rows]
