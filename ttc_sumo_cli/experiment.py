"""``ttc-sumo experiment``: the paper's ablation and threshold sweep, on an executor of
:data:`~agents.executors.EXECUTORS`, methods from :data:`~agents.methods.METHODS`."""

from __future__ import annotations

import argparse
import importlib.util
import logging
from datetime import datetime, timezone
from pathlib import Path
from typing import TYPE_CHECKING, Any

from agents.executors import EXECUTORS, make_executor
from agents.methods import METHODS, paper_methods
from agents.train_config import TrainConfig
from ttc_sumo.safety import SAFETY_LAYERS
from ttc_sumo_cli.common import add_command, check_output_dir
from ttc_sumo_cli.flags import FieldFlags

log = logging.getLogger(__name__)

if TYPE_CHECKING:
    from agents.experiment import Executor

TASKS = ("simple", "hard")
#: The Ray executor's options: refused with any other executor.
RAY_FLAGS = {"ray_address": "--ray-address", "cpus_per_run": "--cpus-per-run", "max_retries": "--max-retries"}


def register(sub: argparse._SubParsersAction) -> None:
    from agents.experiment import TASK_TIMESTEPS

    ex = add_command(sub, "experiment", "the paper's experiments")
    flags = FieldFlags(ex)
    ex.add_argument("which", choices=("ablation", "thresholds"))
    ex.add_argument("--task", default=None, help="simple | hard (ablation: required; thresholds: hard)")
    ex.add_argument("--seeds", type=int, default=None, help="seeds per method/threshold (ablation 10, sweep 1)")
    ex.add_argument(
        "--first-seed",
        type=int,
        default=0,
        help="train seeds FIRST_SEED..FIRST_SEED+SEEDS-1 (to spread a study over machines or sessions)",
    )
    ex.add_argument("--methods", nargs="+", default=None, metavar="METHOD", help=_methods_help())
    ex.add_argument(
        "--safety", choices=SAFETY_LAYERS.names(), default=None, help="ablation: the methods with this safety layer"
    )
    ex.add_argument("--thresholds", type=float, nargs="+", default=[1, 3, 5, 7, 9])
    per_task = ", ".join(f"{steps:g} {task}" for task, steps in TASK_TIMESTEPS.items())
    flags.add(TrainConfig, "timesteps", default=None, default_text=per_task)
    flags.add(TrainConfig, "eval_every")
    flags.add(TrainConfig, "eval_episodes")
    ex.add_argument("--eval-episodes-final", type=int, default=50, help="sweep: episodes per controller")
    ex.add_argument("--parallel", type=int, default=2, help="training runs at once (one process each)")
    _executor_args(ex)
    ex.add_argument("--runs", type=Path, default=Path("runs"), help="run directories (resumable)")
    ex.add_argument(
        "--results",
        type=Path,
        default=None,
        help="CSVs and plots (default: a fresh experiments/<experiment>_<task>_<UTC time>/; "
        "--results results rebuilds the committed tables)",
    )
    ex.add_argument("--report-only", action="store_true", help="train nothing; rebuild CSVs/plots from the runs")
    ex.add_argument(
        "--force",
        action="store_true",
        help="rebuild a table's rows from fewer runs than it has (default: refused, before training)",
    )
    hint = " (the same command again resumes: finished runs are skipped, interrupted ones resume)"
    ex.set_defaults(func=cmd_experiment, flags=flags, interrupt_hint=hint)


def _methods_help() -> str:
    others = " ".join(m for m in METHODS if m not in paper_methods())
    return (
        f"ablation methods to train (default: the paper's {' '.join(paper_methods())}; also {others}); "
        "the tables show every method that has runs"
    )


def _executor_args(ex: argparse.ArgumentParser) -> None:
    executors = "; ".join(f"{name}: {entry.description}" for name, entry in EXECUTORS.items())
    ex.add_argument("--executor", choices=EXECUTORS.names(), default="local", help=executors)
    ex.add_argument(
        "--ray-address",
        default=None,
        help="join this Ray cluster (auto | HOST:PORT); default: a local Ray instance sized to the machine",
    )
    ex.add_argument("--cpus-per-run", type=float, default=None, help="CPUs Ray reserves per run (default 1)")
    ex.add_argument("--max-retries", type=int, default=None, help="Ray restarts of a run whose worker died (default 2)")


def cmd_experiment(args: argparse.Namespace) -> int:
    _check_args(args)
    executor = _executor(args)
    out = _ablation(args, executor) if args.which == "ablation" else _thresholds(args, executor)
    for k, v in out.items():
        print(f"{k}: {v}")
    return _report_failures(args, executor)


def _check_args(args: argparse.Namespace) -> None:
    """Refuse what cannot work, before any training; fill the seeds' default."""
    if args.which == "ablation" and args.task not in TASKS:
        raise ValueError(f"experiment ablation needs --task {'|'.join(TASKS)}")
    _check_seeds(args)
    check_output_dir("--runs", args.runs)
    if args.results is None:
        args.results = _fresh_results(args)
    check_output_dir("--results", args.results)
    if args.which == "thresholds" and args.methods:
        raise ValueError("--methods picks ablation methods; the threshold sweep trains TTC + SCS")
    if args.which == "thresholds" and args.safety not in (None, "scs"):
        raise ValueError(f"--safety {args.safety}: the threshold sweep is of the SCS threshold (--safety scs)")


def _check_seeds(args: argparse.Namespace) -> None:
    """Fill ``--seeds``' default (ablation 10, sweep 1); refuse no seeds or a negative first one."""
    if args.seeds is None:
        args.seeds = 10 if args.which == "ablation" else 1
    if args.seeds < 1:
        raise ValueError(f"--seeds {args.seeds}: train at least one seed")
    if args.first_seed < 0:
        raise ValueError(f"--first-seed {args.first_seed}: run seeds are >= 0")


def _fresh_results(args: argparse.Namespace) -> Path:
    """``--results``' default: a fresh directory, so a smoke run never meets the committed tables."""
    stamp = datetime.now(timezone.utc).strftime("%Y%m%d-%H%M%S")
    out = Path("experiments") / f"{args.which}_{args.task or 'hard'}_{stamp}"
    log.info("tables and plots go to %s (--results DIR to choose)", out)
    return out


def _executor(args: argparse.Namespace) -> Executor:
    """The ``--executor`` (built by :func:`agents.executors.make_executor`) with its options;
    the Ray ones are refused with any other executor."""
    from agents.experiment import ReportOnly

    if args.report_only:
        if args.executor != "local":
            raise ValueError(f"--report-only trains nothing: drop --executor {args.executor}")
        return ReportOnly()
    if args.executor == "ray":
        return make_executor("ray", **_ray_options(args))
    given = [flag for dest, flag in RAY_FLAGS.items() if getattr(args, dest) is not None]
    if given:
        verb = "configures" if len(given) == 1 else "configure"
        raise ValueError(f"{', '.join(given)} {verb} the Ray executor: add --executor ray")
    if args.executor == "local":
        return make_executor("local", max_workers=args.parallel)
    return make_executor(args.executor)


def _ray_options(args: argparse.Namespace) -> dict[str, Any]:
    if importlib.util.find_spec("ray") is None:
        raise ValueError('--executor ray needs Ray: pip install -e ".[ray]"')
    if args.cpus_per_run is not None and args.cpus_per_run <= 0:
        raise ValueError(f"--cpus-per-run must be > 0, got {args.cpus_per_run:g}")
    if args.max_retries is not None and args.max_retries < 0:
        raise ValueError(f"--max-retries must be >= 0, got {args.max_retries}")
    given = {dest: getattr(args, dest) for dest in RAY_FLAGS}
    return {dest: value for dest, value in given.items() if value is not None}


def experiment_methods(args: argparse.Namespace) -> tuple[str, ...]:
    """``--methods`` as given, or the methods with the ``--safety`` layer, or the paper's."""
    if args.methods and args.safety:
        raise ValueError("give --methods or --safety, not both")
    if args.safety:
        picked = tuple(name for name, method in METHODS.items() if method.env.safety == args.safety)
        if not picked:
            raise ValueError(
                f"--safety {args.safety}: no ablation method uses it; choose from --methods {' '.join(METHODS)}"
            )
        return picked
    return tuple(args.methods) if args.methods else paper_methods()


def _overrides(args: argparse.Namespace) -> dict[str, Any]:
    """The training options given (``--timesteps``, ``--eval-every``, ``--eval-episodes``)."""
    return args.flags.values(args, TrainConfig)


def _ablation(args: argparse.Namespace, executor: Executor) -> dict[str, Path]:
    from agents.experiment import run_ablation

    methods = experiment_methods(args)
    return run_ablation(
        args.task,
        args.seeds,
        args.runs,
        args.results,
        executor,
        methods=methods,
        force=args.force,
        first_seed=args.first_seed,
        **_overrides(args),
    )


def _thresholds(args: argparse.Namespace, executor: Executor) -> dict[str, Path]:
    from agents.experiment import run_thresholds

    return run_thresholds(
        args.thresholds,
        args.runs,
        args.results,
        executor,
        seeds=args.seeds,
        first_seed=args.first_seed,
        final_eval_episodes=args.eval_episodes_final,
        force=args.force,
        **({"task": args.task} if args.task else {}),
        **_overrides(args),
    )


def _report_failures(args: argparse.Namespace, executor: Executor) -> int:
    """List the failed runs (if any) in ``<results>/<experiment>_failed.csv``: exit 1."""
    failed = getattr(executor, "failed", [])
    if not failed:
        return 0
    from agents.experiment import write_csv

    name = f"ablation_{args.task}" if args.which == "ablation" else "thresholds"
    path = args.results / f"{name}_failed.csv"
    write_csv([{"run": run, "reason": reason} for run, reason in failed], path)
    runs = ", ".join(run for run, _ in failed)
    print(f"ttc-sumo: {len(failed)} run(s) failed ({runs}), listed in {path}; the same command retries them")
    return 1
