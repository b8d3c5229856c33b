"""The AVs' observation types, by name in :data:`OBSERVATIONS` (``EnvConfig.obs``, ``--obs``):

* ``kinematic`` -- the paper's baseline ``(16, 5)`` (:mod:`ttc_sumo.observations.kinematic`);
* ``ttc`` -- the paper's ``(3, 3, 10)`` TTC grid (:mod:`ttc_sumo.observations.ttc_grid`);
* ``ttc_goal`` -- the TTC grid flattened followed by 7 route features, ``(97,)``
  (:mod:`ttc_sumo.observations.ttc_goal`; our extension);
* ``ttc_goal_mask`` -- ``ttc_goal`` then the AV's action mask, ``(102,)``
  (:mod:`ttc_sumo.observations.masked`; for the preemptive shield).

A new observation type is one class in a module of its own (pure: it gets the decision's
readings and snapshot) and one :meth:`~ttc_sumo.registry.Registry.register` call; see
:mod:`ttc_sumo.observations.base`. Nothing here imports libsumo: training builds the spaces
without SUMO.
"""

from __future__ import annotations

from ttc_sumo.observations import kinematic, masked, ttc_goal, ttc_grid
from ttc_sumo.observations.base import (
    OBSERVATIONS,
    ObservationInput,
    ObservationSettings,
    ObservationType,
    observe_agents,
)

__all__ = [
    "OBSERVATIONS",
    "ObservationInput",
    "ObservationSettings",
    "ObservationType",
    "observe_agents",
    "kinematic",
    "masked",
    "ttc_goal",
    "ttc_grid",
]
