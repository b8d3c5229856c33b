"""The AVs' observation types: their spaces and how each is computed from a decision's state.

A new observation type is a name in :data:`ttc_sumo.env_config.ObsType`, a branch in
:func:`observation_space` and one in :func:`observe`, its math in a module of its own
(like :mod:`ttc_sumo.kinematic` and :mod:`ttc_sumo.ttc_observation`). Nothing here
imports libsumo: training builds the spaces without SUMO.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
from gymnasium import spaces

from ttc_sumo import kinematic, ttc_observation
from ttc_sumo.snapshot import TrafficSnapshot
from ttc_sumo.vehicle_frame import VehicleFrame

if TYPE_CHECKING:
    from ttc_sumo.env_config import EnvConfig
    from ttc_sumo.road_frame import RoadFrame


def observation_space(config: EnvConfig) -> spaces.Box:
    """The space of one AV's observation under ``config``."""
    if config.obs == "kinematic":
        return kinematic.observation_space()
    return ttc_observation.observation_space(config.ttc_horizon, config.ttc_bin_width)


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
    return ttc_observation.ttc_observations(snapshot(), road.road, ego, config.ttc_horizon, config.ttc_bin_width)
