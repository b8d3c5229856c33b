"""A fixed agent set for tools that need one (SuperSuit's vector envs, then SB3).

:class:`~ttc_sumo.envs.ramp_merge.RampMergeEnv` is a PettingZoo ``ParallelEnv`` whose AVs leave when they
arrive, crash or miss the exit. SuperSuit's ``pettingzoo_env_to_vec_env_v1`` turns a parallel
env into a vector env with one slot per possible agent, and needs every agent in every step.
Its own ``black_death_v3`` would pad departed agents, but it only ends an episode when every
agent is terminated *and* truncated, which never happens here.

:class:`FixedAgentSet` keeps every AV in the dicts until the episode ends:

* an AV that has left gets a zero observation, reward 0 and an empty info, and is neither
  terminated nor truncated;
* when the last AV leaves, every AV is done together: truncated if the episode hit the time
  limit while it was still driving, terminated otherwise; every info of that step carries
  ``episode_metrics``.

What it costs: the learner trains on padded transitions (zero observations with zero reward)
and an AV's real end (its arrival or crash) is not a terminal step for it, so its value is
bootstrapped from a zero observation instead of ending there. Our own trainer
(:mod:`agents.rollout`) avoids both: it stores only real transitions and ends each AV's
segment where the AV leaves. Use this wrapper for the ecosystem's tools, ours for results.

    import supersuit as ss
    from ttc_sumo.envs.ramp_merge import RampMergeEnv
    from ttc_sumo.envs.fixed_agents import FixedAgentSet

    venv = ss.pettingzoo_env_to_vec_env_v1(FixedAgentSet(RampMergeEnv("simple", obs="ttc")))
    venv = ss.concat_vec_envs_v1(venv, 2, num_cpus=2, base_class="stable_baselines3")
"""

from __future__ import annotations

from typing import Any

import numpy as np
from pettingzoo.utils.env import ParallelEnv
from pettingzoo.utils.wrappers import BaseParallelWrapper

from ttc_sumo.envs.metrics import EPISODE_METRICS


class FixedAgentSet(BaseParallelWrapper):
    """Every possible AV in every step's dicts until the episode ends (see the module doc)."""

    def __init__(self, env: ParallelEnv) -> None:
        super().__init__(env)
        self._zero = {
            a: np.zeros(env.observation_space(a).shape, env.observation_space(a).dtype) for a in env.possible_agents
        }
        self.agents: list[str] = []

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        obs, infos = self.env.reset(seed=seed, options=options)
        self.agents = list(self.env.possible_agents)
        return self._full(obs), {a: infos.get(a, {}) for a in self.agents}

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        if not self.agents:
            raise RuntimeError("the episode is over: call reset()")
        live = set(self.env.agents)
        obs, rewards, terms, truncs, infos = self.env.step({a: act for a, act in actions.items() if a in live})
        over = not self.env.agents
        truncated = self._truncated(truncs) if over else dict.fromkeys(self.agents, False)
        terminated = {a: over and not truncated[a] for a in self.agents}
        full_infos = self._full_infos(infos, over)
        full_rewards = {a: float(rewards.get(a, 0.0)) for a in self.agents}
        full_obs = self._full(obs)
        if over:
            self.agents = []
        return full_obs, full_rewards, terminated, truncated, full_infos

    def _truncated(self, truncs: dict[str, bool]) -> dict[str, bool]:
        """At the episode's end: truncated for the AVs the env truncated, terminated for the others."""
        return {a: bool(truncs.get(a, False)) for a in self.agents}

    def _full_infos(self, infos: dict[str, dict], over: bool) -> dict[str, dict]:
        """Every AV's info (empty once it has left); at the episode's end each carries its metrics."""
        full_infos = {a: infos.get(a, {}) for a in self.agents}
        if not over:
            return full_infos
        metrics = next((i[EPISODE_METRICS] for i in infos.values() if EPISODE_METRICS in i), None)
        if metrics is None:
            return full_infos
        return {a: {**full_infos[a], EPISODE_METRICS: metrics} for a in self.agents}

    def _full(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {a: obs[a] if a in obs else self._zero[a] for a in self.env.possible_agents}
