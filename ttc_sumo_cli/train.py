"""``ttc-sumo train``: its flags are :class:`~agents.train_config.TrainConfig`'s fields (and the
env options of :data:`~agents.train_config.DEFAULT_TRAIN_ENV`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from agents.train_config import DEFAULT_TRAIN_ENV, TrainConfig
from ttc_sumo_cli.common import add_command, check_output_dir, seed
from ttc_sumo_cli.flags import FieldFlags
from ttc_sumo_cli.options import add_env_flags, env_options

#: The TrainConfig fields with a flag after ``--out``/``--resume``, in the order of ``--help``.
RUN_FIELDS = (
    "n_workers",
    "worker_backend",
    "eval_every",
    "eval_episodes",
    "n_steps",
    "n_envs",
    "batch_size",
    "learning_rate",
    "checkpoint_every",
    "seed_scheme",
)


def register(sub: argparse._SubParsersAction) -> None:
    tr = add_command(sub, "train", "train the shared PPO policy")
    flags = FieldFlags(tr)
    flags.add(TrainConfig, "scenario")
    add_env_flags(flags, base=DEFAULT_TRAIN_ENV)
    flags.add(TrainConfig, "timesteps")
    flags.add(TrainConfig, "seed", type=seed)
    tr.add_argument("--out", type=Path, required=True)
    tr.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    for name in RUN_FIELDS:
        flags.add(TrainConfig, name)
    tr.set_defaults(
        func=cmd_train, flags=flags, interrupt_hint=" (the same command with --resume continues from the checkpoint)"
    )


def cmd_train(args: argparse.Namespace) -> int:
    from ttc_sumo.road.scenario import load_scenario

    check_output_dir("--out", args.out)
    cfg = TrainConfig(env=env_options(args, DEFAULT_TRAIN_ENV), **args.flags.values(args, TrainConfig))
    load_scenario(cfg.scenario)  # fail early on a bad scenario
    from agents.train import train  # torch and SB3: once the options are known to be good

    final = train(cfg, args.out, resume=args.resume)
    print(f"model: {final}\nmetrics: {args.out / 'metrics.csv'}\ntensorboard --logdir {args.out / 'tb'}")
    return 0
