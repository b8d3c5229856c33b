"""RLlib (Ray's trainer) on the ramp-merge env: a ``MultiAgentEnv`` adapter.

RLlib's own ``ParallelPettingZooEnv`` trips on three things of ours, which this adapter does
differently:

* **flat observations**: RLlib's default encoders refuse the (3, 3, 10) TTC grid and the
  (16, 5) kinematic table; the adapter flattens them (a ``Box`` of the same bounds, 1-D);
* **the episode's end**: at the time limit some AVs may terminate in the same step as the
  others are truncated, and RLlib's wrapper then sets neither ``__all__`` (it needs *all*
  terminated or *all* truncated) and steps an env with no AVs; here ``__all__`` is set in
  both dicts when no AV is left (``terminateds["__all__"]`` if none was truncated);
* **render(mode)**: RLlib passes a mode; the env's ``render_mode`` decides instead.

Shared-policy PPO (the paper's parameter sharing) is one policy mapped from every AV::

    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.tune.registry import register_env
    from ttc_sumo.envs.rllib import RLlibRampMerge, shared_policy_mapping

    register_env("ttc_sumo", lambda cfg: RLlibRampMerge(**cfg))
    config = (
        PPOConfig()
        .environment("ttc_sumo", env_config={"scenario": "simple", "obs": "ttc", "safety": "scs"})
        .env_runners(num_env_runners=2, num_envs_per_env_runner=1)  # one SUMO per runner process
        .multi_agent(policies={"shared"}, policy_mapping_fn=shared_policy_mapping)
    )
    algo = config.build_algo()
    algo.train()

libsumo runs one simulation per process: keep ``num_envs_per_env_runner=1`` (with
``num_env_runners=0`` the driver's own runner holds the one env). Importing this module
imports Ray; ``import ttc_sumo`` does not.
"""

from __future__ import annotations

from collections.abc import Hashable
from typing import Any

import numpy as np
from gymnasium import spaces
from ray.rllib.env.multi_agent_env import MultiAgentEnv

from ttc_sumo.envs.ramp_merge import RampMergeEnv

SHARED_POLICY = "shared"


def shared_policy_mapping(agent_id: str, episode: Any = None, **kwargs: Any) -> str:
    """Every AV acts with the one shared policy."""
    return SHARED_POLICY


def _flat_box(box: spaces.Box) -> spaces.Box:
    return spaces.Box(box.low.reshape(-1), box.high.reshape(-1), dtype=np.float32)


class RLlibRampMerge(MultiAgentEnv):
    """:class:`~ttc_sumo.envs.ramp_merge.RampMergeEnv` as an RLlib ``MultiAgentEnv`` (see the module
    docstring). Keyword arguments are the env's (``scenario``, ``obs``, ``safety``, ...)."""

    def __init__(self, **env_kwargs: Any) -> None:
        super().__init__()
        self.env = RampMergeEnv(**env_kwargs)
        first = self.env.possible_agents[0]
        self.possible_agents: list[Hashable | str] = list(self.env.possible_agents)
        self.agents: list[Hashable | str] = []
        obs_space = _flat_box(self.env.observation_space(first))
        act_space = self.env.action_space(first)
        self.observation_spaces = {a: obs_space for a in self.possible_agents}
        self.action_spaces = {a: act_space for a in self.possible_agents}

    @staticmethod
    def _flat(obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {a: np.asarray(o, dtype=np.float32).reshape(-1) for a, o in obs.items()}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, infos = self.env.reset(seed=seed, options=options)
        self.agents = list(self.env.agents)
        return self._flat(obs), infos

    def step(self, action_dict: dict[Hashable | str, Any]):
        obs, rewards, terms, truncs, infos = self.env.step({str(a): int(x) for a, x in action_dict.items()})
        self.agents = list(self.env.agents)
        over = not self.env.agents
        truncated_any = any(truncs.values())
        terms = {**terms, "__all__": over and not truncated_any}
        truncs = {**truncs, "__all__": over and truncated_any}
        return self._flat(obs), rewards, terms, truncs, infos

    # RLlib's own wrappers call render(mode=...): accept it (the env's render_mode decides)
    def render(self, mode: str | None = None) -> np.ndarray | None:  # type: ignore[override]
        return self.env.render()

    def close(self) -> None:
        self.env.close()
