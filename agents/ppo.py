"""PPO with one policy shared by all AVs (stable-baselines3), and loading it as a policy.

Model zips on disk (finding one, the config it carries) are :mod:`agents.model_files`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.type_aliases import GymEnv
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv

from agents.masked_policy import MaskedActorCriticPolicy
from agents.model_files import resolve_model_path
from agents.rollout import SegmentRolloutBuffer, SharedPolicyCollector


class SpacesOnlyEnv(gym.Env):
    """An env with the AVs' spaces and trivial dynamics.

    It stands in for SB3's ``env`` argument (PPO reads its spaces; the real rollouts
    come from :class:`SharedPolicyCollector`) and is the learner's own speed bound in the
    benchmark: stepping it costs nearly nothing.
    """

    def __init__(self, observation_space: gym.Space, action_space: gym.Space, episode_length: int = 40) -> None:
        self.observation_space = observation_space
        self.action_space = action_space
        self.episode_length = episode_length
        self._t = 0

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._t = 0
        return self.observation_space.sample(), {}

    def step(self, action):
        self._t += 1
        return self.observation_space.sample(), 0.1, self._t >= self.episode_length, False, {}


def _check_buffer_class(buffer_class: object) -> None:
    if not (isinstance(buffer_class, type) and issubclass(buffer_class, SegmentRolloutBuffer)):
        name = getattr(buffer_class, "__name__", repr(buffer_class))
        raise TypeError(
            f"SharedPPO stores whole segments: rollout_buffer_class must be SegmentRolloutBuffer "
            f"(or a subclass), got {name}; leave it unset"
        )


class SharedPPO(PPO):
    """PPO whose rollouts are every AV's real transitions (see :mod:`agents.rollout`).

    ``n_steps`` here is the number of AV transitions per update (the config's
    ``n_steps * n_envs``), stored as one sequence (``n_envs = 1``) in a
    :class:`~agents.rollout.SegmentRolloutBuffer`.

    :param policy: the policy (as for :class:`~stable_baselines3.PPO`)
    :param env: an env with the AVs' spaces, e.g. :class:`SpacesOnlyEnv` (it is never stepped)
    :param collector: where the rollouts come from; optional so that ``SharedPPO.load`` (which
        builds the object first and sets ``collector`` from its keywords afterwards) works,
        but required by :meth:`learn`. It is not saved with the model.
    :param kwargs: the rest of :class:`~stable_baselines3.PPO`'s parameters
    """

    def __init__(
        self,
        policy: str | type[ActorCriticPolicy],
        env: GymEnv | str | None,
        *,
        collector: SharedPolicyCollector | None = None,
        **kwargs: Any,
    ) -> None:
        buffer_class = kwargs.get("rollout_buffer_class") or SegmentRolloutBuffer
        _check_buffer_class(buffer_class)
        self.collector = collector
        self.updating = False
        # SB3's PPO annotates env without None, but its own load() builds the model with env=None
        super().__init__(policy, env, **{**kwargs, "rollout_buffer_class": buffer_class})  # type: ignore[arg-type]

    def set_collector(self, collector: SharedPolicyCollector) -> None:
        """Use ``collector`` for the next rollouts (for a model built without one)."""
        if not isinstance(collector, SharedPolicyCollector):
            raise TypeError(f"collector must be a SharedPolicyCollector, got {type(collector).__name__}")
        self.collector = collector

    def _setup_model(self) -> None:
        # SharedPPO.load: zips saved before SegmentRolloutBuffer existed (or by plain PPO) name SB3's buffer
        if self.rollout_buffer_class in (None, RolloutBuffer):
            self.rollout_buffer_class = SegmentRolloutBuffer
        _check_buffer_class(self.rollout_buffer_class)
        super()._setup_model()

    def collect_rollouts(
        self, env: VecEnv, callback: BaseCallback, rollout_buffer: RolloutBuffer, n_rollout_steps: int
    ) -> bool:
        """Fill ``rollout_buffer`` with ``n_rollout_steps`` AV transitions from the collector.

        ``num_timesteps`` counts every collected transition (the last pool step may collect
        a few more than the buffer keeps). It is kept current *during* the collection: the
        collector reports its running count after every pool step, and the model sets
        ``num_timesteps`` from it before calling ``callback.on_step()``, so callbacks see the
        same count SB3's own ``collect_rollouts`` would show them.
        """
        if self.collector is None:
            raise RuntimeError(
                "SharedPPO has no collector: build it with SharedPPO(..., collector=SharedPolicyCollector(pool, ...)) "
                "(or build_model(..., collector=...)), load it with SharedPPO.load(path, env=..., collector=...), "
                "or call model.set_collector(...) before learn()"
            )
        assert isinstance(rollout_buffer, SegmentRolloutBuffer)  # ensured by _setup_model
        self.policy.set_training_mode(False)
        rollout_buffer.reset()
        callback.on_rollout_start()
        start = self.num_timesteps
        before = len(self.collector.agent_returns)

        def on_step(collected: int) -> bool:
            self.num_timesteps = start + collected
            callback.update_locals({"collected": collected, "n_rollout_steps": n_rollout_steps})
            return callback.on_step()

        collected = self.collector.collect(self.policy, rollout_buffer, n_rollout_steps, on_step)
        self.num_timesteps = start + collected.transitions
        assert self.ep_info_buffer is not None  # set by learn() (SB3's _setup_learn) before any rollout
        for ret, length in self.collector.agent_returns[before:]:
            self.ep_info_buffer.extend([{"r": ret, "l": length}])
        if rollout_buffer.full:
            rollout_buffer.compute_returns_and_advantage(last_values=th.zeros(1), dones=np.ones(1))
        callback.update_locals(locals())
        callback.on_rollout_end()
        return collected.keep_going and rollout_buffer.full

    def train(self) -> None:
        """One PPO update (SB3's); :attr:`updating` is True meanwhile, so that an interrupt
        can tell whether the weights are those of a finished update."""
        self.updating = True
        try:
            super().train()
        finally:
            self.updating = False

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "collector", "updating"]


def build_model(
    observation_space: gym.Space,
    action_space: gym.Space,
    *,
    transitions_per_update: int,
    batch_size: int,
    learning_rate: float,
    clip_range: float,
    n_epochs: int,
    gamma: float,
    gae_lambda: float,
    ent_coef: float,
    net_arch: list[int],
    seed: int,
    tensorboard_log: str | None,
    collector: SharedPolicyCollector | None = None,
    masked: bool = False,
) -> SharedPPO:
    """A :class:`SharedPPO` with separate actor and critic MLPs of ``net_arch`` (``masked``: the
    observations end with the action mask, and the policy samples only admissible actions,
    :class:`~agents.masked_policy.MaskedActorCriticPolicy`)."""
    placeholder = DummyVecEnv([lambda: SpacesOnlyEnv(observation_space, action_space)])
    return SharedPPO(
        MaskedActorCriticPolicy if masked else "MlpPolicy",
        placeholder,
        collector=collector,
        n_steps=transitions_per_update,
        batch_size=batch_size,
        learning_rate=learning_rate,
        clip_range=clip_range,
        n_epochs=n_epochs,
        gamma=gamma,
        gae_lambda=gae_lambda,
        ent_coef=ent_coef,
        policy_kwargs={"net_arch": {"pi": list(net_arch), "vf": list(net_arch)}},
        seed=seed,
        tensorboard_log=tensorboard_log,
        device="cpu",
        verbose=0,
    )


class PPOPolicy:
    """A trained policy (``ppo:PATH``: an SB3 model zip, a training run directory or a shipped
    controller, see :mod:`agents.controller`) acting greedily (or sampling) for every AV at once."""

    av_driver: Literal["policy", "sumo"] = "policy"

    def __init__(self, path: str | Path, deterministic: bool = True) -> None:
        from agents.controller import is_controller, load_controller

        th.set_num_threads(1)
        self.path = resolve_model_path(path)
        self.model: PPO | ActorCriticPolicy = (
            load_controller(self.path) if is_controller(self.path) else PPO.load(str(self.path), device="cpu")
        )
        self.name = f"ppo:{self.path}"
        self.deterministic = deterministic
        self.observation_shape = self.model.observation_space.shape

    def reset(self, seed: int | None) -> None:
        if seed is not None:
            th.manual_seed(seed)

    def act(self, observations: dict[str, np.ndarray]) -> dict[str, int]:
        if not observations:
            return {}
        agents = sorted(observations)
        batch = np.stack([observations[a] for a in agents])
        if batch.shape[1:] != self.observation_shape:
            raise ValueError(
                f"model {self.path} expects observations of shape {self.observation_shape}, got {batch.shape[1:]}: "
                "evaluate with the observation type it was trained with (--obs)"
            )
        actions, _ = self.model.predict(batch, deterministic=self.deterministic)
        return {a: int(x) for a, x in zip(agents, np.asarray(actions).reshape(-1), strict=True)}
