"""The ``ttc-sumo`` command line.

run         run a policy (idle, random, sumo, ppo:PATH) and print per-episode metrics
eval        evaluate a trained model (defaults from its training config)
train       train the shared PPO policy of the AVs
experiment  the paper's experiments (ablation, threshold sweep)
replay      watch, record or re-run one episode
report      TTC/conflict plots from SUMO outputs
netgen      write a scenario's network (plain XML, .net.xml, .sumocfg)
export      write a trained model's controller (actor only, small, loads without unpickling)
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from collections.abc import Iterator, Sequence

from pydantic import ValidationError

from ttc_sumo.registry import import_plugin
from ttc_sumo.road.network import NetworkError
from ttc_sumo.road.scenario import ScenarioError
from ttc_sumo.sim.errors import SimulationError
from ttc_sumo.version import __version__
from ttc_sumo_cli import experiment, heldout, replay, run, stress, tools, train
from ttc_sumo_cli.common import PROG, CliParser, fail
from ttc_sumo_cli.flags import speak

#: The command modules, in the order of ``--help``; each adds its subcommands (``register``).
COMMANDS = (run, heldout, train, experiment, stress, replay, tools)
#: What a command fails with that the user can fix: one line, exit 2.
USER_ERRORS = (ScenarioError, SimulationError, NetworkError, ValueError, OSError)


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        sumo = version("eclipse-sumo")
    except PackageNotFoundError:
        sumo = "not installed"
    return f"{PROG} {__version__} (eclipse-sumo {sumo}, Python {sys.version.split()[0]})"


def build_parser() -> CliParser:
    """The parser of every command (import the ``--plugin`` modules first: their names are choices)."""
    p = CliParser(prog=PROG, description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    p.add_argument("--version", action="version", version=_version())
    p.add_argument(
        "--plugin",
        action="append",
        default=[],
        metavar="MODULE",
        help="import MODULE first, before the command (repeatable): the observations, safety layers,\n"
        "policies, methods and executors it registers become choices",
    )
    sub = p.add_subparsers(dest="command", required=True)
    for module in COMMANDS:
        module.register(sub)
    return p


def plugins(argv: Sequence[str]) -> Iterator[str]:
    """The ``--plugin MODULE`` (or ``--plugin=MODULE``) options before the subcommand."""
    args = iter(argv)
    for arg in args:
        if arg == "--plugin":
            yield next(args, "")
        elif arg.startswith("--plugin="):
            yield arg.partition("=")[2]
        elif not arg.startswith("-"):
            return  # the subcommand: its options are its own


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        for module in plugins(argv):
            import_plugin(module)
    except ValueError as exc:
        return fail(exc)
    args = build_parser().parse_args(argv)
    args.argv = argv  # the command as typed, for the provenance of what it writes
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO, format="%(levelname)s %(name)s: %(message)s"
    )
    return dispatch(args)


def dispatch(args: argparse.Namespace) -> int:
    """Run the command; the one handler of what it raises (a user's error: one line, exit 2)."""
    try:
        return int(args.func(args))
    except ValidationError as exc:
        flags = getattr(args, "flags", None)
        return fail(flags.speak(exc) if flags is not None else speak(exc))
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted{getattr(args, 'interrupt_hint', '')}", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader left (`ttc-sumo stress --list | head`): not an error of ours
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error at exit
        return 0
    except USER_ERRORS as exc:
        return fail(exc)


if __name__ == "__main__":
    sys.exit(main())
