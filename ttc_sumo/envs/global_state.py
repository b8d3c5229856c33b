"""The env's global state for centralised critics (PettingZoo's ``state()`` / ``state_space``).

Layout, for ``n`` AVs (``possible_agents`` order) with an observation of ``d`` numbers: AV ``i``'s
observation, flattened, in slot ``[i*d, (i+1)*d)`` (zeros once it has left, and before the first
reset), then ``n`` flags, 1.0 for an AV still driving. Fixed size for the whole run, so MAPPO
critics, skrl and TorchRL can stack it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from gymnasium import spaces


def state_space(observation_space: spaces.Box, n_agents: int) -> spaces.Box:
    """The bounds of :func:`global_state` (zeros, the departed slots, lie inside every observation's)."""
    low = np.minimum(observation_space.low.ravel(), 0.0)
    high = np.maximum(observation_space.high.ravel(), 0.0)
    flags = np.zeros(n_agents), np.ones(n_agents)
    return spaces.Box(
        np.concatenate([np.tile(low, n_agents), flags[0]]).astype(np.float32),
        np.concatenate([np.tile(high, n_agents), flags[1]]).astype(np.float32),
        dtype=np.float32,
    )


def global_state(
    possible_agents: Sequence[str], live: Sequence[str], last_obs: Mapping[str, np.ndarray], obs_size: int
) -> np.ndarray:
    """Every live AV's last observation in its slot, then the live flags (module docstring)."""
    n = len(possible_agents)
    out = np.zeros(n * obs_size + n, dtype=np.float32)
    alive = set(live)
    for i, agent in enumerate(possible_agents):
        if agent in alive and agent in last_obs:
            out[i * obs_size : (i + 1) * obs_size] = np.asarray(last_obs[agent], dtype=np.float32).ravel()
            out[n * obs_size + i] = 1.0
    return out


class ParallelSurface:
    """PettingZoo's whole ``ParallelEnv`` surface beyond ``observation_space(agent)``: the
    ``observation_spaces`` / ``action_spaces`` dicts (skrl reads them from ``env.unwrapped``) and
    the global ``state()`` / ``state_space``. For an env with ``possible_agents``, ``agents``,
    ``observation_space(agent)``, ``action_space(agent)`` and ``_last_obs`` (its last observations)."""

    possible_agents: list[str]
    agents: list[str]
    _last_obs: dict[str, np.ndarray]

    def observation_space(self, agent: str) -> spaces.Box:
        raise NotImplementedError

    def action_space(self, agent: str) -> spaces.Discrete:
        raise NotImplementedError

    @property
    def observation_spaces(self) -> dict[str, spaces.Box]:
        return {a: self.observation_space(a) for a in self.possible_agents}

    @property
    def action_spaces(self) -> dict[str, spaces.Discrete]:
        return {a: self.action_space(a) for a in self.possible_agents}

    @property
    def state_space(self) -> spaces.Box:
        return state_space(self.observation_space(self.possible_agents[0]), len(self.possible_agents))

    def state(self) -> np.ndarray:
        """Every AV's last observation in its slot, then the live flags (module docstring)."""
        size = int(np.prod(self.observation_space(self.possible_agents[0]).shape))
        return global_state(self.possible_agents, self.agents, self._last_obs, size)
