"""The TraCI fallback against libsumo, in one process (a benchmark, not a test).

    python benchmarks/bench_backends.py --scenario hard --safety shield --episodes 10

Two envs of the same configuration live side by side, as ``sumo_backend="auto"`` makes them:
the first on libsumo, the second on TraCI (a ``sumo`` process over a socket). Both run the same
episodes (seeds, random actions) in alternating rounds; prints decisions/s of each, TraCI's time
per decision relative to libsumo's, and the reset cost of each (``reset="reload"``).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from ttc_sumo.envs.ramp_merge import RampMergeEnv


def _episode(env: RampMergeEnv, seed: int) -> tuple[int, float, float]:
    """Decisions, seconds stepping and seconds resetting of one random-action episode."""
    rng = np.random.default_rng(seed)
    t = time.perf_counter()
    env.reset(seed=seed)
    reset = time.perf_counter() - t
    n = 0
    t = time.perf_counter()
    while env.agents:
        env.step({a: int(rng.integers(5)) for a in env.agents})
        n += 1
    return n, time.perf_counter() - t, reset


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="hard")
    ap.add_argument("--obs", default="ttc_goal")
    ap.add_argument("--safety", default="shield")
    ap.add_argument("--episodes", type=int, default=10)
    args = ap.parse_args()
    envs = {
        name: RampMergeEnv(args.scenario, obs=args.obs, safety=args.safety, sumo_backend=name)
        for name in ("libsumo", "traci")
    }
    totals = {name: np.zeros(3) for name in envs}
    try:
        for env in envs.values():  # warm-up: kernels compiled, SUMO started
            _episode(env, 10**6)
        for k in range(args.episodes):
            for name, env in envs.items():
                totals[name] += _episode(env, k)
    finally:
        for env in envs.values():
            env.close()
    print(f"{args.scenario}, obs {args.obs}, safety {args.safety}, {args.episodes} episodes each")
    base = totals["libsumo"][1] / totals["libsumo"][0]
    for name, (n, step, reset) in totals.items():
        per = step / n
        print(
            f"  {name:8s} {n / step:8.0f} decisions/s  {per * 1e3:6.2f} ms/decision ({per / base:4.2f}x libsumo)"
            f"  reset {reset / args.episodes * 1e3:6.1f} ms"
        )


if __name__ == "__main__":
    main()
