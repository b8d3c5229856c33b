"""PPO training throughput on our env against the learner's own bound (a benchmark, not a test).

    python benchmarks/bench_ppo.py --scenario simple --updates 3

In one process, with Table 1's hyper-parameters (7680 transitions per update, batch 64,
10 epochs, [256, 256] actor and critic):

(a) bound: SB3's PPO on a synthetic env with the same spaces and trivial dynamics
    (32 copies in a DummyVecEnv), i.e. the learner's own cost;
(b) ours: SharedPPO collecting real AV transitions from the SUMO env, in-process
    (``--workers 0``) and from worker processes (``--workers 2``).
Prints timesteps/s and the ratio b/a (target >= 0.6).
"""

from __future__ import annotations

import argparse
import time

import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv

from agents.ppo import SpacesOnlyEnv
from agents.train import TrainConfig, train


def bound(cfg: TrainConfig, obs_space, act_space, updates: int) -> float:
    env = DummyVecEnv([lambda: SpacesOnlyEnv(obs_space, act_space)] * cfg.n_envs)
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
    n = updates * cfg.transitions_per_update
    t = time.perf_counter()
    model.learn(n)
    return n / (time.perf_counter() - t)


def ours(cfg: TrainConfig, updates: int, out: str) -> float:
    import shutil

    shutil.rmtree(out, ignore_errors=True)
    n = updates * cfg.transitions_per_update
    big = cfg.model_copy(update={"timesteps": n, "eval_every": 10**9, "checkpoint_every": 10**6})
    t = time.perf_counter()
    train(big, __import__("pathlib").Path(out))
    return n / (time.perf_counter() - t)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenario", default="simple")
    p.add_argument("--obs", default="ttc", choices=("ttc", "kinematic"))
    p.add_argument("--scs", action=argparse.BooleanOptionalAction, default=True)
    p.add_argument("--updates", type=int, default=3)
    args = p.parse_args()
    th.set_num_threads(1)
    from gymnasium import spaces

    from ttc_sumo.env import make_observation_space

    cfg = TrainConfig(scenario=args.scenario, obs=args.obs, scs=args.scs)
    rate_bound = bound(cfg, make_observation_space(args.obs), spaces.Discrete(5), args.updates)
    rows = [("bound: synthetic env", rate_bound)]
    for workers in (0, 2):
        c = cfg.model_copy(update={"n_workers": workers})
        rows.append((f"ours, workers={workers}", ours(c, args.updates, f"/tmp/ttc_sumo_bench_ppo_{workers}")))
    print(
        f"scenario={args.scenario} obs={args.obs} scs={args.scs} updates={args.updates} "
        f"({cfg.transitions_per_update} transitions each)"
    )
    print(f"{'variant':<24} {'timesteps/s':>12} {'x bound':>8}")
    for name, rate in rows:
        print(f"{name:<24} {rate:>12.0f} {rate / rate_bound:>8.2f}")


if __name__ == "__main__":
    main()
