"""A hand-written exit rule under a shield, on the held-out suite (issue 21: what the exit needs).

    python scripts/study/exit_rule.py --safety shield --episodes 100
    python scripts/study/exit_rule.py --safety shield-yield --target-speeds 10 15 20 25 30

The rule reads only the route features of ``ttc_goal``: a ramp AV in the acceleration lane
proposes LANE_LEFT, an AV in the left main lane (or in the right one past the start of the
exit lane) proposes LANE_RIGHT, every other AV FASTER. It never slows down itself: whether an
AV blocked beside the exit lane drops back is up to the layer's replacement. Prints JSON: the
per-episode means, crashed AVs and invariant violations in total, and the provenance.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from agents.heldout import HELDOUT_SEED
from agents.provenance import provenance
from ttc_sumo.envs.ramp_merge import RampMergeEnv
from ttc_sumo.observations.route_features import ROUTE_FEATURES
from ttc_sumo.road.scenario import Scenario
from ttc_sumo.safety import SAFETY_LAYERS
from ttc_sumo.state.actions import Action

_F = {name: k - len(ROUTE_FEATURES) for k, name in enumerate(ROUTE_FEATURES)}  # index from the end


def rule(obs: np.ndarray) -> int:
    """The rule's action for one AV's ``ttc_goal`` observation."""
    if obs[_F["in_accel"]] > 0.5:
        return int(Action.LANE_LEFT)
    if obs[_F["lane_2"]] > 0.5 or (obs[_F["lane_1"]] > 0.5 and obs[_F["to_diverge"]] <= 0.0):
        return int(Action.LANE_RIGHT)
    return int(Action.FASTER)


def measure(scenario: str | Scenario, safety: str, speeds: tuple[float, ...] | None, episodes: int) -> dict[str, float]:
    env = RampMergeEnv(scenario, obs="ttc_goal", safety=safety, target_speeds=speeds)
    keys = ("arrivals", "collisions", "missed", "mean_speed", "interventions", "fallbacks", "invariant_violations")
    rows = []
    try:
        for k in range(episodes):
            obs, _ = env.reset(seed=HELDOUT_SEED + k)
            while env.agents:
                obs, *_ = env.step({a: rule(o) for a, o in obs.items()})
            rows.append([float(getattr(env.metrics, key)) for key in keys])
    finally:
        env.close()
    table = np.array(rows)
    out: dict[str, float] = {key: round(float(table[:, j].mean()), 3) for j, key in enumerate(keys)}
    out["crashed_avs"] = int(table[:, 1].sum())
    out["invariant_violations"] = int(table[:, 6].sum())
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="simple", choices=("simple", "hard"))
    parser.add_argument("--safety", default="shield", choices=SAFETY_LAYERS.names(), help="default: shield")
    parser.add_argument("--target-speeds", type=float, nargs="+", metavar="M/S", help="default: the scenario's")
    parser.add_argument("--episodes", type=int, default=100, help="the suite's first N episodes (default: 100)")
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error(f"--episodes {args.episodes}: give at least 1")
    speeds = tuple(args.target_speeds) if args.target_speeds else None
    started = time.time()
    try:
        result = measure(args.scenario, args.safety, speeds, args.episodes)
    except ValueError as exc:  # speeds that do not fit
        errors = getattr(exc, "errors", None)
        parser.error(f"--target-speeds: {errors()[0]['msg'] if errors else exc}")
    fields = {"scenario": args.scenario, "safety": args.safety, "target_speeds": speeds, "episodes": args.episodes}
    print(json.dumps({**fields, **result, "provenance": provenance(started)}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
