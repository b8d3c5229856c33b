"""Gymnasium view of a single-AV ramp-merge scenario (``ttc_sumo/RampMerge-v0``).

Action, Observation, Reward and Episode End are those of the one AV of
:class:`ttc_sumo.envs.ramp_merge.RampMergeEnv` (see its docstring); ``info`` is that AV's info.
The scenario must have exactly one AV (e.g. the shipped ``single``).

``gymnasium.make("ttc_sumo/RampMerge-v0")`` adds ``TimeLimit(max_episode_steps=80)``, the
``single`` scenario's ``time_limit`` / ``decision_period`` (the env truncates at its scenario's
time limit by itself; for a single-AV scenario of your own with a longer limit pass
``max_episode_steps=`` to ``gymnasium.make``). ``render_fps`` is the decision rate.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from ttc_sumo.envs.ramp_merge import RampMergeEnv
from ttc_sumo.road.scenario import Scenario


class RampMergeGymEnv(gym.Env[np.ndarray, int]):
    """One AV merging from the ramp and taking the exit, SUMO traffic around it.

    Args:
        scenario: a single-AV :class:`Scenario`, shipped name or YAML path.
        obs: ``"kinematic"``, ``"ttc"`` or ``"ttc_goal"``.
        render_mode: ``None``, ``"human"`` (sumo-gui) or ``"rgb_array"`` (top-down frames).
        **env_kwargs: passed on to :class:`RampMergeEnv`.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 1}

    def __init__(
        self,
        scenario: Scenario | str | Path = "single",
        obs: str = "kinematic",
        render_mode: str | None = None,
        **env_kwargs: Any,
    ) -> None:
        self.env = RampMergeEnv(scenario, obs=obs, render_mode=render_mode, **env_kwargs)
        if len(self.env.possible_agents) != 1:
            n = len(self.env.possible_agents)
            self.env.close()
            raise ValueError(
                f"scenario '{self.env.scenario.name}' has {n} AVs; the Gymnasium view needs exactly one. "
                "Use ttc_sumo.envs.ramp_merge.RampMergeEnv (PettingZoo) for several AVs."
            )
        self.metadata = {**self.metadata, "render_fps": 1.0 / self.env.scenario.decision_period}
        self.agent = self.env.possible_agents[0]
        self.observation_space = self.env.observation_space(self.agent)
        self.action_space = self.env.action_space(self.agent)
        self.render_mode = render_mode
        self._last_mask = np.ones(int(self.action_space.n), dtype=np.int8)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        # The wrapped env owns the episode RNG; seed it from ours so that
        # reset(seed=s) fixes the episode and reset() continues the sequence.
        episode_seed = int(self.np_random.integers(0, 2**31 - 1))
        obs, infos = self.env.reset(seed=episode_seed, options=options)
        self._last_mask = infos[self.agent]["action_mask"]
        return obs[self.agent], infos[self.agent]

    def step(self, action: int | np.integer) -> tuple[np.ndarray, float, bool, bool, dict]:
        obs, rewards, terms, truncs, infos = self.env.step({self.agent: int(action)})
        a = self.agent
        self._last_mask = infos[a]["action_mask"]
        return obs[a], rewards[a], terms[a], truncs[a], infos[a]

    def action_masks(self) -> np.ndarray:
        """The AV's action mask (bool, one per action) of the last reset or step: the actions the
        safety layer keeps whatever happens (all True without a masking layer; all False: none is,
        the fallback runs). sb3-contrib's ``MaskablePPO`` calls it; an all-False mask is given
        as all True, since a categorical over no action is undefined."""
        mask = np.asarray(self._last_mask, dtype=bool)
        return mask if mask.any() else np.ones_like(mask)

    def render(self) -> Any:  # gymnasium types it with an unbound RenderFrame TypeVar
        return self.env.render()

    def close(self) -> None:
        self.env.close()
