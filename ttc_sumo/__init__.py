"""ttc-sumo: safe multi-AV highway ramp merging on Eclipse SUMO."""

import gymnasium

from ttc_sumo.road.scenario import Scenario, ScenarioError, load_scenario
from ttc_sumo.version import __version__

# 80 decisions: the default ``single`` scenario's time_limit / decision_period (tested).
gymnasium.register(
    id="ttc_sumo/RampMerge-v0", entry_point="ttc_sumo.envs.gym_env:RampMergeGymEnv", max_episode_steps=80
)

__all__ = ["Scenario", "ScenarioError", "load_scenario", "RampMergeEnv", "parallel_env", "__version__"]


def __getattr__(name: str):
    # Lazy: importing the package must not import libsumo (e.g. for `ttc-sumo netgen`).
    if name in ("RampMergeEnv", "parallel_env"):
        from ttc_sumo.envs import ramp_merge as env

        return env.RampMergeEnv
    raise AttributeError(name)
