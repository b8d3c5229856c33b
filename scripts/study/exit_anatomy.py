"""Where a policy's missed exits come from, on the held-out suite's first episodes (issue 21).

    python scripts/study/exit_anatomy.py --policy results/controllers/simple_ttc_goal_shield.zip --scenario simple

Per AV that missed its exit: its lane when it came within ``--window`` m of the exit lane, whether
it proposed LANE_RIGHT from a main lane there, and whether the safety layer replaced that. Uses the
policy's own observation and layer (from the config it carries).
"""

from __future__ import annotations

import argparse
import json
from collections import Counter

from agents.heldout import HELDOUT_SEED
from agents.model_files import model_config
from agents.ppo import PPOPolicy
from ttc_sumo.envs.config import EnvConfig
from ttc_sumo.envs.infos import OUTCOMES
from ttc_sumo.envs.ramp_merge import RampMergeEnv
from ttc_sumo.state.actions import Action


def anatomy(policy: str, scenario: str, episodes: int, window: float) -> dict[str, int]:
    pol = PPOPolicy(policy)
    config = model_config(pol.path)
    if config is None:
        raise SystemExit(f"--policy {policy}: it carries no training config")
    env = RampMergeEnv(scenario, EnvConfig.from_saved(config["train"]["env"]))  # the policy's own options
    start = env.road.exit_range[0] - window
    stats: Counter[str] = Counter()
    try:
        for k in range(episodes):
            obs, infos = env.reset(seed=HELDOUT_SEED + k)
            history: dict[str, list[tuple[float, int, int, int]]] = {a: [] for a in env.agents}
            while env.agents:
                where = {a: (float(infos[a]["position"]), int(infos[a]["lane"])) for a in env.agents}
                actions = pol.act({a: obs[a] for a in env.agents})
                obs, _, terms, truncs, infos = env.step(actions)
                for a, act in actions.items():
                    history[a].append((*where[a], act, int(infos[a]["executed_action"])))
                for a in actions:
                    if terms[a] and OUTCOMES[infos[a]["outcome"]] == "missed":
                        _count(stats, [h for h in history[a] if h[0] >= start])
    finally:
        env.close()
    return dict(stats)


def _count(stats: Counter[str], window: list[tuple[float, int, int, int]]) -> None:
    stats["missed"] += 1
    stats[f"in lane {window[0][1] if window else -1} at the window"] += 1
    right = [h for h in window if h[2] == Action.LANE_RIGHT and h[1] >= 1]
    stats["proposed LANE_RIGHT from a main lane"] += int(bool(right))
    stats["had LANE_RIGHT replaced"] += int(any(h[3] != Action.LANE_RIGHT for h in right))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", required=True, help="a model or controller zip (or a run directory)")
    parser.add_argument("--scenario", default="simple", choices=("simple", "hard"))
    parser.add_argument("--episodes", type=int, default=100, help="the suite's first N episodes (default: 100)")
    parser.add_argument("--window", type=float, default=150.0, help="m before the exit lane (default: 150)")
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error(f"--episodes {args.episodes}: give at least 1")
    try:
        stats = anatomy(args.policy, args.scenario, args.episodes, args.window)
    except (FileNotFoundError, ValueError) as exc:
        parser.error(f"--policy {args.policy}: {exc}")
    print(json.dumps(stats, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
