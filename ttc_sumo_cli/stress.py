"""``ttc-sumo stress``: the stress suite of :mod:`agents.stress` (variants x safety layers x policies)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from agents.provenance import write_provenance
from ttc_sumo.safety import SAFETY_LAYERS
from ttc_sumo_cli.common import add_command, check_output_dir, only_writer


def register(sub: argparse._SubParsersAction) -> None:
    st = add_command(sub, "stress", "the stress suite: scenario variants under every safety layer")
    st.add_argument("--variants", nargs="+", metavar="PATTERN", help="shell patterns of variant names (default: all)")
    st.add_argument("--layers", nargs="+", choices=SAFETY_LAYERS.names(), default=["none", "scs", "sumo", "shield"])
    st.add_argument(
        "--policies", nargs="+", default=["random", "idle"], metavar="POLICY", help="idle | random | ppo:PATH"
    )
    st.add_argument("--episodes", type=int, default=50, help="episodes per variant, layer and policy")
    st.add_argument("--seed", type=int, default=7_000_000, help="episode k uses seed SEED+k")
    st.add_argument("--workers", type=int, default=2, help="worker processes (one SUMO each)")
    st.add_argument("--out", type=Path, default=None, help="episodes.csv, summary.csv/.md, curves.png (resumable)")
    st.add_argument("--list", action="store_true", help="print the variants and exit")
    st.set_defaults(func=cmd_stress, interrupt_hint=" (the same command again resumes: finished tasks are kept)")


def cmd_stress(args: argparse.Namespace) -> int:
    from agents import stress

    try:
        vs = stress.select(stress.variants(), args.variants)
    except ValueError as exc:
        raise ValueError(f"--variants: {exc}") from None
    if args.list:
        for v in vs:
            print(v.name)
        return 0
    if args.out is None:
        raise ValueError("--out DIR is needed (or --list)")
    for flag, value in (("--episodes", args.episodes), ("--workers", args.workers)):
        if value < 1:
            raise ValueError(f"{flag} {value}: must be >= 1")
    check_output_dir("--out", args.out)
    args.out.mkdir(parents=True, exist_ok=True)
    todo = stress.tasks(vs, args.layers, args.policies, args.episodes, args.seed)
    started = time.time()
    with only_writer("--out", args.out, "ttc-sumo stress"):
        rows = stress.run_suite(todo, args.out / "episodes.csv", workers=args.workers, progress=True)
        try:
            outputs = stress.write_outputs(rows, vs, args.out)
        except ValueError as exc:  # the episodes are written; only the tables are not
            raise ValueError(f"--out {args.out}: {exc}") from None
        outputs["provenance"] = write_provenance(args.out, started, ["ttc-sumo", *getattr(args, "argv", [])])
    for name, path in outputs.items():
        print(f"{name}: {path}")
    return 0
