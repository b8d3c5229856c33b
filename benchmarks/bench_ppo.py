"""PPO training throughput on our env against the learner's own bound (a benchmark, not a test).

    python benchmarks/bench_ppo.py --scenario simple --updates 3

In one process, with Table 1's hyper-parameters (7680 transitions per update, batch 64,
10 epochs, [256, 256] actor and critic), after one warm-up update each (process start,
imports, numba compilation and worker spawning are not timed):

(a) bound: SB3's PPO on a synthetic env with the same spaces and trivial dynamics
    (32 copies in a DummyVecEnv), i.e. the learner's own cost;
(b) ours: SharedPPO collecting real AV transitions from the SUMO env, in-process
    (``workers=0``) and from two worker processes (``workers=2``).
Prints timesteps/s and the ratio b/a (target >= 0.6), then where the in-process run's time
goes (instrumented, a second pass): SB3's gradient epochs (``train``), and within the
collection SUMO's own steps, the observation, the safety layer, the rest of the env's step
and reset, and what is left (policy forward passes, the segment buffer, the collector).
``--reset fast`` trains on envs that keep SUMO loaded (see ``EnvConfig.reset``).
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict

import torch as th
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv

from agents.ppo import SpacesOnlyEnv
from agents.rollout import SharedPolicyCollector
from agents.train import TrainConfig
from agents.workers import EnvPool


def _timed_learn(model, cfg: TrainConfig, updates: int) -> float:
    n = cfg.transitions_per_update
    model.learn(n)  # warm-up update
    t = time.perf_counter()
    model.learn(updates * n, reset_num_timesteps=False)
    return updates * n / (time.perf_counter() - t)


def bound(cfg: TrainConfig, updates: int) -> float:
    obs, act = cfg.env.observation_space(), spaces.Discrete(5)
    env = DummyVecEnv([lambda: SpacesOnlyEnv(obs, act)] * cfg.n_envs)
    model = PPO(
        "MlpPolicy",
        env,
        n_steps=cfg.n_steps,
        batch_size=cfg.batch_size,
        n_epochs=cfg.n_epochs,
        learning_rate=cfg.learning_rate,
        clip_range=cfg.clip_range,
        ent_coef=cfg.ent_coef,
        policy_kwargs={"net_arch": {"pi": cfg.net_arch, "vf": cfg.net_arch}},
        device="cpu",
        seed=0,
    )
    return _timed_learn(model, cfg, updates)


def ours(cfg: TrainConfig, updates: int, workers: int) -> float:
    pool = EnvPool(cfg.env_kwargs(), n_workers=workers)
    try:
        model = cfg.build_model(collector=SharedPolicyCollector(pool, 0, cfg.gamma, cfg.learn_from))
        return _timed_learn(model, cfg, updates)
    finally:
        pool.close()


def _wrap(obj: object, name: str, spent: dict[str, float], key: str) -> None:
    fn = getattr(obj, name)

    def timed(*a, **k):
        t = time.perf_counter()
        try:
            return fn(*a, **k)
        finally:
            spent[key] += time.perf_counter() - t

    setattr(obj, name, timed)


def breakdown(cfg: TrainConfig, updates: int) -> dict[str, float]:
    """Seconds per part of ``updates`` in-process updates (after a warm-up update)."""
    import ttc_sumo.sim.simulation as simulation

    pool = EnvPool(cfg.env_kwargs(), n_workers=0)
    try:
        model = cfg.build_model(collector=SharedPolicyCollector(pool, 0, cfg.gamma, cfg.learn_from))
        model.learn(cfg.transitions_per_update)  # warm-up (builds the env)
        env = pool._local
        spent: dict[str, float] = defaultdict(float)
        _wrap(model, "train", spent, "SB3 gradient epochs")
        _wrap(model, "collect_rollouts", spent, "collection")
        _wrap(env, "step", spent, "env step")
        _wrap(env, "reset", spent, "env reset")
        _wrap(env, "_observe", spent, "observation")
        _wrap(env, "_apply_safety", spent, "safety layer")
        orig_step = simulation._sumo_step
        _wrap(simulation, "_sumo_step", spent, "SUMO steps")  # SumoSimulation.step looks it up per call
        t = time.perf_counter()
        try:
            model.learn(updates * cfg.transitions_per_update, reset_num_timesteps=False)
        finally:
            simulation._sumo_step = orig_step
        spent["total"] = time.perf_counter() - t
        return dict(spent)
    finally:
        pool.close()


def _print_breakdown(spent: dict[str, float]) -> None:
    total = spent["total"]
    env_parts = spent["SUMO steps"] + spent["observation"] + spent["safety layer"]
    env_rest = spent["env step"] + spent["env reset"] - env_parts  # obs/SUMO also run inside reset
    rows = [
        ("SB3 gradient epochs (train)", spent["SB3 gradient epochs"]),
        ("collection: SUMO steps", spent["SUMO steps"]),
        ("collection: observation", spent["observation"]),
        ("collection: safety layer", spent["safety layer"]),
        ("collection: rest of env step + reset", env_rest),
        ("collection: policy, buffer, collector", spent["collection"] - spent["env step"] - spent["env reset"]),
        ("other (callbacks, logging)", total - spent["collection"] - spent["SB3 gradient epochs"]),
    ]
    print(f"where the in-process run's {total:.1f} s go:")
    for name, secs in rows:
        print(f"  {name:<40} {secs:>7.2f} s {100 * secs / total:>5.1f} %")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenario", default="simple")
    p.add_argument("--obs", default="ttc", choices=("ttc", "kinematic"))
    p.add_argument("--scs", action=argparse.BooleanOptionalAction, default=True)
    p.add_argument("--updates", type=int, default=3)
    p.add_argument("--reset", default="reload", choices=("reload", "fast"))
    args = p.parse_args()
    th.set_num_threads(1)
    env = {"obs": args.obs, "safety": "scs" if args.scs else "none", "reset": args.reset}
    cfg = TrainConfig(scenario=args.scenario, env=env)
    rate_bound = bound(cfg, args.updates)
    rows = [("bound: synthetic env", rate_bound)]
    for workers in (0, 2):
        rows.append((f"ours, workers={workers}", ours(cfg, args.updates, workers)))
    print(
        f"scenario={args.scenario} obs={args.obs} scs={args.scs} reset={args.reset} updates={args.updates} "
        f"({cfg.transitions_per_update} transitions each, after one warm-up update)"
    )
    print(f"{'variant':<24} {'timesteps/s':>12} {'x bound':>8}")
    for name, rate in rows:
        print(f"{name:<24} {rate:>12.0f} {rate / rate_bound:>8.2f}")
    _print_breakdown(breakdown(cfg, args.updates))


if __name__ == "__main__":
    main()
