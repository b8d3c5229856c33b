"""``ttc_goal_mask``: the ``ttc_goal`` observation followed by the AV's action mask (``N_ACTIONS``
values, 1 where the safety layer would keep the action whatever the others do;
:mod:`ttc_sumo.envs.masks`), ``Box(0, 1, (102,))``. A masked policy
(:class:`agents.masked_policy.MaskedActorCriticPolicy`) reads the last :attr:`MASK_SIZE` values
as its mask and samples only admissible actions (the preemptive shield); any other policy sees
them as features."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from ttc_sumo.observations.base import OBSERVATIONS, ObservationInput, ObservationSettings, ObservationType
from ttc_sumo.observations.ttc_goal import TtcGoalObservation
from ttc_sumo.state.actions import N_ACTIONS

#: How many values at the end of a ``*_mask`` observation are its action mask.
MASK_SIZE = N_ACTIONS


class MaskedObservation:
    """A flat observation type with the action mask appended (see the module docstring)."""

    needs_positions = False
    #: The last :data:`MASK_SIZE` values are the action mask (masked policies look for this).
    carries_mask = True

    def __init__(self, base: ObservationType, base_name: str) -> None:
        self.base = base
        self.description = f"{base_name}, then the action mask ({MASK_SIZE} values, 1: the safety layer keeps it)"
        self.needs_positions = base.needs_positions
        self.kernel_modules = base.kernel_modules

    def space(self, settings: ObservationSettings) -> spaces.Box:
        inner = self.base.space(settings)
        if len(inner.shape) != 1:
            raise ValueError(f"a masked observation needs a flat base observation, got shape {inner.shape}")
        return spaces.Box(0.0, 1.0, (inner.shape[0] + MASK_SIZE,), dtype=np.float32)

    def observe(self, inp: ObservationInput) -> np.ndarray:
        return np.concatenate([self.base.observe(inp), inp.masks()], axis=1).astype(np.float32, copy=False)


OBSERVATIONS.register("ttc_goal_mask", MaskedObservation(TtcGoalObservation(), "ttc_goal"))
