"""Where an env step's time goes: SUMO's own steps against the Python around them (a benchmark).

    python benchmarks/bench_step_parts.py --scenario simple --episodes 300

Random actions, TTC observations, ``reset="fast"``, one process. Each part of
:class:`ttc_sumo.envs.ramp_merge.RampMergeEnv` is wrapped in a ``perf_counter`` timer (a wrapper costs
well under a microsecond, small against the parts) and printed in microseconds per env step and
as a share of the whole loop; ``sumo`` is libsumo's own ``simulation.step`` (the 10 SUMO steps of
a decision). Parts nest: ``_simulate`` contains ``sumo`` (but for the reset's insertion step),
``_read`` and the outcomes; ``step`` contains all but ``reset``.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from typing import Any

import numpy as np

import ttc_sumo.sim.simulation as simulation
from ttc_sumo.envs.actuation import Actuation
from ttc_sumo.envs.outcomes import Outcomes
from ttc_sumo.envs.ramp_merge import RampMergeEnv
from ttc_sumo.road.scenario import ScenarioError

PARTS: tuple[tuple[type, str], ...] = (
    (RampMergeEnv, "reset"),
    (RampMergeEnv, "step"),
    (RampMergeEnv, "_apply_safety"),
    (Actuation, "apply"),
    (RampMergeEnv, "_simulate"),
    (RampMergeEnv, "_read"),
    (RampMergeEnv, "_observe"),
    (RampMergeEnv, "_conclude"),
    (Outcomes, "conclude"),
    (Outcomes, "reroute_missed"),
)


def _timed(f: Callable, key: str, acc: dict[str, float]) -> Callable:
    clock = time.perf_counter

    def g(*args: Any, **kwargs: Any) -> Any:
        t = clock()
        try:
            return f(*args, **kwargs)
        finally:
            acc[key] += clock() - t

    return g


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenario", default="simple")
    p.add_argument("--episodes", type=int, default=300)
    args = p.parse_args()
    if args.episodes < 1:
        p.error(f"--episodes must be >= 1, got {args.episodes}")

    acc = dict.fromkeys(("sumo", *(f"{cls.__name__}.{name}" for cls, name in PARTS)), 0.0)
    simulation._sumo_step = _timed(simulation._sumo_step, "sumo", acc)
    for cls, name in PARTS:
        setattr(cls, name, _timed(getattr(cls, name), f"{cls.__name__}.{name}", acc))
    try:
        env = RampMergeEnv(args.scenario, obs="ttc", reset="fast")
    except ScenarioError as exc:
        p.error(f"--scenario: {exc}")
    rng = np.random.default_rng(0)

    def play(episodes: int, first_seed: int) -> tuple[int, int]:
        decisions = steps = 0
        for seed in range(first_seed, first_seed + episodes):
            env.reset(seed=seed)
            while env.agents:
                decisions += len(env.agents)
                steps += 1
                env.step({a: int(rng.integers(5)) for a in env.agents})
        return decisions, steps

    try:
        play(10, 10**6)  # warm-up: SUMO started, kernels loaded
        for k in acc:
            acc[k] = 0.0
        t = time.perf_counter()
        decisions, steps = play(args.episodes, 0)
        total = time.perf_counter() - t
    finally:
        env.close()
    print(
        f"{args.scenario}: {args.episodes} episodes, {steps} env steps, {decisions / steps:.2f} AVs acting per step, "
        f"{decisions / total:.0f} AV decisions/s"
    )
    print(f"  {'part':<30} {'us/step':>8} {'share':>6}")
    for k, v in [*acc.items(), ("whole loop", total)]:
        print(f"  {k:<30} {v / steps * 1e6:8.1f} {v / total:6.0%}")


if __name__ == "__main__":
    main()
