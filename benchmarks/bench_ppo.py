"""PPO training throughput on our env against the learner's own bound (a benchmark, not a test).

    python benchmarks/bench_ppo.py --scenario simple --updates 3

In one process, with Table 1's hyper-parameters (7680 transitions per update, batch 64,
10 epochs, [256, 256] actor and critic), after one warm-up update each (process start,
imports, numba compilation and worker spawning are not timed):

(a) bound: SB3's PPO on a synthetic env with the same spaces and trivial dynamics
    (32 copies in a DummyVecEnv), i.e. the learner's own cost;
(b) ours: SharedPPO collecting real AV transitions from the SUMO env, in-process
    (``workers=0``) and from two worker processes (``workers=2``).
Prints timesteps/s and the ratio b/a (target >= 0.6).
"""

from __future__ import annotations

import argparse
import time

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


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenario", default="simple")
    p.add_argument("--obs", default="ttc", choices=("ttc", "kinematic"))
    p.add_argument("--scs", action=argparse.BooleanOptionalAction, default=True)
    p.add_argument("--updates", type=int, default=3)
    args = p.parse_args()
    th.set_num_threads(1)
    cfg = TrainConfig(scenario=args.scenario, obs=args.obs, scs=args.scs)
    rate_bound = bound(cfg, args.updates)
    rows = [("bound: synthetic env", rate_bound)]
    for workers in (0, 2):
        rows.append((f"ours, workers={workers}", ours(cfg, args.updates, workers)))
    print(
        f"scenario={args.scenario} obs={args.obs} scs={args.scs} updates={args.updates} "
        f"({cfg.transitions_per_update} transitions each, after one warm-up update)"
    )
    print(f"{'variant':<24} {'timesteps/s':>12} {'x bound':>8}")
    for name, rate in rows:
        print(f"{name:<24} {rate:>12.0f} {rate / rate_bound:>8.2f}")


if __name__ == "__main__":
    main()
