"""TTC observation and safety check cost: frozen reference vs current code, in one process.

    python benchmarks/bench_ttc.py --episodes 5 --repeats 5

Realistic snapshots are collected by running the real env (``RampMergeEnv(scenario,
obs="kinematic")``, random actions) and keeping, at every decision, the snapshot, the road
and the AV indices (plus the random actions, used as the proposed actions of the safety
check). Then, on exactly those inputs, ``ttc_observations`` and ``SafetyCheck.check`` of
the frozen pre-optimisation copy (``ttc_reference``) and of ``ttc_sumo`` are timed
(best of ``--repeats`` passes over all snapshots) and the results are compared. Prints
microseconds per call and the speed-up; the machine may be busy, so only the ratios of
runs in the same process are meaningful.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from ttc_reference import scs as ref_scs
from ttc_reference import ttc_observation as ref_obs
from ttc_sumo.observations import ttc_grid as new_obs
from ttc_sumo.safety import scs as new_scs
from ttc_sumo.state.actions import N_ACTIONS


def collect(scenario: str, episodes: int, seed0: int = 0) -> list[tuple]:
    """``(snapshot, road, av_indices, proposed)`` at every decision of random-action episodes."""
    from ttc_sumo.envs.ramp_merge import RampMergeEnv

    env = RampMergeEnv(scenario, obs="kinematic")
    out = []
    try:
        for seed in range(seed0, seed0 + episodes):
            rng = np.random.default_rng(seed)
            env.reset(seed=seed)
            while env.agents:
                actions = {a: int(rng.integers(N_ACTIONS)) for a in env.agents}
                # Kept as the env made it (fresh arrays every decision; some are strided columns).
                snap = env.snapshot()
                row = {vid: i for i, vid in enumerate(snap.ids)}
                idx = [row[a] for a in env.agents if a in row]
                proposed = {row[a]: actions[a] for a in env.agents if a in row}
                out.append((snap, env.road, np.array(idx), proposed))
                env.step(actions)
    finally:
        env.close()
    return out


def _time(fns, data, repeats: int) -> list[float]:
    """Best-of-``repeats`` seconds per call of each ``fn(*item)`` over ``data``; the
    variants alternate within every repeat so that they see the same machine load."""
    best = [np.inf] * len(fns)
    for _ in range(repeats):
        for v, fn in enumerate(fns):
            t = time.perf_counter()
            for item in data:
                fn(*item)
            best[v] = min(best[v], time.perf_counter() - t)
    return [b / len(data) for b in best]


def _same_scs(a, b) -> bool:
    """Bit-for-bit the same outcome (actions, order, records and every TTC)."""
    return (
        a.executed == b.executed
        and a.order == b.order
        and a.ttc == b.ttc
        and a.initial_ttc == b.initial_ttc
        and [vars(r) for r in a.replacements] == [vars(r) for r in b.replacements]
    )


def bench(scenario: str, episodes: int, repeats: int, threshold: float) -> None:
    data = collect(scenario, episodes)
    n_veh = np.mean([len(d[0]) for d in data])
    n_av = np.mean([len(d[2]) for d in data])
    horizon, bw = 10.0, 1.0
    obs_in = [(s, r, i, horizon, bw) for s, r, i, _ in data]
    ref_chk, new_chk = ref_scs.SafetyCheck(threshold, horizon), new_scs.SafetyCheck(threshold, horizon)
    scs_in = [(s, r, p) for s, r, _, p in data]

    ok_obs = all(np.array_equal(ref_obs.ttc_observations(*x), new_obs.ttc_observations(*x)) for x in obs_in)
    ref_res = [ref_chk.check(*x) for x in scs_in]
    new_res = [new_chk.check(*x) for x in scs_in]
    ok_scs = all(_same_scs(a, b) for a, b in zip(ref_res, new_res, strict=True))
    n_rep = sum(len(r.replacements) for r in ref_res)
    reexamined = sum(1 for r in ref_res if r.initial_ttc and min(r.initial_ttc.values()) < threshold)

    rows = [
        ("ttc_observations", *_time([ref_obs.ttc_observations, new_obs.ttc_observations], obs_in, repeats)),
        (f"SafetyCheck({threshold:g}).check", *_time([ref_chk.check, new_chk.check], scs_in, repeats)),
    ]
    print(
        f"\nscenario={scenario}: {len(data)} decisions, mean {n_veh:.1f} vehicles, {n_av:.1f} AVs; "
        f"{reexamined} decisions with an AV below the threshold, {n_rep} replacements"
    )
    print(f"bit-identical results: observations {ok_obs}, safety check {ok_scs}")
    print(f"{'function':<24} {'reference us':>13} {'new us':>9} {'speed-up':>9}")
    for name, ref_t, new_t in rows:
        print(f"{name:<24} {1e6 * ref_t:>13.1f} {1e6 * new_t:>9.1f} {ref_t / new_t:>8.1f}x")


def first_calls() -> None:
    """Time of the first call of each entry point in this process: numba compiles the
    kernels then, or loads them from its on-disk cache (``__pycache__``) if it is warm."""
    from ttc_sumo.road.geometry import Road
    from ttc_sumo.state.snapshot import TrafficSnapshot

    n = 3
    snap = TrafficSnapshot(
        ids=("a", "b", "c"),
        s=np.array([10.0, 30.0, 60.0]),
        lane=np.array([1, 1, 2]),
        speed=np.array([25.0, 20.0, 30.0]),
        length=np.full(n, 5.0),
        accel=np.full(n, 3.0),
        decel=np.full(n, 5.0),
        max_speed=np.full(n, 35.0),
        is_av=np.array([True, False, True]),
        is_static=np.zeros(n, dtype=bool),
        target_index=np.array([1, -1, 1]),
    )
    road = Road(np.array([[0.0, 100.0]]), np.array([100.0]), np.array([20.0, 25.0, 30.0]))
    for name, fn in (
        ("ttc_observations", lambda: new_obs.ttc_observations(snap, road, [0, 2])),
        ("SafetyCheck.check", lambda: new_scs.SafetyCheck(3.0).check(snap, road, {0: 2, 2: 0})),
        ("plans_ttc (NoSafety)", lambda: new_scs.NoSafety().check(snap, road, {0: 2, 2: 0})),
    ):
        t = time.perf_counter()
        fn()
        print(f"first call of {name}: {1e3 * (time.perf_counter() - t):.0f} ms")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenarios", nargs="+", default=["simple", "hard"])
    p.add_argument("--episodes", type=int, default=5)
    p.add_argument("--repeats", type=int, default=5, help="best of N passes")
    p.add_argument("--threshold", type=float, default=3.0)
    args = p.parse_args()
    first_calls()
    for sc in args.scenarios:
        bench(sc, args.episodes, args.repeats, args.threshold)


if __name__ == "__main__":
    main()
