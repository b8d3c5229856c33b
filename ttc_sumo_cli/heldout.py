"""``ttc-sumo heldout``: a policy on the held-out evaluation suite (:mod:`agents.heldout`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from agents.reference import policy_usage
from ttc_sumo_cli.common import add_command, check_output_dir, only_writer
from ttc_sumo_cli.flags import FieldFlags
from ttc_sumo_cli.options import add_env_flags, policy_env_options

SHIPPED = ("simple", "hard", "single")


def register(sub: argparse._SubParsersAction) -> None:
    from agents.heldout import HELDOUT_EPISODES, HELDOUT_SEED

    p = add_command(sub, "heldout", f"a policy on the held-out evaluation suite (episodes seeded {HELDOUT_SEED:,}+)")
    flags = FieldFlags(p)
    p.add_argument(
        "--scenario", default="simple", choices=SHIPPED, help="a shipped scenario (the suite is per scenario)"
    )
    p.add_argument("--policy", required=True, help=policy_usage())
    add_env_flags(flags, model_default="a ppo model's, else {}", reset=False)
    p.add_argument("--episodes", type=int, default=HELDOUT_EPISODES, help="the suite's first N episodes")
    p.add_argument("--workers", type=int, default=2, help="worker processes (one SUMO each)")
    p.add_argument("--out", type=Path, required=True, help="episodes.csv, summary.json/.md (resumable)")
    p.add_argument("--against", type=Path, default=None, help="another heldout --out: paired differences to it")
    p.set_defaults(func=cmd_heldout, flags=flags, interrupt_hint=" (the same command again resumes)")


def cmd_heldout(args: argparse.Namespace) -> int:
    from agents import heldout

    if args.workers < 1:
        raise ValueError(f"--workers {args.workers}: must be >= 1")
    config = policy_env_options(args, args.policy)
    if not args.policy.startswith("ppo:"):  # the reference policies say who drives (sumo: SUMO)
        from agents.reference import make_policy

        config = config.model_copy(update={"av_driver": make_policy(args.policy).av_driver})
    heldout.tasks(args.scenario, args.policy, "{}", config.safety, args.episodes)  # checks --episodes
    check_output_dir("--out", args.out)
    if args.against is not None and not (args.against / "episodes.csv").is_file():
        raise ValueError(f"--against {args.against}: no episodes.csv there (a ttc-sumo heldout --out)")
    args.out.mkdir(parents=True, exist_ok=True)
    with only_writer("--out", args.out, "ttc-sumo heldout"):
        result = heldout.evaluate(
            args.scenario,
            args.policy,
            config.model_dump_json(),
            config.safety,
            args.out,
            args.episodes,
            args.workers,
            args.against,
            argv=["ttc-sumo", *getattr(args, "argv", [])],
        )
    print((args.out / "summary.md").read_text(), end="")
    print(f"summary: {args.out / 'summary.json'} ({result['provenance']['wall_s']} s)")
    return 0
