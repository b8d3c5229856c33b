"""The AVs' discrete actions, with highway-env's DiscreteMetaAction indices.

* ``LANE_LEFT`` (0) / ``LANE_RIGHT`` (2): change to the adjacent lane at once (SUMO's
  lane change with lane-change mode 0 is immediate and unchecked). Toward a lane that
  does not exist the action does nothing (like highway-env).
* ``IDLE`` (1): keep the lane and the current target speed.
* ``FASTER`` (3) / ``SLOWER`` (4): step the target speed up/down one entry of the
  scenario's ``target_speeds`` (default 20/25/30 m/s, as highway-env), clamped at the
  ends. The AV then accelerates/decelerates toward it within its accel/decel limits.
* ``BRAKE`` (5, safety-only, not in :class:`Action`): keep the lane and the target index,
  decelerate to a standstill.

:data:`ACTION_TABLE` is the one definition of what each action does; :data:`LANE_DELTA`,
:data:`SPEED_DELTA` and :data:`STOPS` are its rows. The env, the safety check's plans
(:func:`ttc_sumo.safety.scs.plan_for_action`) and its compiled kernel (which gets the table as an
argument) all read it. It is shared: never modify it.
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
"""Size of the policies' action space ``Discrete(N_ACTIONS)``."""
BRAKE = 5
"""Safety-only action: keep the lane and decelerate at ``decel`` to a standstill (held
until another action is executed). Never proposed by a policy (the action space is
``Discrete(N_ACTIONS)``); the safety check chooses it when built with ``brake=True``."""
N_ALL_ACTIONS = BRAKE + 1
"""Number of actions including BRAKE: the columns of :data:`ACTION_TABLE`."""

ACTION_TABLE = np.array(
    [
        # LANE_LEFT, IDLE, LANE_RIGHT, FASTER, SLOWER, BRAKE
        [1, 0, -1, 0, 0, 0],  # lane-index change
        [0, 0, 0, 1, -1, 0],  # target-speed-index change
        [0, 0, 0, 0, 0, 1],  # 1: aim at speed 0 instead of the target speed
    ],
    dtype=np.int64,
)
"""What each action (column) does: rows :data:`LANE_DELTA`, :data:`SPEED_DELTA`, :data:`STOPS`."""
LANE_DELTA = ACTION_TABLE[0]
"""Lane-index change of each action: +1 is one lane to the left, both in SUMO's lane index
(0 is the rightmost) and in the road frame."""
SPEED_DELTA = ACTION_TABLE[1]
"""Target-speed-index change of each action (clamped to the speed set, see
:func:`next_target_index`)."""
STOPS = ACTION_TABLE[2] != 0
"""Whether the action aims at speed 0 instead of its target speed (BRAKE)."""
ACTION_STEPS = tuple(zip(LANE_DELTA.tolist(), SPEED_DELTA.tolist(), STOPS.tolist(), strict=True))
"""The columns of :data:`ACTION_TABLE` as Python ``(lane change, speed-index change, stops)``
tuples: for scalar code, where indexing numpy arrays costs more than the rest."""


def next_target_index(index: int, action: int, n_speeds: int) -> int:
    """Target-speed index after ``action`` (clamped to the speed set)."""
    return int(min(max(index + ACTION_STEPS[action][1], 0), n_speeds - 1))


def closest_target_index(speed: float, target_speeds: np.ndarray) -> int:
    """Index of the target speed nearest to ``speed`` (ties: the lower one)."""
    return int(np.argmin(np.abs(np.asarray(target_speeds) - speed)))


def checked_action(agent: str, action: object) -> int:
    """``action`` as a policy action index; ValueError naming ``agent`` if it is not one."""
    try:
        a = int(action)  # type: ignore[call-overload]
    except (TypeError, ValueError):
        raise ValueError(f"action for {agent} must be an int in 0..{N_ACTIONS - 1}, got {action!r}") from None
    if not 0 <= a < N_ACTIONS or a != action:
        raise ValueError(f"action for {agent} must be an int in 0..{N_ACTIONS - 1}, got {action!r}")
    return a
