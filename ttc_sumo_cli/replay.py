"""``ttc-sumo replay``: watch, record or re-run one episode (a policy's, or a recorded trace's)."""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from agents.reference import policy_usage
from ttc_sumo.envs.config import EnvConfig
from ttc_sumo_cli.common import add_command, check_outputs, metrics_table, seed
from ttc_sumo_cli.flags import FieldFlags
from ttc_sumo_cli.options import add_env_flags, check_policy_drives, policy_env_options
from ttc_sumo_cli.run import add_output_args

if TYPE_CHECKING:
    from agents.reference import Policy
    from ttc_sumo.envs.trace import Trace
    from ttc_sumo.road.scenario import Scenario


@dataclass
class Episode:
    """What to replay: a scenario, a policy, a seed and options (``expected``: the trace to match)."""

    scenario: Scenario
    policy: Policy
    seed: int
    config: EnvConfig
    expected: Trace | None = None


def register(sub: argparse._SubParsersAction) -> None:
    rp = add_command(sub, "replay", "watch, record or re-run one episode")
    flags = FieldFlags(rp)
    rp.add_argument("--scenario", default=None, help="default: simple (with --trace: the trace's)")
    rp.add_argument("--policy", default=None, help=f"{policy_usage()} (default: random)")
    rp.add_argument("--seed", type=seed, default=None, help="default: 0 (with --trace: the trace's)")
    add_env_flags(flags, model_default="a ppo model's, else {}", reset=False)
    add_output_args(rp)
    rp.add_argument("--record", metavar="DIR", help="save a PNG per decision and replay.gif")
    rp.add_argument("--trace", metavar="FILE", help="re-run a recorded episode and check it step by step")
    rp.add_argument("--delay", type=float, default=100.0, help="sumo-gui delay per step, ms")
    rp.set_defaults(func=cmd_replay, flags=flags)


def cmd_replay(args: argparse.Namespace) -> int:
    from agents.replay import TraceMismatch, replay_episode

    check_outputs(args, one_episode=True)
    episode = _recorded(args) if args.trace else _new(args)
    try:
        res = replay_episode(
            episode.scenario,
            episode.policy,
            episode.seed,
            episode.config,
            gui=args.gui,
            record=args.record,
            save_trace=args.save_trace,
            sumo_output=args.sumo_output,
            expected=episode.expected,
            gui_delay=args.delay,
        )
    except TraceMismatch as exc:
        print(f"ttc-sumo: replay differs from {args.trace}: {exc}", file=sys.stderr)
        return 1
    print(metrics_table([("replay", res.metrics)]))
    for v in res.violations:  # the shield's monitor: a violation is a bug to be found
        behind = v["leader"] or "-"
        print(f"invariant violation at {v['time']} s: {v['av']} gap {v['gap']} m behind {behind} ({v['cause']})")
    if episode.expected is not None:
        print(f"reproduced all {res.decisions} recorded decisions of {args.trace} exactly")
    if res.frames:
        print(f"{len(res.frames)} frames in {args.record}" + (f", animation {res.gif}" if res.gif else ""))
    return 0


def _recorded(args: argparse.Namespace) -> Episode:
    """The episode of ``--trace``, as it was recorded (no flag may change it)."""
    from agents.reference import TracePolicy
    from ttc_sumo.envs.trace import read_trace
    from ttc_sumo.road.scenario import Scenario

    chosen = [flag for flag, value in (("--scenario", args.scenario), ("--policy", args.policy)) if value is not None]
    chosen += ["--seed"] if args.seed is not None else []
    chosen += [args.flags.flag_of(name) for name in args.flags.values(args, EnvConfig)]
    if chosen:
        raise ValueError(f"--trace replays the recorded episode as it was: drop {', '.join(chosen)}")
    if not Path(args.trace).is_file():
        raise ValueError(f"--trace {args.trace}: no such file")
    trace = read_trace(args.trace)
    scenario = Scenario.model_validate(trace.header["scenario"])
    return Episode(scenario, TracePolicy(trace), trace.header["seed"], trace.config, expected=trace)


def _new(args: argparse.Namespace) -> Episode:
    """The episode of ``--scenario``, ``--policy``, ``--seed`` and the env options."""
    from agents.reference import make_policy
    from ttc_sumo.road.scenario import load_scenario

    spec = args.policy or "random"
    policy = make_policy(spec)
    scenario = load_scenario(args.scenario or "simple")
    config = policy_env_options(args, spec)
    check_policy_drives(config, policy)
    return Episode(scenario, policy, args.seed or 0, config)
