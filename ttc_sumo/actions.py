"""The AVs' discrete actions, with highway-env's DiscreteMetaAction indices.

* ``LANE_LEFT`` (0) / ``LANE_RIGHT`` (2): change to the adjacent lane at once (SUMO's
  lane change with lane-change mode 0 is immediate and unchecked). Toward a lane that
  does not exist the action does nothing (like highway-env).
* ``IDLE`` (1): keep the lane and the current target speed.
* ``FASTER`` (3) / ``SLOWER`` (4): step the target speed up/down one entry of the
  scenario's ``target_speeds`` (default 20/25/30 m/s, as highway-env), clamped at the
  ends. The AV then accelerates/decelerates toward it within its accel/decel limits.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np


class Action(IntEnum):
    LANE_LEFT = 0
    IDLE = 1
    LANE_RIGHT = 2
    FASTER = 3
    SLOWER = 4


N_ACTIONS = len(Action)
BRAKE = 5
"""Safety-only action: keep the lane and decelerate at ``decel`` to a standstill (held
until another action is executed). Never proposed by a policy (the action space is
``Discrete(N_ACTIONS)``); the safety check chooses it when built with ``brake=True``."""
LANE_DELTA = np.array([1, 0, -1, 0, 0])
"""Lane-index change of each action (SUMO lane 0 is the rightmost)."""
SPEED_DELTA = np.array([0, 0, 0, 1, -1])
"""Target-speed-index change of each action."""


def next_target_index(index: int, action: int, n_speeds: int) -> int:
    """Target-speed index after ``action`` (clamped to the speed set)."""
    return int(min(max(index + SPEED_DELTA[action], 0), n_speeds - 1))


def closest_target_index(speed: float, target_speeds: np.ndarray) -> int:
    """Index of the target speed nearest to ``speed`` (ties: the lower one)."""
    return int(np.argmin(np.abs(np.asarray(target_speeds) - speed)))
