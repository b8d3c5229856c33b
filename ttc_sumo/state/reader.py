"""Reading the traffic once per decision: SUMO's vehicles as :class:`VehicleReadings`, and
their road-frame :class:`TrafficSnapshot` for the pure math (built on demand)."""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np

from ttc_sumo.road.lanes import LaneMap
from ttc_sumo.sim.simulation import SumoSimulation
from ttc_sumo.state.readings import VehicleParams, VehicleReadings
from ttc_sumo.state.snapshot import TrafficSnapshot


class TrafficReader:
    """Reads every vehicle of ``sim`` in the road frame of ``lane_map``."""

    def __init__(self, sim: SumoSimulation, lane_map: LaneMap) -> None:
        self.sim = sim
        self.lane_map = lane_map
        # the vehicles' parameter columns, rebuilt only when the set of vehicles changes
        self._columns: tuple[tuple[str, ...] | None, dict[str, np.ndarray]] = (None, {})

    def read(self, with_positions: bool) -> VehicleReadings:
        """Every vehicle now (Cartesian positions and headings only ``with_positions``)."""
        ids = self.sim.vehicle_ids()
        lanes, pos, speed = self.sim.read_lanes(ids)
        s, road_lane = self.lane_map.locate(lanes, pos)
        xy = heading = None
        if with_positions:
            xy, heading = self.sim.read_xy(ids)
        return VehicleReadings(tuple(ids), tuple(lanes), pos, speed, s, road_lane, xy, heading)

    def snapshot(
        self, readings: VehicleReadings, params_of: Callable[[str], VehicleParams], target: Mapping[str, int]
    ) -> TrafficSnapshot:
        """The road-frame snapshot of ``readings`` (``target``: the AVs' target-speed indices)."""
        ids = readings.ids
        if self._columns[0] != ids:
            spec = np.array([params_of(v) for v in ids], dtype=float).reshape(len(ids), len(VehicleParams._fields))
            flags = spec[:, [4, 5, 7]].T.astype(bool)  # is_av, is_static, idm
            columns = {
                "length": spec[:, 0].copy(),
                "accel": spec[:, 1].copy(),
                "decel": spec[:, 2].copy(),
                "max_speed": spec[:, 3].copy(),
                "is_av": flags[0].copy(),
                "is_static": flags[1].copy(),
                "min_gap": spec[:, 6].copy(),
                "idm": flags[2].copy(),
                "worst_decel": spec[:, 8].copy(),
            }  # contiguous columns: the compiled kernels take them as they are
            self._columns = (ids, columns)
        target_index = np.array([target.get(v, -1) for v in ids], dtype=np.int64)
        return TrafficSnapshot(
            ids=ids, s=readings.s, lane=readings.road_lane, speed=readings.speed, target_index=target_index,
            **self._columns[1],
        )  # fmt: skip
