"""The AVs' observation types: their spaces and how each is computed from a decision's state.

* ``kinematic`` -- the paper's baseline ``(16, 5)`` (:mod:`ttc_sumo.observations.kinematic`);
* ``ttc`` -- the paper's ``(3, 3, 10)`` TTC grid (:mod:`ttc_sumo.observations.ttc_grid`);
* ``ttc_goal`` -- the TTC grid flattened (C order, 90 values) followed by the 7 route
  features of :mod:`ttc_sumo.observations.route_features`: ``Box(0, 1, (97,))`` (our extension: the
  TTC grid alone has no sense of the exit).

A new observation type is a name in :data:`ttc_sumo.envs.config.ObsType`, a branch in
:func:`observation_space` and one in :func:`observe`, its math in a module of its own
(like :mod:`ttc_sumo.observations.kinematic` and :mod:`ttc_sumo.observations.ttc_grid`). Nothing here
imports libsumo: training builds the spaces without SUMO.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
from gymnasium import spaces

from ttc_sumo.observations import kinematic, route_features
from ttc_sumo.observations import ttc_grid as ttc_observation
from ttc_sumo.state.readings import VehicleFrame
from ttc_sumo.state.snapshot import TrafficSnapshot

if TYPE_CHECKING:
    from ttc_sumo.envs.config import EnvConfig
    from ttc_sumo.road.lanes import RoadFrame


def observation_space(config: EnvConfig) -> spaces.Box:
    """The space of one AV's observation under ``config``."""
    if config.obs == "kinematic":
        return kinematic.observation_space()
    grid = ttc_observation.observation_space(config.ttc_horizon, config.ttc_bin_width)
    if config.obs == "ttc_goal":
        n = int(np.prod(grid.shape)) + len(route_features.ROUTE_FEATURES)
        return spaces.Box(0.0, 1.0, (n,), dtype=np.float32)
    return grid


def needs_positions(config: EnvConfig) -> bool:
    """Whether the observation needs Cartesian positions and headings (extra SUMO reads)."""
    return config.obs == "kinematic"


def observe(
    config: EnvConfig,
    frame: VehicleFrame,
    snapshot: Callable[[], TrafficSnapshot],
    road: RoadFrame,
    ego: np.ndarray,
) -> np.ndarray:
    """Observations ``(len(ego), *space.shape)`` of the vehicles at rows ``ego`` of ``frame``
    (``snapshot`` builds the road-frame snapshot of the same decision on demand)."""
    if config.obs == "kinematic":
        assert frame.xy is not None, "kinematic observations need a frame read with positions"
        return kinematic.kinematic_observations(
            frame.xy, frame.velocity, frame.s, ego, rows=kinematic.ROWS, road_length=road.end_s
        )
    snap = snapshot()
    grid = ttc_observation.ttc_observations(snap, road.road, ego, config.ttc_horizon, config.ttc_bin_width)
    if config.obs == "ttc_goal":
        route = route_features.route_features(snap.s[ego], snap.lane[ego], road.road)
        return np.concatenate([grid.reshape(len(ego), -1), route], axis=1)
    return grid
