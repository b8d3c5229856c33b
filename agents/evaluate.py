"""Run a policy for some episodes and collect the episode metrics."""

from __future__ import annotations

import logging
from collections.abc import Callable

import numpy as np

from agents.reference import Policy
from ttc_sumo.env import RampMergeEnv
from ttc_sumo.metrics import METRIC_FIELDS

log = logging.getLogger(__name__)


def run_episodes(
    env: RampMergeEnv,
    policy: Policy,
    episodes: int,
    seed: int,
    on_episode: Callable[[int, dict[str, float]], None] | None = None,
) -> list[dict[str, float]]:
    """Episode ``k`` is reset with seed ``seed + k`` (so any one episode can be replayed)."""
    if policy.av_driver != env.av_driver:
        raise ValueError(f"policy '{policy.name}' needs an env with av_driver='{policy.av_driver}'")
    results = []
    for k in range(episodes):
        obs, _ = env.reset(seed=seed + k)
        policy.reset(seed + k)
        infos: dict = {}
        while env.agents:
            obs, _, _, _, infos = env.step(policy.act(obs))
        metrics = next(iter(infos.values()))["episode"]
        results.append(metrics)
        if on_episode is not None:
            on_episode(k, metrics)
    return results


def mean_metrics(episodes: list[dict[str, float]]) -> dict[str, float]:
    """Mean of every metric over the episodes."""
    keys = [k for k in METRIC_FIELDS if episodes and k in episodes[0]]
    return {k: round(float(np.mean([e[k] for e in episodes])), 4) for k in keys}
