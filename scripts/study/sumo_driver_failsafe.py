"""How often SUMO's own driver (``--policy sumo``) keeps the shield's fail-safe toward its leader,
on the held-out suite's first episodes (issue 21: the speed the shield may reach).

    python scripts/study/sumo_driver_failsafe.py --scenario simple --episodes 100

At every decision, per AV SUMO drives: does braking at the AV's ``decel`` keep a positive gap
while its leader in its lane brakes at the shield's worst case (a background car at
``max(decel, emergencyDecel)``, an AV at its ``decel``; :mod:`ttc_sumo.safety.worst_case`)? The
shield keeps that at every SUMO step, so a driver that breaks it drives closer than any shielded
controller may. Prints JSON: decisions, those with a leader, those that break it, the median
deficit (m), and the provenance.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from agents.heldout import HELDOUT_SEED
from agents.provenance import provenance
from agents.reference import SumoPolicy
from ttc_sumo.envs.ramp_merge import RampMergeEnv
from ttc_sumo.kernels.failsafe import braking_min_gap
from ttc_sumo.safety.worst_case import worst_braking

LOOK_AHEAD = 200.0  # m: farther leaders never bind a fail-safe at these speeds


def measure(scenario: str, episodes: int) -> dict[str, str | int | float]:
    env = RampMergeEnv(scenario, obs="ttc_goal", av_driver="sumo")
    policy = SumoPolicy()
    av, bg = env.scenario.autonomous.vehicle, env.scenario.environmental.vehicle
    worst_bg = worst_braking(bg.decel, bg.emergency_decel, bounded=False)
    dt = env.scenario.step_length
    decisions, led, deficits = 0, 0, []
    try:
        for k in range(episodes):
            obs, _ = env.reset(seed=HELDOUT_SEED + k)
            while env.agents:
                obs, *_ = env.step(policy.act(obs))
                ids = [a for a in env.agents if a in env.sim.vehicle_ids()]
                speed, leaders, gap, lead_speed = env.sim.following(ids, LOOK_AHEAD)
                decisions += len(ids)
                for v, lead, g, vl in zip(speed, leaders, gap, lead_speed, strict=True):
                    if not lead:
                        continue
                    led += 1
                    worst = av.decel if lead in env.possible_agents else worst_bg
                    left = braking_min_gap(0.0, v, av.decel, g + av.min_gap, vl, worst, False, dt)
                    if left <= 0.0:
                        deficits.append(-left)
    finally:
        env.close()
    return {
        "scenario": scenario,
        "episodes": episodes,
        "av_decisions": decisions,
        "with_a_leader": led,
        "fail_safe_broken": len(deficits),
        "share_broken": round(len(deficits) / max(decisions, 1), 4),
        "median_deficit_m": round(float(np.median(deficits)), 2) if deficits else 0.0,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="simple", choices=("simple", "hard"))
    parser.add_argument("--episodes", type=int, default=100, help="the suite's first N episodes (default: 100)")
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error(f"--episodes {args.episodes}: give at least 1")
    started = time.time()
    result = measure(args.scenario, args.episodes)
    print(json.dumps({**result, "provenance": provenance(started)}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
