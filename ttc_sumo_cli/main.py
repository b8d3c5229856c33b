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
import json
import logging
import re
import sys
from pathlib import Path
from typing import Any, NoReturn

from pydantic import ValidationError

import ttc_sumo
from ttc_sumo.atomic_files import atomic_path
from ttc_sumo.envs.config import EnvConfig
from ttc_sumo.envs.metrics import METRIC_FIELDS
from ttc_sumo.envs.migrations import migrate_env_options
from ttc_sumo.road.network import NetworkError
from ttc_sumo.road.scenario import ScenarioError, format_validation_error, load_scenario
from ttc_sumo.sim.simulation import SimulationError

log = logging.getLogger("ttc_sumo")
#: The defaults of the env options' flags come from EnvConfig.
ENV_DEFAULTS = EnvConfig()


def _table(rows: list[tuple[str, dict[str, float]]]) -> str:
    head = f"{'episode':>8} " + " ".join(f"{f:>13}" for f in METRIC_FIELDS)
    lines = [head, "-" * len(head)]
    for label, m in rows:
        cells = []
        for f in METRIC_FIELDS:
            v = m.get(f, 0)
            cells.append(f"{v:>13.2f}" if isinstance(v, float) and not float(v).is_integer() else f"{v:>13g}")
        lines.append(f"{label:>8} " + " ".join(cells))
    return "\n".join(lines)


#: Config field -> the flag that sets it, so that errors speak in flags.
FLAG_OF = {
    "n_workers": "--workers",
    "worker_backend": "--worker-backend",
    "batch_size": "--batch-size",
    "n_steps": "--n-steps",
    "n_envs": "--n-envs",
    "learning_rate": "--learning-rate",
    "checkpoint_every": "--checkpoint-every",
    "eval_every": "--eval-every",
    "eval_episodes": "--eval-episodes",
    "timesteps": "--timesteps",
    "ttc_threshold": "--ttc-threshold",
    "scs_brake": "--scs-brake",
    "obs": "--obs",
    "safety": "--safety",
    "seed": "--seed",
    "reset": "--reset",
}
# snake_case field names anywhere; one-word ones only where they name the field ("obs: ...")
_SNAKE_FIELD = re.compile(r"\b(?:env\.)?(" + "|".join(f for f in FLAG_OF if "_" in f) + r")\b")
_WORD_FIELD = re.compile(r"(^|; )(?:env\.)?(" + "|".join(f for f in FLAG_OF if "_" not in f) + r")(?=:)")


def speak_cli(message: str) -> str:
    """A config error in the CLI's terms: field names (``env.ttc_threshold``) become flags."""
    message = _SNAKE_FIELD.sub(lambda m: FLAG_OF[m.group(1)], message)
    return _WORD_FIELD.sub(lambda m: m.group(1) + FLAG_OF[m.group(2)], message)


class _DefaultsFormatter(argparse.HelpFormatter):
    """Shows an option's default unless it has none or its help already says it."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if action.default in (None, False, argparse.SUPPRESS) or "default" in text or not action.option_strings:
            return text
        return f"{text} (default: %(default)s)" if text else "default: %(default)s"


class CliParser(argparse.ArgumentParser):
    """argparse, with its errors on one line (``prog: error: ... (see prog --help)``, exit 2)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def env_config(**fields: Any) -> EnvConfig:
    """An :class:`EnvConfig` from flag values; fields given as None keep their defaults."""
    try:
        return EnvConfig.model_validate({k: v for k, v in fields.items() if v is not None})
    except ValidationError as exc:
        raise ValueError(speak_cli(format_validation_error(exc))) from None


def check_output_file(flag: str, path: str | Path | None) -> None:
    """Refuse, before any work, an output file that could not be written: a directory, or
    below an existing file."""
    if path is None:
        return
    p = Path(path)
    if p.is_dir():
        raise ValueError(f"{flag} {path}: is a directory; give a file name")
    for parent in p.parents:
        if parent.exists():
            if not parent.is_dir():
                raise ValueError(f"{flag} {path}: {parent} is a file, not a directory")
            break


def check_output_dir(flag: str, path: str | Path | None) -> None:
    """Refuse, before any work, an output directory that is a file (or below one)."""
    if path is None:
        return
    for p in (Path(path), *Path(path).parents):
        if p.exists():
            if not p.is_dir():
                raise ValueError(f"{flag} {path}: {p} is a file, not a directory")
            break


def _check_outputs(args: argparse.Namespace) -> None:
    check_output_file("--json", getattr(args, "json", None))
    trace = getattr(args, "save_trace", None)
    if args.command == "replay":  # one episode: one file
        check_output_file("--save-trace", trace)
    elif trace is not None and Path(trace).suffix == ".jsonl":
        raise ValueError(
            f"--save-trace {trace}: {args.command} writes one trace per episode (episode_<k>.jsonl) "
            "into a directory; give a directory (replay --save-trace takes a .jsonl file)"
        )
    else:
        check_output_dir("--save-trace", trace)
    if trace is not None and getattr(args, "reset", None) == "fast":
        raise ValueError(
            "--save-trace records episodes that replay --trace re-runs one at a time, which --reset fast "
            "cannot reproduce after the first episode: drop --reset fast"
        )
    check_output_dir("--sumo-output", getattr(args, "sumo_output", None))
    record = getattr(args, "record", None)
    check_output_dir("--record", record)
    if record is not None and Path(record).is_dir() and any(Path(record).glob("frame_*.png")):
        raise ValueError(f"--record {record}: holds the frames of an earlier recording; give a new or empty directory")


def _evaluate(args: argparse.Namespace, scenario: str, policy: str, config: EnvConfig) -> None:
    """Run the episodes, print the table, write the JSON (``ttc-sumo run`` and ``eval``).
    The JSON is rewritten (atomically) after every episode, marked ``"partial": true`` until the
    last one, so a killed run keeps what it finished. Interrupted (Ctrl-C), the finished
    episodes are printed and written (``"interrupted": true``) before the interruption goes on."""
    from agents.evaluate import Evaluation, evaluate, mean_metrics
    from agents.reference import make_policy
    from ttc_sumo.road.scenario import load_scenario as load

    _check_outputs(args)
    sc, pol = load(scenario), make_policy(policy)
    rows: list[tuple[str, dict[str, float]]] = []

    def partial() -> Evaluation:
        done = [m for _, m in rows]
        cfg = config.model_copy(update={"av_driver": pol.av_driver})
        return Evaluation(sc.name, pol.name, cfg, args.seed, done, mean_metrics(done))

    def show(k: int, m: dict[str, float]) -> None:
        rows.append((str(k), m))
        log.debug("episode %d: %s", k, m)
        if args.json and len(rows) < args.episodes:
            write_json_atomically(Path(args.json), partial().as_json() | {"partial": True})

    try:
        ev = evaluate(
            sc,
            pol,
            config,
            args.episodes,
            args.seed,
            gui=args.gui,
            save_trace=args.save_trace,
            sumo_output=args.sumo_output,
            on_episode=show,
        )
    except KeyboardInterrupt:
        if rows:
            _report(args, partial(), interrupted=True)
        raise
    _report(args, ev)


def _report(args: argparse.Namespace, ev, interrupted: bool = False) -> None:
    c = ev.config
    print(f"scenario={ev.scenario} policy={ev.policy} obs={c.obs} {c.describe_safety()} seed={ev.seed}")
    rows = [(str(k), m) for k, m in enumerate(ev.episodes)]
    print(_table([*rows, ("mean", ev.mean)]))
    if args.json:
        out = ev.as_json() | ({"interrupted": True} if interrupted else {})
        write_json_atomically(Path(args.json), out)
        log.info("wrote %s%s", args.json, f" ({len(ev.episodes)} finished episodes)" if interrupted else "")


def write_json_atomically(path: Path, data: dict[str, Any]) -> None:
    """Write ``data`` to ``path`` through a temporary file and a rename (never half a file)."""
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(data, indent=2) + "\n")


def _model_train_config(policy_spec: str):
    """The training config saved with a ``ppo:PATH`` model, if any."""
    if not policy_spec.startswith("ppo:"):
        return None
    from agents.model_files import model_config
    from agents.train import TrainConfig

    saved = model_config(policy_spec[4:])
    return TrainConfig.model_validate(saved["train"]) if saved else None


def _policy_env_config(args: argparse.Namespace, policy_spec: str) -> EnvConfig:
    """The env options for ``--policy``: a ``ppo:`` model's own observation and safety layer
    (else kinematic, no layer), under the flags given (``run`` and ``replay``)."""
    cfg = _model_train_config(policy_spec)
    if cfg is None:
        return _flag_config(args, args.obs or "kinematic")
    return _flag_config(args, args.obs or cfg.obs, default=cfg.env)


def _flag_config(args: argparse.Namespace, obs: str, default: EnvConfig = ENV_DEFAULTS) -> EnvConfig:
    """The env options of ``--safety`` (or its spellings ``--scs``, ``--no-scs``, ``--scs-brake``)
    and ``--ttc-threshold`` on top of ``default`` (eval: the model's; the model's SCS brake
    only comes with its SCS)."""
    spelled = args.scs is not None or args.scs_brake is not None
    if args.scs is False and args.scs_brake:
        raise ValueError("--scs-brake extends the SCS: drop --no-scs (or give --safety scs-brake)")
    if args.safety is not None and spelled:
        raise ValueError("--safety and --scs/--no-scs/--scs-brake choose the same thing: give only one of them")
    threshold = args.ttc_threshold if args.ttc_threshold is not None else default.ttc_threshold
    # not the model's: a run or an evaluation reloads per episode unless told (exact episodes)
    reset = getattr(args, "reset", None) or ENV_DEFAULTS.reset
    if not spelled:
        config = env_config(obs=obs, safety=args.safety or default.safety, ttc_threshold=threshold, reset=reset)
    else:
        scs = default.scs if args.scs is None else args.scs
        brake = (scs and default.scs_brake) if args.scs_brake is None else args.scs_brake
        safety = migrate_env_options({"scs": scs, "scs_brake": brake})["safety"]
        config = env_config(obs=obs, safety=safety, ttc_threshold=threshold, reset=reset)
    if args.ttc_threshold is not None and not config.scs:
        raise ValueError(
            f"--ttc-threshold is the SCS's threshold and does nothing with --safety {config.safety}; "
            "drop it or use --safety scs|scs-brake"
        )
    return config


def cmd_run(args: argparse.Namespace) -> int:
    _evaluate(args, args.scenario, args.policy, _policy_env_config(args, args.policy))
    return 0


def cmd_eval(args: argparse.Namespace) -> int:
    from agents.model_files import resolve_model_path
    from agents.train import TrainConfig

    model = resolve_model_path(args.model)
    # a model without its config.json: TTC observations, no safety layer unless asked
    cfg = _model_train_config(f"ppo:{model}") or TrainConfig(scenario="simple", env=EnvConfig(obs="ttc"))
    config = _flag_config(args, args.obs or cfg.obs, default=cfg.env)
    _evaluate(args, args.scenario or cfg.scenario, f"ppo:{model}", config)
    return 0


def cmd_train(args: argparse.Namespace) -> int:
    from agents.train import DEFAULT_TRAIN_ENV, TrainConfig, train

    check_output_dir("--out", args.out)
    cfg = TrainConfig(
        scenario=args.scenario,
        env=_flag_config(args, args.obs, default=DEFAULT_TRAIN_ENV),
        timesteps=args.timesteps,
        seed=args.seed,
        n_workers=args.workers,
        worker_backend=args.worker_backend,
        eval_every=args.eval_every,
        eval_episodes=args.eval_episodes,
        n_steps=args.n_steps,
        n_envs=args.n_envs,
        batch_size=args.batch_size,
        learning_rate=args.learning_rate,
        checkpoint_every=args.checkpoint_every,
    )
    load_scenario(cfg.scenario)  # fail early on a bad scenario
    final = train(cfg, args.out, resume=args.resume)
    print(f"model: {final}\nmetrics: {args.out / 'metrics.csv'}\ntensorboard --logdir {args.out / 'tb'}")
    return 0


def cmd_experiment(args: argparse.Namespace) -> int:
    from agents.experiment import LocalExecutor, ReportOnly, run_ablation, run_thresholds

    check_output_dir("--runs", args.runs)
    check_output_dir("--results", args.results)
    if args.report_only and args.executor != "local":
        raise ValueError("--report-only trains nothing: drop --executor ray")
    executor = ReportOnly() if args.report_only else _executor(args, LocalExecutor)
    overrides = {"eval_every": args.eval_every, "eval_episodes": args.eval_episodes}
    if args.which == "ablation":
        out = run_ablation(
            args.task,
            args.seeds,
            args.runs,
            args.results,
            executor,
            timesteps=args.timesteps,
            methods=_experiment_methods(args),
            force=args.force,
            **overrides,
        )
    else:
        if args.methods:
            raise ValueError("--methods picks ablation methods; the threshold sweep trains TTC + SCS")
        if args.safety not in (None, "scs"):
            raise ValueError(f"--safety {args.safety}: the threshold sweep is of the SCS threshold (--safety scs)")
        out = run_thresholds(
            args.thresholds,
            args.runs,
            args.results,
            executor,
            task=args.task or "hard",
            seeds=args.seeds,
            timesteps=args.timesteps,
            final_eval_episodes=args.eval_episodes_final,
            force=args.force,
            **overrides,
        )
    for k, v in out.items():
        print(f"{k}: {v}")
    failed = getattr(executor, "failed", [])
    if failed:
        name = f"ablation_{args.task}" if args.which == "ablation" else "thresholds"
        path = args.results / f"{name}_failed.csv"
        from agents.experiment import write_csv

        write_csv([{"run": name, "reason": reason} for name, reason in failed], path)
        runs = ", ".join(n for n, _ in failed)
        print(f"ttc-sumo: {len(failed)} run(s) failed ({runs}), listed in {path}; the same command retries them")
        return 1
    return 0


def _executor(args: argparse.Namespace, local: type):
    """``--executor local|ray`` and its options (the Ray ones refused with the local one)."""
    ray_flags = {
        "--ray-address": args.ray_address,
        "--cpus-per-run": args.cpus_per_run,
        "--max-retries": args.max_retries,
    }
    if args.executor == "local":
        given = [flag for flag, value in ray_flags.items() if value is not None]
        if given:
            verb = "configures" if len(given) == 1 else "configure"
            raise ValueError(f"{', '.join(given)} {verb} the Ray executor: add --executor ray")
        return local(args.parallel)
    import importlib.util

    if importlib.util.find_spec("ray") is None:
        raise ValueError('--executor ray needs Ray: pip install -e ".[ray]"')
    from agents.ray_executor import RayExecutor

    if args.cpus_per_run is not None and args.cpus_per_run <= 0:
        raise ValueError(f"--cpus-per-run must be > 0, got {args.cpus_per_run:g}")
    if args.max_retries is not None and args.max_retries < 0:
        raise ValueError(f"--max-retries must be >= 0, got {args.max_retries}")

    return RayExecutor(
        address=args.ray_address,
        cpus_per_run=1.0 if args.cpus_per_run is None else args.cpus_per_run,
        max_retries=2 if args.max_retries is None else args.max_retries,
    )


def _experiment_methods(args: argparse.Namespace) -> tuple[str, ...]:
    """``--methods`` as given, or the methods with the ``--safety`` layer, or the paper's three."""
    from agents.methods import METHODS, paper_methods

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


def cmd_replay(args: argparse.Namespace) -> int:
    from agents.reference import Policy, TracePolicy, make_policy
    from agents.replay import TraceMismatch, replay_episode
    from ttc_sumo.envs.trace import Trace, read_trace
    from ttc_sumo.road.scenario import Scenario

    _check_outputs(args)
    policy: Policy
    expected: Trace | None
    if args.trace:
        given = [
            flag
            for flag, value in (
                ("--scenario", args.scenario),
                ("--policy", args.policy),
                ("--seed", args.seed),
                ("--obs", args.obs),
                ("--safety", args.safety),
                ("--scs", args.scs),
                ("--scs-brake", args.scs_brake),
                ("--ttc-threshold", args.ttc_threshold),
            )
            if value is not None
        ]
        if given:
            raise ValueError(f"--trace replays the recorded episode as it was: drop {', '.join(given)}")
        if not Path(args.trace).is_file():
            raise ValueError(f"--trace {args.trace}: no such file")
        trace = read_trace(args.trace)
        policy = TracePolicy(trace)
        scenario = Scenario.model_validate(trace.header["scenario"])
        config = trace.config
        seed, expected = trace.header["seed"], trace
    else:
        args.policy = args.policy or "random"
        policy = make_policy(args.policy)
        scenario = load_scenario(args.scenario or "simple")
        config = _policy_env_config(args, args.policy)
        seed, expected = args.seed or 0, None
        if config.safety != "none" and policy.av_driver == "sumo":
            raise ValueError(
                f"--safety {config.safety} wraps a policy's actions; "
                "the 'sumo' policy lets SUMO drive (use --safety none)"
            )
    try:
        res = replay_episode(
            scenario,
            policy,
            seed,
            config,
            gui=args.gui,
            record=args.record,
            save_trace=args.save_trace,
            sumo_output=args.sumo_output,
            expected=expected,
            gui_delay=args.delay,
        )
    except TraceMismatch as exc:
        print(f"ttc-sumo: replay differs from {args.trace}: {exc}", file=sys.stderr)
        return 1
    print(_table([("replay", res.metrics)]))
    if expected is not None:
        print(f"reproduced all {res.decisions} recorded decisions of {args.trace} exactly")
    if res.frames:
        print(f"{len(res.frames)} frames in {args.record}" + (f", animation {res.gif}" if res.gif else ""))
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from ttc_sumo.viz.report import build_report

    check_output_dir("--out", args.out)
    for path in build_report(args.dirs, args.out):
        print(path)
    return 0


def cmd_netgen(args: argparse.Namespace) -> int:
    from ttc_sumo.road.network import build_ramp_net

    check_output_dir("--out", args.out)
    scenario = load_scenario(args.scenario)
    files = build_ramp_net(scenario.network, args.out)
    print(f"wrote {files.net} and {files.sumocfg} (open with: sumo-gui -c {files.sumocfg})")
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    from agents.controller import export_controller
    from agents.model_files import resolve_model_path

    check_output_file("--out", args.out)
    if Path(args.out).exists() and not args.force:
        raise ValueError(f"--out {args.out} exists; pass --force to replace it")
    out = export_controller(resolve_model_path(args.model), args.out)
    print(f"wrote {out} ({out.stat().st_size / 1e3:.0f} kB): ttc-sumo run --policy ppo:{out}")
    return 0


SAFETY_CHOICES = ("none", "scs", "scs-brake", "sumo", "shield")
OBS_CHOICES = ("kinematic", "ttc", "ttc_goal")


def _safety_args(p: argparse.ArgumentParser, default: str) -> None:
    p.add_argument(
        "--safety",
        choices=SAFETY_CHOICES,
        default=None,
        help=f"safety layer: none, the paper's scs, scs-brake (SCS that may brake to a standstill), "
        f"sumo (SUMO's own safety for the AVs) or shield (fail-safe shield); default: {default}",
    )
    p.add_argument(
        "--scs",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="the same as --safety scs (--no-scs: --safety none)",
    )
    p.add_argument(
        "--ttc-threshold",
        type=float,
        default=None,
        help=f"SCS TTC threshold, s (default: {ENV_DEFAULTS.ttc_threshold}; for a ppo model: the model's)",
    )
    p.add_argument(
        "--scs-brake",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="the same as --safety scs-brake (not in the paper)",
    )


def _reset_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--reset",
        choices=("reload", "fast"),
        default=None,
        help="reload: SUMO reloads per episode, every episode reproducible by its seed (default); "
        "fast: SUMO stays loaded (~5x cheaper resets), reproducible as a whole sequence only",
    )


def _output_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--gui", action="store_true", help="watch in sumo-gui (needs a display)")
    p.add_argument("--save-trace", metavar="PATH", help="record every decision (see ttc_sumo.envs.trace)")
    p.add_argument(
        "--sumo-output", metavar="DIR", help="SUMO tripinfo, fcd, collision and ssm (TTC/DRAC/PET) output per episode"
    )


def _episodes_args(p: argparse.ArgumentParser, episodes: int) -> None:
    p.add_argument("--episodes", type=int, default=episodes)
    p.add_argument("--seed", type=_seed, default=0, help="episode k uses seed SEED+k")
    p.add_argument("--json", metavar="OUT", help="also write the metrics as JSON")
    _output_args(p)


def _seed(text: str) -> int:
    """``--seed``: SUMO and numpy take seeds in 0..2**31-1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if not 0 <= value < 2**31 - 1_000_000:
        raise argparse.ArgumentTypeError(f"{value} is out of range: give 0 <= SEED < 2**31 - 10**6")
    return value


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        sumo = version("eclipse-sumo")
    except PackageNotFoundError:
        sumo = "not installed"
    return f"ttc-sumo {ttc_sumo.__version__} (eclipse-sumo {sumo}, Python {sys.version.split()[0]})"


def build_parser() -> argparse.ArgumentParser:
    from agents.executors import EXECUTORS
    from agents.methods import METHODS, paper_methods
    from agents.reference import policy_usage

    p = CliParser(prog="ttc-sumo", description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    p.add_argument("--version", action="version", version=_version())
    sub = p.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", formatter_class=_DefaultsFormatter, help="run a policy and print episode metrics")
    run.add_argument("--scenario", default="simple", help="simple | hard | single | path/to/scenario.yaml")
    run.add_argument("--policy", default="random", help=policy_usage())
    run.add_argument("--obs", choices=OBS_CHOICES, default=None, help="default: the model's, else kinematic")
    _safety_args(run, "a ppo model's, else none")
    _reset_arg(run)
    _episodes_args(run, 5)
    run.set_defaults(func=cmd_run)

    ev = sub.add_parser("eval", formatter_class=_DefaultsFormatter, help="evaluate a trained model")
    ev.add_argument("--model", required=True, help="model zip or training output directory")
    ev.add_argument("--scenario", default=None, help="default: the training scenario")
    ev.add_argument("--obs", choices=OBS_CHOICES, default=None, help="default: the model's")
    _safety_args(ev, "the model's")
    _reset_arg(ev)
    _episodes_args(ev, 50)
    ev.set_defaults(func=cmd_eval)

    tr = sub.add_parser("train", formatter_class=_DefaultsFormatter, help="train the shared PPO policy")
    tr.add_argument("--scenario", default="simple")
    tr.add_argument("--obs", choices=OBS_CHOICES, default="ttc")
    _safety_args(tr, "scs")
    _reset_arg(tr)
    tr.add_argument("--timesteps", type=int, default=300_000, help="rounded up to whole updates (--n-steps x --n-envs)")
    tr.add_argument("--seed", type=_seed, default=0)
    tr.add_argument("--out", type=Path, required=True)
    tr.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    tr.add_argument("--workers", type=int, default=0, help="SUMO worker processes (default 0: in this process)")
    tr.add_argument(
        "--worker-backend",
        choices=("process", "ray"),
        default="process",
        help="ray: the --workers SUMO workers as Ray actors (a running cluster via RAY_ADDRESS, else local)",
    )
    tr.add_argument("--eval-every", type=int, default=15_360, help="timesteps between evaluations")
    tr.add_argument("--eval-episodes", type=int, default=5)
    tr.add_argument("--n-steps", type=int, default=240, help="Table 1 buffer size (per 'environment')")
    tr.add_argument(
        "--n-envs",
        type=int,
        default=32,
        help="Table 1 parallel environments: AV transitions per update = n_steps * n_envs",
    )
    tr.add_argument("--batch-size", type=int, default=64)
    tr.add_argument("--learning-rate", type=float, default=5e-4)
    tr.add_argument("--checkpoint-every", type=int, default=4, help="updates between checkpoints")
    tr.set_defaults(func=cmd_train)

    ex = sub.add_parser("experiment", formatter_class=_DefaultsFormatter, help="the paper's experiments")
    ex.add_argument("which", choices=("ablation", "thresholds"))
    ex.add_argument("--task", default=None, help="simple | hard (ablation: required; thresholds: hard)")
    ex.add_argument("--seeds", type=int, default=None, help="seeds per method/threshold (ablation 10, sweep 1)")
    ex.add_argument(
        "--methods",
        nargs="+",
        default=None,
        metavar="METHOD",
        help=f"ablation methods to train (default: the paper's {' '.join(paper_methods())}; also "
        f"{' '.join(m for m in METHODS if m not in paper_methods())}); the tables show every method that has runs",
    )
    ex.add_argument(
        "--safety", choices=SAFETY_CHOICES, default=None, help="ablation: the methods with this safety layer"
    )
    ex.add_argument("--thresholds", type=float, nargs="+", default=[1, 3, 5, 7, 9])
    ex.add_argument("--timesteps", type=int, default=None, help="default: 3e5 simple, 5e5 hard")
    ex.add_argument("--eval-every", type=int, default=15_360)
    ex.add_argument("--eval-episodes", type=int, default=5, help="episodes per evaluation point")
    ex.add_argument("--eval-episodes-final", type=int, default=50, help="sweep: episodes per controller")
    ex.add_argument("--parallel", type=int, default=2, help="training runs at once (one process each)")
    ex.add_argument(
        "--executor",
        choices=EXECUTORS.names(),
        default="local",
        help="local: a process pool on this machine; ray: one Ray task per run (pip install -e '.[ray]')",
    )
    ex.add_argument(
        "--ray-address",
        default=None,
        help="join this Ray cluster (auto | HOST:PORT); default: a local Ray instance sized to the machine",
    )
    ex.add_argument("--cpus-per-run", type=float, default=None, help="CPUs Ray reserves per run (default 1)")
    ex.add_argument("--max-retries", type=int, default=None, help="Ray restarts of a run whose worker died (default 2)")
    ex.add_argument("--runs", type=Path, default=Path("runs"), help="run directories (resumable)")
    ex.add_argument("--results", type=Path, default=Path("results"), help="CSVs and plots")
    ex.add_argument("--report-only", action="store_true", help="train nothing; rebuild CSVs/plots from the runs")
    ex.add_argument(
        "--force",
        action="store_true",
        help="rebuild a table's rows from fewer runs than it has (default: refused, before training)",
    )
    ex.set_defaults(func=cmd_experiment)

    rp = sub.add_parser("replay", formatter_class=_DefaultsFormatter, help="watch, record or re-run one episode")
    rp.add_argument("--scenario", default=None, help="default: simple (with --trace: the trace's)")
    rp.add_argument("--policy", default=None, help=f"{policy_usage()} (default: random)")
    rp.add_argument("--seed", type=_seed, default=None, help="default: 0 (with --trace: the trace's)")
    rp.add_argument("--obs", choices=OBS_CHOICES, default=None)
    _safety_args(rp, "a ppo model's, else none")
    _output_args(rp)
    rp.add_argument("--record", metavar="DIR", help="save a PNG per decision and replay.gif")
    rp.add_argument("--trace", metavar="FILE", help="re-run a recorded episode and check it step by step")
    rp.add_argument("--delay", type=float, default=100.0, help="sumo-gui delay per step, ms")
    rp.set_defaults(func=cmd_replay)

    rep = sub.add_parser(
        "report", formatter_class=_DefaultsFormatter, help="TTC/conflict plots from --sumo-output directories"
    )
    rep.add_argument("dirs", nargs="+", type=Path, help="one directory per policy (label = its name)")
    rep.add_argument("--out", type=Path, required=True)
    rep.set_defaults(func=cmd_report)

    net = sub.add_parser("netgen", formatter_class=_DefaultsFormatter, help="write a scenario's SUMO network")
    net.add_argument("--scenario", default="simple")
    net.add_argument("--out", required=True, type=Path)
    net.set_defaults(func=cmd_netgen)

    exp = sub.add_parser("export", formatter_class=_DefaultsFormatter, help="write a trained model's controller")
    exp.add_argument("--model", required=True, help="model zip or training output directory")
    exp.add_argument("--out", required=True, type=Path, help="the controller zip to write")
    exp.add_argument("--force", action="store_true", help="replace an existing --out")
    exp.set_defaults(func=cmd_export)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO, format="%(levelname)s %(name)s: %(message)s"
    )
    if getattr(args, "episodes", 1) < 1:
        print("ttc-sumo: error: --episodes must be >= 1", file=sys.stderr)
        return 2
    if args.command == "experiment":
        if args.which == "ablation" and args.task not in ("simple", "hard"):
            print("ttc-sumo: error: experiment ablation needs --task simple|hard", file=sys.stderr)
            return 2
        if args.seeds is None:
            args.seeds = 10 if args.which == "ablation" else 1
    try:
        return args.func(args)
    except ValidationError as exc:
        print(f"ttc-sumo: error: {speak_cli(format_validation_error(exc))}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        hint = {
            "train": " (the same command with --resume continues from the checkpoint)",
            "experiment": " (the same command again resumes: finished runs are skipped, interrupted ones resume)",
        }.get(args.command, "")
        print(f"ttc-sumo: interrupted{hint}", file=sys.stderr)
        return 130
    except (ScenarioError, SimulationError, NetworkError, ValueError, OSError) as exc:
        print(f"ttc-sumo: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
