"""Where a policy's AVs lose speed: mean AV speed by origin and SUMO lane, sampled at every
decision, on the held-out suite's first episodes (issue 21).

    python scripts/study/speed_by_edge.py --policy ppo:results/controllers/simple_ttc_goal_shield.zip
    python scripts/study/speed_by_edge.py --policy sumo

A ``ppo:`` model runs with its own env options (observation, layer, target speeds); ``sumo`` is
SUMO's own driver. Prints JSON: per origin (``main``/``ramp``) and lane (e.g. ``accel_0``, the
acceleration lane), the decisions sampled and their mean speed, and the provenance.
"""

from __future__ import annotations

import argparse
import json
import time
from collections import defaultdict

import numpy as np

from agents.heldout import HELDOUT_SEED
from agents.provenance import provenance
from agents.reference import make_policy
from ttc_sumo.envs.config import EnvConfig
from ttc_sumo.envs.ramp_merge import RampMergeEnv


def measure(policy_spec: str, scenario: str, episodes: int) -> dict[str, dict[str, float]]:
    policy = make_policy(policy_spec)
    if policy_spec.startswith("ppo:"):
        from agents.model_files import model_config

        config = EnvConfig.from_saved(model_config(policy_spec[4:])["train"]["env"])  # type: ignore[index]
    else:
        config = EnvConfig(av_driver=policy.av_driver)
    env = RampMergeEnv(scenario, config)
    n_main = env.scenario.autonomous.main  # av_0 .. av_{main-1} start on the main road
    samples: dict[str, list[float]] = defaultdict(list)
    try:
        for k in range(episodes):
            obs, _ = env.reset(seed=HELDOUT_SEED + k)
            policy.reset(HELDOUT_SEED + k)
            while env.agents:
                v = env.vehicle_states()
                driving = set(env.agents)
                for vid, lane, speed in zip(v["ids"], v["lane"], v["speed"], strict=True):
                    if vid in driving:
                        origin = "main" if int(vid.split("_")[1]) < n_main else "ramp"
                        samples[f"{origin} {lane}"].append(speed)
                        samples[f"{origin} all"].append(speed)
                obs, *_ = env.step(policy.act(obs))
    finally:
        env.close()
    return {key: {"decisions": len(x), "mean_speed": round(float(np.mean(x)), 2)} for key, x in sorted(samples.items())}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", required=True, help="ppo:PATH or a reference policy (sumo, idle, random)")
    parser.add_argument("--scenario", default="simple", choices=("simple", "hard"))
    parser.add_argument("--episodes", type=int, default=50, help="the suite's first N episodes (default: 50)")
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error(f"--episodes {args.episodes}: give at least 1")
    started = time.time()
    try:
        result = measure(args.policy, args.scenario, args.episodes)
    except (FileNotFoundError, ValueError, TypeError) as exc:
        parser.error(f"--policy {args.policy}: {exc}")
    print(json.dumps({"policy": args.policy, "scenario": args.scenario, "episodes": args.episodes,
                      "by_lane": result, "provenance": provenance(started)}, indent=2))  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
