"""Env step cost against raw libsumo stepping, in one process (a benchmark, not a test).

    python benchmarks/bench_env.py --scenario simple --episodes 20

(a) ``raw``: after the same reset, only ``simulation.step()`` for as many decisions as
    the env episode with that seed took (the same traffic, no reads, no control);
(b) the env with random actions: kinematic observation, TTC observation, TTC observation
    + the paper's safety check system, + SUMO's own safety, + the fail-safe shield.
Prints decisions/s per variant and its time per decision relative to (a), then the time
the TTC observation + SCS, and the shield, take inside their own episodes (instrumented),
and (c) ``reset()`` with ``reset="reload"`` (SUMO reloads) against ``reset="fast"`` (SUMO
stays loaded), alternating rounds, as ms per reset and as a share of a random episode.
Episodes under a safety layer are longer and keep more vehicles alive (fewer crashes), so
compare whole-step rates with care; the shares are the layers' own cost.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from ttc_sumo.envs.ramp_merge import RampMergeEnv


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


def _timer(spent: list[float]):
    def timed(fn):
        def wrapper(*a, **k):
            t = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                spent[0] += time.perf_counter() - t

        return wrapper

    return timed


def _overhead_share(scenario: str, seeds: list[int]) -> dict[str, float]:
    """Time the TTC/SCS parts inside the very same ttc + scs episodes (instrumented)."""
    import ttc_sumo.observations.ttc_grid as obs_mod

    env = RampMergeEnv(scenario, obs="ttc", safety="scs")
    spent = [0.0]
    timed = _timer(spent)
    env.safety.check = timed(env.safety.check)
    orig_obs, orig_snap = obs_mod.ttc_observations, env.snapshot
    obs_mod.ttc_observations = timed(orig_obs)
    env.snapshot = timed(orig_snap)  # nested calls inside check are counted once: snapshot is cached
    try:
        runs = [_episode(env, s) for s in seeds]
    finally:
        obs_mod.ttc_observations = orig_obs
        env.close()
    n = sum(k for k, _ in runs)
    total = sum(t for _, t in runs)
    ttc = spent[0]
    return {"ttc_ms": 1000 * ttc / n, "step_ms": 1000 * total / n, "added": ttc / (total - ttc)}


def _shield_share(scenario: str, seeds: list[int]) -> dict[str, float]:
    """Time the shield inside its own ttc + shield episodes: its decision check and its work
    between decisions (the env's per-step reads for it included)."""
    env = RampMergeEnv(scenario, obs="ttc", safety="shield")
    check, between = [0.0], [0.0]
    env.safety.check = _timer(check)(env.safety.check)
    env._supervision.step = _timer(between)(env._supervision.step)
    try:
        runs = [_episode(env, s) for s in seeds]
    finally:
        env.close()
    n = sum(k for k, _ in runs)
    total = sum(t for _, t in runs)
    return {
        "check_ms": 1000 * check[0] / n,
        "between_ms": 1000 * between[0] / n,
        "step_ms": 1000 * total / n,
    }


def _reset_cost(scenario: str, seeds: list[int], repeats: int) -> dict[str, float]:
    """Median ms per ``reset`` of each mode over alternating rounds, and ms per decision."""
    times: dict[str, list[float]] = {"reload": [], "fast": []}
    decision_ms: list[float] = []
    for _ in range(repeats):
        for mode in times:
            env = RampMergeEnv(scenario, obs="ttc", reset=mode)
            env.reset(seed=seeds[0])  # SUMO started (and the kernels warm) before timing
            t = time.perf_counter()
            for s in seeds:
                env.reset(seed=s)
            times[mode].append(1000 * (time.perf_counter() - t) / len(seeds))
            if mode == "fast":
                runs = [_episode(env, s) for s in seeds[:5]]
                decision_ms.append(1000 * sum(t for _, t in runs) / sum(n for n, _ in runs))
            env.close()
    out = {mode: float(np.median(v)) for mode, v in times.items()}
    out["decision"] = float(np.median(decision_ms))
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenario", default="simple")
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--repeats", type=int, default=3, help="best of N per variant")
    args = p.parse_args()

    variants: dict[str, dict] = {
        "env kinematic": {"obs": "kinematic"},
        "env ttc": {"obs": "ttc"},
        "env ttc + scs": {"obs": "ttc", "safety": "scs"},
        "env ttc + sumo": {"obs": "ttc", "safety": "sumo"},
        "env ttc + shield": {"obs": "ttc", "safety": "shield"},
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
    shield = _shield_share(args.scenario, seeds)
    reset = _reset_cost(args.scenario, seeds, args.repeats)
    print(f"scenario={args.scenario} episodes={args.episodes} decisions={total} (best of {args.repeats})")
    print(f"{'variant':<16} {'decisions/s':>12} {'ms/decision':>12} {'x raw':>7}")
    for name, n, secs in rows:
        ratio = (secs / n) / (raw / total)
        print(f"{name:<16} {n / secs:>12.0f} {1000 * secs / n:>12.3f} {ratio:>7.2f}")
    print(
        f"in the ttc + scs episodes, snapshot + TTC observation + SCS take {share['ttc_ms']:.3f} ms of a "
        f"{share['step_ms']:.3f} ms step: they add {100 * share['added']:.0f}% to the rest of the step"
    )
    print(
        f"in the ttc + shield episodes, the shield takes {shield['check_ms'] + shield['between_ms']:.3f} ms per "
        f"decision ({shield['check_ms']:.3f} at the decision, {shield['between_ms']:.3f} between decisions) "
        f"of a {shield['step_ms']:.3f} ms step"
    )
    per_episode = total / len(seeds)
    for mode in ("reload", "fast"):
        share = reset[mode] / (reset[mode] + per_episode * reset["decision"])
        print(
            f"reset {mode:<6} {reset[mode]:.3f} ms ({100 * share:.0f}% of a random episode of "
            f"{per_episode:.1f} decisions at {reset['decision']:.3f} ms)"
        )
    print(f"reset fast / reload: {reset['fast'] / reset['reload']:.2f}")


if __name__ == "__main__":
    main()
