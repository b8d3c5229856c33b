"""The paper's reward terms of one AV and decision (r_c, r_a, r_s, r_l, and our r_missed and
r_intervention)."""

from __future__ import annotations

from ttc_sumo.envs.outcomes import ARRIVED, CRASHED, MISSED
from ttc_sumo.road.scenario import RewardWeights


def reward_terms(
    weights: RewardWeights,
    result: str | None,
    speed: float,
    lane_changed: bool,
    v_lo: float,
    v_hi: float,
    replaced: bool = False,
) -> dict[str, float]:
    """The named terms for an AV with ``result`` (its outcome, None if it drives on) at ``speed``
    (``replaced``: the safety layer replaced its action at this decision); the speed term scales
    the speed to [0, 1] between the lowest and highest target speed."""
    crashed = result == CRASHED
    scaled = min(max(float((speed - v_lo) / (v_hi - v_lo)), 0.0), 1.0) if v_hi > v_lo else 1.0
    return {
        "collision": weights.collision if crashed else 0.0,
        "arrival": weights.arrival if result == ARRIVED else 0.0,
        "speed": 0.0 if crashed else weights.speed * scaled,
        "lane_change": weights.lane_change if lane_changed else 0.0,
        "missed": weights.missed if result == MISSED else 0.0,
        "intervention": weights.intervention if replaced else 0.0,
    }
