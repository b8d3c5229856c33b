"""The hardest braking every class of vehicle did, against the worst-case model's bound.

Usage: python scripts/guarantee/braking.py [--scenario hard] [--policy random] [--episodes 200]
[--seed 7500000] [--out results/guarantee/braking.md]; ``--scenario`` also takes a stress variant
(``ttc-sumo stress --list``), e.g. ``hard/dense_idm``.

Runs episodes under the shield and, after every SUMO step, reads every vehicle's speed (the
supervision's subscription) and takes its braking as the speed drop over the step. Classes:
background vehicles (bound: their ``emergencyDecel``), AVs the policy drives, AVs handed to SUMO
(arrived, or missed the exit; an AV handed over at a decision counts as the policy's until that
decision's period ends); bound of both AV classes: their ``decel``. Prints (and writes) a
markdown table: vehicle-steps, the hardest braking seen, the bound, and how many steps exceeded
it (by more than 1e-6 m/s^2).
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path
from typing import Any

from agents.evaluate import run_episodes
from agents.reference import make_policy
from ttc_sumo.atomic_files import atomic_path
from ttc_sumo.envs.ramp_merge import RampMergeEnv

log = logging.getLogger("braking")


def _scenario(name: str) -> Any:
    """A shipped scenario's name or path as it is; a stress variant's scenario."""
    if "/" not in name or name.endswith((".yaml", ".yml")):
        return name
    from agents.stress import variants

    found = [v for v in variants() if v.name == name]
    if not found:
        raise ValueError(f"--scenario {name}: no such stress variant (ttc-sumo stress --list)")
    return found[0].scenario()


def measure(scenario: str, policy: str, episodes: int, seed: int) -> dict[str, dict[str, float]]:
    pol = make_policy(policy)
    env = RampMergeEnv(_scenario(scenario), obs="ttc", safety="shield", av_driver=pol.av_driver)
    dt = env.sim.step_length
    bound = {
        "background": max(env.scenario.environmental.vehicle.decel, env.scenario.environmental.vehicle.emergency_decel),
        "AV (policy)": env.scenario.autonomous.vehicle.decel,
        "AV (handed to SUMO)": env.scenario.autonomous.vehicle.decel,
    }
    stats = {k: {"steps": 0, "hardest": 0.0, "bound": b, "over": 0} for k, b in bound.items()}
    last: dict[str, float] = {}
    inner = env.sim.step

    def step() -> list[tuple[str, str]]:
        pairs = inner()
        ids, _, _, speed = env.sim.read_watched()
        driving = set(env.agents)
        for vid, v in zip(ids, speed, strict=True):
            if vid.startswith("obstacle"):
                continue
            if vid in last:
                cls = (
                    "background"
                    if vid.startswith("env")
                    else "AV (policy)"
                    if vid in driving
                    else "AV (handed to SUMO)"
                )
                b = (last[vid] - float(v)) / dt
                st = stats[cls]
                st["steps"] += 1
                st["hardest"] = max(st["hardest"], b)
                st["over"] += int(b > st["bound"] + 1e-6)
            last[vid] = float(v)
        return pairs

    env.sim.step = step  # type: ignore[method-assign]
    try:
        run_episodes(env, pol, episodes, seed, on_episode=lambda k, m: last.clear())
    finally:
        env.close()
    return stats


def table(stats: dict[str, dict[str, float]], head: str) -> str:
    lines = [
        head,
        "",
        "| vehicles | vehicle-steps | hardest braking (m/s²) | bound (m/s²) | steps beyond it |",
        "|---|---|---|---|---|",
    ]
    for cls, st in stats.items():
        lines.append(f"| {cls} | {st['steps']} | {st['hardest']:.2f} | {st['bound']:.1f} | {st['over']} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="hard")
    ap.add_argument("--policy", default="random")
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--seed", type=int, default=7_500_000)
    ap.add_argument("--out", type=Path, default=None, help="also write the table here")
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    try:
        stats = measure(args.scenario, args.policy, args.episodes, args.seed)
    except ValueError as exc:
        ap.error(str(exc))
    cmd = (
        f"`python scripts/guarantee/braking.py --scenario {args.scenario} --policy {args.policy} "
        f"--episodes {args.episodes} --seed {args.seed}`"
    )
    text = table(stats, f"Hardest braking per vehicle class, {args.scenario}, {args.policy} under the shield ({cmd}):")
    print(text, end="")
    if args.out is not None:
        with atomic_path(args.out) as tmp:
            tmp.write_text(text)


if __name__ == "__main__":
    main()
