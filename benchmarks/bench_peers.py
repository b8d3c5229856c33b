"""ttc-sumo against HighwayEnv, side by side: AV decisions per second (a benchmark, not a test).

    pip install -e ".[bench]"            # HighwayEnv (highway-env) as an optional extra
    python benchmarks/bench_peers.py --rounds 5 --seconds 4

Two pairs, each side run for ``--seconds`` of wall time per round, the sides alternating
within every round (so both see the same machine load); the medians over the rounds and
their ratio are printed. Random actions, TTC observations, resets included (every episode
is reset, seeded, and the reset is timed with the steps).

* ``simple`` (4 AVs + 6 background vehicles, a two-lane main road with an on-ramp and an
  off-ramp, SUMO at 10 Hz, decisions at 1 Hz, TTC grid 3 x 3 x 10) against ``highway-v0``
  configured with 4 controlled vehicles, 6 others and 2 lanes (15 Hz simulation, 1 Hz
  policy, TimeToCollision observation 3 x 3 x 10, 40 s duration).
* ``single`` (1 AV from the ramp + 6 background vehicles) against ``merge-v0`` (1 controlled
  vehicle, its own 4 others, 15 Hz / 1 Hz, TimeToCollision observation).

An *AV decision* is one controlled vehicle choosing one action: ttc-sumo counts the AVs
still in the episode at each step (AVs that left do not act); HighwayEnv's controlled
vehicles all act at every step until the episode ends. ttc-sumo runs with
``reset="fast"`` (SUMO stays loaded, see :class:`ttc_sumo.envs.config.EnvConfig`) and, as a
second row, with the default ``reset="reload"``.
"""

from __future__ import annotations

import argparse
import time
import warnings
from collections.abc import Callable

import numpy as np

Runner = Callable[[float], tuple[int, int]]  # seconds -> (AV decisions, episodes)


def _timed(episode: Callable[[int], int]) -> Runner:
    """A runner that plays seeded episodes (``episode(seed) -> AV decisions``) for some seconds."""
    seed = [0]

    def run(seconds: float) -> tuple[int, int]:
        decisions = episodes = 0
        end = time.perf_counter() + seconds
        while time.perf_counter() < end:
            decisions += episode(seed[0])
            seed[0] += 1
            episodes += 1
        return decisions, episodes

    return run


def ttc_sumo_runner(scenario: str, reset: str) -> tuple[Runner, Callable[[], None]]:
    from ttc_sumo.envs.ramp_merge import RampMergeEnv

    env = RampMergeEnv(scenario, obs="ttc", reset=reset)
    rng = np.random.default_rng(0)

    def episode(seed: int) -> int:
        env.reset(seed=seed)
        decisions = 0
        while env.agents:
            decisions += len(env.agents)
            env.step({a: int(rng.integers(5)) for a in env.agents})
        return decisions

    return _timed(episode), env.close


def highway_runner(env_id: str, controlled: int, config: dict) -> tuple[Runner, Callable[[], None]]:
    import gymnasium as gym
    import highway_env  # noqa: F401  (registers the envs)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # merge-v0 is "out of date" (v1 exists); the baseline
        env = gym.make(env_id, config=config)
    rng = np.random.default_rng(0)

    def act():
        if controlled == 1:
            return int(rng.integers(5))
        return tuple(int(rng.integers(5)) for _ in range(controlled))

    def episode(seed: int) -> int:
        env.reset(seed=seed)
        decisions, done = 0, False
        while not done:
            decisions += controlled
            _, _, term, trunc, _ = env.step(act())
            done = term or trunc
        return decisions

    return _timed(episode), env.close


HIGHWAY_4 = {
    "controlled_vehicles": 4,
    "vehicles_count": 6,
    "lanes_count": 2,
    "duration": 40,
    "simulation_frequency": 15,
    "policy_frequency": 1,
    "observation": {"type": "MultiAgentObservation", "observation_config": {"type": "TimeToCollision"}},
    "action": {"type": "MultiAgentAction", "action_config": {"type": "DiscreteMetaAction"}},
}
MERGE_1 = {"observation": {"type": "TimeToCollision"}, "simulation_frequency": 15, "policy_frequency": 1}


def measure(runner: tuple[Runner, Callable[[], None]], seconds: float) -> tuple[float, int]:
    run, close = runner
    try:
        run(min(1.0, seconds))  # warm-up: SUMO started, kernels compiled, caches filled
        t = time.perf_counter()
        decisions, episodes = run(seconds)
        return decisions / (time.perf_counter() - t), episodes
    finally:
        close()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--seconds", type=float, default=4.0, help="wall time per side and round")
    args = p.parse_args()
    try:
        import highway_env  # noqa: F401
    except ImportError:
        raise SystemExit('bench_peers.py: error: needs HighwayEnv: pip install -e ".[bench]"') from None

    pairs = {
        "simple vs highway-v0 (4 AVs)": (
            [("ttc-sumo simple fast", lambda: ttc_sumo_runner("simple", "fast")),
             ("ttc-sumo simple reload", lambda: ttc_sumo_runner("simple", "reload"))],
            ("highway-v0", lambda: highway_runner("highway-v0", 4, HIGHWAY_4)),
        ),
        "single vs merge-v0 (1 AV)": (
            [("ttc-sumo single fast", lambda: ttc_sumo_runner("single", "fast")),
             ("ttc-sumo single reload", lambda: ttc_sumo_runner("single", "reload"))],
            ("merge-v0", lambda: highway_runner("merge-v0", 1, MERGE_1)),
        ),
    }  # fmt: skip
    for pair, (ours, (peer_name, peer)) in pairs.items():
        rates: dict[str, list[float]] = {name: [] for name, _ in ours} | {peer_name: []}
        for _ in range(args.rounds):
            for name, make in [*ours, (peer_name, peer)]:  # alternating within the round
                rates[name].append(measure(make(), args.seconds)[0])
        med = {name: float(np.median(v)) for name, v in rates.items()}
        print(f"{pair}: median of {args.rounds} rounds x {args.seconds:g} s, AV decisions/s (resets included)")
        for name, value in med.items():
            print(f"  {name:<24} {value:>10.0f}   x{value / med[peer_name]:.1f} {peer_name}")


if __name__ == "__main__":
    main()
