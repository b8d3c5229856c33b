"""Run a policy for some episodes and collect the episode metrics (optionally traced)."""

from __future__ import annotations

import logging
from collections.abc import Callable
from pathlib import Path

import numpy as np

from agents.reference import Policy
from ttc_sumo.env import RampMergeEnv
from ttc_sumo.metrics import METRIC_FIELDS

log = logging.getLogger(__name__)

DecisionHook = Callable[[RampMergeEnv, dict, dict[str, int], dict, dict], None]
"""Called after every decision with (env, vehicles before it, actions, rewards, infos)."""


def run_episode(
    env: RampMergeEnv,
    policy: Policy,
    seed: int,
    trace: str | Path | None = None,
    on_decision: DecisionHook | None = None,
) -> dict[str, float]:
    """One episode reset with ``seed``; returns its metrics. ``trace`` writes a recording."""
    from ttc_sumo.trace import TraceWriter

    obs, _ = env.reset(seed=seed)
    policy.reset(seed)
    writer = TraceWriter(trace, env, seed, policy.name) if trace is not None else None
    infos: dict = {}
    try:
        while env.agents:
            before = env.vehicle_states() if writer is not None or on_decision is not None else {}
            actions = policy.act(obs)
            obs, rewards, _, _, infos = env.step(actions)
            if writer is not None:
                writer.decision(env, before, actions, rewards, infos)
            if on_decision is not None:
                on_decision(env, before, actions, rewards, infos)
        metrics = next(iter(infos.values()))["episode"]
    finally:
        if writer is not None:
            writer.close(next(iter(infos.values())).get("episode") if infos else None)
    return metrics


def run_episodes(
    env: RampMergeEnv,
    policy: Policy,
    episodes: int,
    seed: int,
    on_episode: Callable[[int, dict[str, float]], None] | None = None,
    trace_dir: str | Path | None = None,
) -> list[dict[str, float]]:
    """Episode ``k`` is reset with seed ``seed + k`` (so any one episode can be replayed);
    with ``trace_dir`` its recording is ``trace_dir/episode_<k>.jsonl``."""
    if policy.av_driver != env.av_driver:
        raise ValueError(f"policy '{policy.name}' needs an env with av_driver='{policy.av_driver}'")
    results = []
    for k in range(episodes):
        trace = Path(trace_dir) / f"episode_{k}.jsonl" if trace_dir is not None else None
        metrics = run_episode(env, policy, seed + k, trace=trace)
        results.append(metrics)
        if on_episode is not None:
            on_episode(k, metrics)
    return results


def mean_metrics(episodes: list[dict[str, float]]) -> dict[str, float]:
    """Mean of every metric over the episodes."""
    keys = [k for k in METRIC_FIELDS if episodes and k in episodes[0]]
    return {k: round(float(np.mean([e[k] for e in episodes])), 4) for k in keys}
