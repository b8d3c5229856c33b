"""Env step cost against raw libsumo stepping, in one process (a benchmark, not a test).

    python benchmarks/bench_env.py --scenario simple --episodes 20

(a) ``raw``: after the same reset, only ``simulation.step()`` for as many decisions as
    the env episode with that seed took (the same traffic, no reads, no control);
(b) the env with random actions: kinematic observation, TTC observation, and TTC
    observation + safety check system.
Prints decisions/s per variant and its time per decision relative to (a).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from ttc_sumo.env import RampMergeEnv


def _episode(env: RampMergeEnv, seed: int) -> tuple[int, float]:
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    n = 0
    t = time.perf_counter()
    while env.agents:
        env.step({a: int(rng.integers(5)) for a in env.agents})
        n += 1
    return n, time.perf_counter() - t


def _raw(env: RampMergeEnv, seed: int, decisions: int) -> float:
    env.reset(seed=seed)
    k = env.scenario.steps_per_decision
    step = env.sim.step
    t = time.perf_counter()
    for _ in range(decisions * k):
        step()
    return time.perf_counter() - t


def _overhead_share(scenario: str, seeds: list[int]) -> dict[str, float]:
    """Time the TTC/SCS parts inside the very same ttc + scs episodes (instrumented)."""
    import ttc_sumo.env as env_mod

    env = RampMergeEnv(scenario, obs="ttc", scs=True)
    spent = [0.0]

    def timed(fn):
        def wrapper(*a, **k):
            t = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                spent[0] += time.perf_counter() - t

        return wrapper

    env.safety.check = timed(env.safety.check)
    orig_obs, orig_snap = env_mod.ttc_observations, env.snapshot
    env_mod.ttc_observations = timed(orig_obs)
    env.snapshot = timed(orig_snap)  # nested calls inside check are counted once: snapshot is cached
    try:
        runs = [_episode(env, s) for s in seeds]
    finally:
        env_mod.ttc_observations = orig_obs
        env.close()
    n = sum(k for k, _ in runs)
    total = sum(t for _, t in runs)
    ttc = spent[0]
    return {"ttc_ms": 1000 * ttc / n, "step_ms": 1000 * total / n, "added": ttc / (total - ttc)}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenario", default="simple")
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--repeats", type=int, default=3, help="best of N per variant")
    args = p.parse_args()

    variants: dict[str, dict] = {
        "env kinematic": {"obs": "kinematic"},
        "env ttc": {"obs": "ttc"},
        "env ttc + scs": {"obs": "ttc", "scs": True},
    }

    seeds = list(range(args.episodes))
    # Decisions per seed come from the kinematic env; the raw run repeats that count.
    env = RampMergeEnv(args.scenario, obs="kinematic")
    lengths = {s: _episode(env, s)[0] for s in seeds}
    total = sum(lengths.values())
    raw = min(sum(_raw(env, s, lengths[s]) for s in seeds) for _ in range(args.repeats))
    env.close()
    rows = [("raw libsumo", total, raw)]
    for name, kwargs in variants.items():
        env = RampMergeEnv(args.scenario, **kwargs)
        runs = [[_episode(env, s) for s in seeds] for _ in range(args.repeats)]
        env.close()
        best = min(runs, key=lambda r: sum(t for _, t in r))
        rows.append((name, sum(n for n, _ in best), sum(t for _, t in best)))
    share = _overhead_share(args.scenario, seeds)
    print(f"scenario={args.scenario} episodes={args.episodes} decisions={total} (best of {args.repeats})")
    print(f"{'variant':<16} {'decisions/s':>12} {'ms/decision':>12} {'x raw':>7}")
    for name, n, secs in rows:
        ratio = (secs / n) / (raw / total)
        print(f"{name:<16} {n / secs:>12.0f} {1000 * secs / n:>12.3f} {ratio:>7.2f}")
    print(
        f"in the ttc + scs episodes, snapshot + TTC observation + SCS take {share['ttc_ms']:.3f} ms of a "
        f"{share['step_ms']:.3f} ms step: they add {100 * share['added']:.0f}% to the rest of the step"
    )


if __name__ == "__main__":
    main()
