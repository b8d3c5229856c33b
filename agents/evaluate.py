"""Run a policy for some episodes and collect the episode metrics (optionally traced).

:func:`evaluate` is what ``ttc-sumo run`` / ``eval`` and the experiments' final evaluations
call: it builds the env, runs the episodes and returns an :class:`Evaluation` (no printing);
the caller prints or writes it.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from agents.reference import Policy, make_policy
from ttc_sumo.envs.config import EnvConfig
from ttc_sumo.envs.metrics import EPISODE_METRICS, METRIC_FIELDS
from ttc_sumo.road.scenario import Scenario, load_scenario

if TYPE_CHECKING:
    from ttc_sumo.envs.ramp_merge import RampMergeEnv

log = logging.getLogger(__name__)

DecisionHook = Callable[["RampMergeEnv", dict, dict[str, int], dict, dict], None]
"""Called after every decision with (env, vehicles before it, actions, rewards, infos)."""
EpisodeHook = Callable[[int, dict[str, float]], None]
"""Called after every episode with (episode index k, its metrics)."""


def run_episode(
    env: RampMergeEnv,
    policy: Policy,
    seed: int,
    trace: str | Path | None = None,
    on_decision: DecisionHook | None = None,
) -> dict[str, float]:
    """One episode reset with ``seed``; returns its metrics. ``trace`` writes a recording."""
    from ttc_sumo.envs.trace import TraceWriter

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
        metrics = next(iter(infos.values()))[EPISODE_METRICS]
    finally:
        if writer is not None:
            writer.close(next(iter(infos.values())).get(EPISODE_METRICS) if infos else None)
    return metrics


def run_episodes(
    env: RampMergeEnv,
    policy: Policy,
    episodes: int,
    seed: int,
    on_episode: EpisodeHook | None = None,
    trace_dir: str | Path | None = None,
) -> list[dict[str, float]]:
    """Episode ``k`` is reset with seed ``seed + k`` (so any one episode can be replayed);
    with ``trace_dir`` its recording is ``trace_dir/episode_<k>.jsonl``."""
    if policy.av_driver != env.config.av_driver:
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


@dataclass(frozen=True)
class Evaluation:
    """Episodes of one policy under one env config, and their mean."""

    scenario: str
    policy: str
    config: EnvConfig
    seed: int
    episodes: list[dict[str, float]]
    mean: dict[str, float]

    def as_json(self) -> dict[str, Any]:
        """The ``--json`` document of ``ttc-sumo run`` / ``eval``."""
        c = self.config
        return {
            "scenario": self.scenario,
            "policy": self.policy,
            "obs": c.obs,
            "scs": c.scs,
            "ttc_threshold": c.ttc_threshold,
            "scs_brake": c.scs_brake,
            "safety": c.safety,
            "reset": c.reset,
            "seed": self.seed,
            "episodes": self.episodes,
            "mean": self.mean,
        }


def evaluate(
    scenario: Scenario | str | Path,
    policy: Policy | str,
    config: EnvConfig,
    episodes: int,
    seed: int,
    *,
    gui: bool = False,
    save_trace: str | Path | None = None,
    sumo_output: str | Path | None = None,
    on_episode: EpisodeHook | None = None,
) -> Evaluation:
    """Run ``policy`` (a :class:`Policy` or a CLI name such as ``random`` or ``ppo:PATH``) for
    ``episodes`` episodes seeded ``seed + k``. The env's ``av_driver`` is the policy's."""
    from ttc_sumo.envs.ramp_merge import RampMergeEnv

    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    pol = make_policy(policy) if isinstance(policy, str) else policy
    if config.safety != "none" and pol.av_driver == "sumo":
        raise ValueError(
            f"--safety {config.safety} wraps a policy's actions; the 'sumo' policy lets SUMO drive (use --safety none)"
        )
    config = config.model_copy(update={"av_driver": pol.av_driver})
    env = RampMergeEnv(sc, config, gui=gui, sumo_output=sumo_output)
    try:
        results = run_episodes(env, pol, episodes, seed, on_episode=on_episode, trace_dir=save_trace)
    finally:
        env.close()
    return Evaluation(sc.name, pol.name, config, seed, results, mean_metrics(results))
