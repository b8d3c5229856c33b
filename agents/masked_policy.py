"""The preemptive shield in PPO: an actor-critic policy that samples only admissible actions.

Its observations end with the action mask (the ``*_mask`` observations,
:mod:`ttc_sumo.observations.masked`). The logits of the actions whose mask is 0 are set to
``-1e8`` (as sb3-contrib's ``MaskableCategorical`` does) before sampling *and* when PPO
re-evaluates the stored actions, so the learner's probabilities are those it acted with. An
all-0 mask (nothing admissible: the shield's fallback runs whatever is proposed) masks nothing.
"""

from __future__ import annotations

from typing import Any

import torch as th
from stable_baselines3.common.distributions import CategoricalDistribution, Distribution
from stable_baselines3.common.policies import ActorCriticPolicy

from ttc_sumo.observations.base import OBSERVATIONS
from ttc_sumo.observations.masked import MASK_SIZE

MASKED_LOGIT = -1e8


def carries_mask(obs: str) -> bool:
    """Whether observation type ``obs`` ends with the action mask (a masked policy then acts on it)."""
    return bool(getattr(OBSERVATIONS.get(obs), "carries_mask", False))


class MaskedActorCriticPolicy(ActorCriticPolicy):
    """SB3's ``MlpPolicy`` whose action distribution honours the mask at the end of each
    observation (see the module docstring)."""

    _mask: th.Tensor | None = None

    def _set_mask(self, obs: Any) -> None:
        mask = th.as_tensor(obs)[..., -MASK_SIZE:].reshape(-1, MASK_SIZE) > 0.5
        self._mask = mask | ~mask.any(dim=-1, keepdim=True)

    def forward(self, obs: th.Tensor, deterministic: bool = False) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        self._set_mask(obs)
        return super().forward(obs, deterministic)

    def evaluate_actions(self, obs: Any, actions: th.Tensor) -> tuple[th.Tensor, th.Tensor, th.Tensor | None]:
        self._set_mask(obs)
        return super().evaluate_actions(obs, actions)

    def get_distribution(self, obs: Any) -> Distribution:
        self._set_mask(obs)
        return super().get_distribution(obs)

    def _get_action_dist_from_latent(self, latent_pi: th.Tensor) -> Distribution:
        dist = self.action_dist
        if self._mask is None or not isinstance(dist, CategoricalDistribution):
            raise RuntimeError("MaskedActorCriticPolicy needs a Discrete action space and an observation first")
        logits = self.action_net(latent_pi)
        masked = th.where(self._mask.to(logits.device), logits, th.full_like(logits, MASKED_LOGIT))
        return dist.proba_distribution(action_logits=masked)
