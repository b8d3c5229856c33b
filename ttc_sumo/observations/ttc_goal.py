"""``ttc_goal``: the TTC grid flattened (C order, 90 values) followed by the 7 route features of
:mod:`ttc_sumo.observations.route_features`, ``Box(0, 1, (97,))`` (our extension: the TTC grid
alone has no sense of the exit)."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from ttc_sumo.kernels import ttc as ttc_kernels
from ttc_sumo.observations.base import OBSERVATIONS, ObservationInput, ObservationSettings
from ttc_sumo.observations.route_features import ROUTE_FEATURES, route_features
from ttc_sumo.observations.ttc_grid import observation_space as grid_space
from ttc_sumo.observations.ttc_grid import ttc_observations


class TtcGoalObservation:
    """The TTC grid and where the AV is on its way to the exit (see the module docstring)."""

    description = "the TTC grid flattened, then 7 route features (distances to the exit, lane, merge): (97,)"
    needs_positions = False
    kernel_modules: tuple[str, ...] = (ttc_kernels.__file__,)

    def space(self, settings: ObservationSettings) -> spaces.Box:
        grid = grid_space(settings.ttc_horizon, settings.ttc_bin_width)
        n = int(np.prod(grid.shape)) + len(ROUTE_FEATURES)
        return spaces.Box(0.0, 1.0, (n,), dtype=np.float32)

    def observe(self, inp: ObservationInput) -> np.ndarray:
        s, snap, road = inp.settings, inp.snapshot(), inp.lane_map.road
        grid = ttc_observations(snap, road, inp.ego, s.ttc_horizon, s.ttc_bin_width)
        route = route_features(snap.s[inp.ego], snap.lane[inp.ego], road)
        return np.concatenate([grid.reshape(len(inp.ego), -1), route], axis=1)


OBSERVATIONS.register("ttc_goal", TtcGoalObservation())
