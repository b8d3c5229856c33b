"""The end of one decision: each driving AV's reward, termination, truncation and info, and what
the episode's metrics count of it."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ttc_sumo.envs.episode import Episode
from ttc_sumo.envs.infos import OUTCOMES, scs_info
from ttc_sumo.envs.outcomes import CRASHED
from ttc_sumo.envs.rewards import reward_terms
from ttc_sumo.road.scenario import RewardWeights
from ttc_sumo.state.readings import VehicleReadings

Infos = dict[str, dict[str, Any]]


@dataclass(frozen=True)
class Decision:
    """What the AVs did at one decision.

    Attributes:
        proposed, executed: each AV's proposed and executed action.
        records: the safety layer's record of each AV whose action it replaced.
        lane_changed: whether each AV changed lanes.
        outcome: how each AV that left the episode left it (``arrived``, ``crashed``, ``missed``).
    """

    proposed: dict[str, int]
    executed: dict[str, int]
    records: dict[str, dict[str, Any]]
    lane_changed: dict[str, bool]
    outcome: dict[str, str]


def settle(
    decision: Decision,
    agents: list[str],
    readings: VehicleReadings,
    ep: Episode,
    weights: RewardWeights,
    speed_range: np.ndarray,
    truncate: bool,
) -> tuple[dict[str, float], dict[str, bool], dict[str, bool], Infos]:
    """Rewards, terminations, truncations and infos of the ``agents`` that drove ``decision``
    (``truncate``: the time limit is reached; the speed term scales speeds between the first and last
    of ``speed_range``: ``reward.speed_range``, else the task's target speeds); counts their
    outcomes and speeds in ``ep.metrics``."""
    rewards, terms, truncs, infos = {}, {}, {}, {}
    ep.metrics.invariant_violations = len(ep.supervision.violations)
    for a in agents:
        result = decision.outcome.get(a)
        speed = 0.0 if result == CRASHED else readings.speed_of(a)
        if result != CRASHED:
            ep.metrics.add_speed(speed)
        replaced = a in decision.records
        parts = reward_terms(
            weights, result, speed, decision.lane_changed[a], speed_range[0], speed_range[-1], replaced
        )
        rewards[a] = float(sum(parts.values()))
        terms[a] = result is not None
        truncs[a] = truncate and result is None
        ep.metrics.count_outcome(result, truncs[a])
        infos[a] = {
            "reward_terms": parts,
            "proposed_action": decision.proposed[a],
            "executed_action": decision.executed[a],
            "scs": scs_info(decision.records.get(a)),
            "braked_steps": ep.supervision.braked.get(a, 0),
            "invariant_violations": ep.supervision.period_violations.get(a, 0),
            "outcome": OUTCOMES.index(result or ("timeout" if truncs[a] else "driving")),
            **readings.where(a),
        }
    return rewards, terms, truncs, infos
