"""``ttc-sumo run`` (a policy's episodes) and ``ttc-sumo eval`` (a trained model's, with its own options)."""

from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path
from typing import TYPE_CHECKING

from agents.provenance import provenance
from agents.reference import policy_usage
from ttc_sumo.envs.config import EnvConfig
from ttc_sumo_cli.common import add_command, check_outputs, metrics_table, seed, write_json_atomically
from ttc_sumo_cli.flags import FieldFlags
from ttc_sumo_cli.options import add_env_flags, env_options, model_train_config, policy_env_options

if TYPE_CHECKING:
    from agents.evaluate import Evaluation

log = logging.getLogger("ttc_sumo")
SCENARIO_HELP = "simple | hard | single | path/to/scenario.yaml"


def register(sub: argparse._SubParsersAction) -> None:
    run = add_command(sub, "run", "run a policy and print episode metrics")
    flags = FieldFlags(run)
    run.add_argument("--scenario", default="simple", help=SCENARIO_HELP)
    run.add_argument("--policy", default="random", help=policy_usage())
    add_env_flags(flags, model_default="a ppo model's, else {}")
    add_episode_args(run, 5)
    run.set_defaults(func=cmd_run, flags=flags)

    ev = add_command(sub, "eval", "evaluate a trained model")
    flags = FieldFlags(ev)
    ev.add_argument("--model", required=True, help="model zip or training output directory")
    ev.add_argument("--scenario", default=None, help="default: the training scenario")
    add_env_flags(flags, model_default="the model's")
    add_episode_args(ev, 50)
    ev.set_defaults(func=cmd_eval, flags=flags)


def add_output_args(p: argparse.ArgumentParser) -> None:
    """``--gui``, ``--save-trace``, ``--sumo-output`` (``run``, ``eval``, ``replay``)."""
    p.add_argument("--gui", action="store_true", help="watch in sumo-gui (needs a display)")
    p.add_argument("--save-trace", metavar="PATH", help="record every decision (see ttc_sumo.envs.trace)")
    p.add_argument(
        "--sumo-output", metavar="DIR", help="SUMO tripinfo, fcd, collision and ssm (TTC/DRAC/PET) output per episode"
    )


def add_episode_args(p: argparse.ArgumentParser, episodes: int) -> None:
    p.add_argument("--episodes", type=int, default=episodes)
    p.add_argument("--seed", type=seed, default=0, help="episode k uses seed SEED+k")
    p.add_argument("--json", metavar="OUT", help="also write the metrics as JSON")
    add_output_args(p)


def cmd_run(args: argparse.Namespace) -> int:
    _check_episodes(args)
    evaluate_episodes(args, args.scenario, args.policy, policy_env_options(args, args.policy))
    return 0


def cmd_eval(args: argparse.Namespace) -> int:
    from agents.model_files import resolve_model_path
    from agents.train_config import TrainConfig

    _check_episodes(args)
    model = resolve_model_path(args.model)
    # a model without its config.json: TTC observations, no safety layer unless asked
    cfg = model_train_config(f"ppo:{model}") or TrainConfig(scenario="simple", env=EnvConfig(obs="ttc"))
    evaluate_episodes(args, args.scenario or cfg.scenario, f"ppo:{model}", env_options(args, cfg.env))
    return 0


def _check_episodes(args: argparse.Namespace) -> None:
    if args.episodes < 1:
        raise ValueError("--episodes must be >= 1")


def evaluate_episodes(args: argparse.Namespace, scenario: str, policy: str, config: EnvConfig) -> None:
    """Run the episodes, print the table, write the JSON (``ttc-sumo run`` and ``eval``).
    The JSON is rewritten (atomically) after every episode, marked ``"partial": true`` until the
    last one, so a killed run keeps what it finished. Interrupted (Ctrl-C), the finished
    episodes are printed and written (``"interrupted": true``) before the interruption goes on."""
    from agents.evaluate import Evaluation, evaluate, mean_metrics
    from agents.reference import make_policy
    from ttc_sumo.road.scenario import load_scenario

    check_outputs(args)
    started = time.time()
    sc, pol = load_scenario(scenario), make_policy(policy)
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
            _report(args, partial(), interrupted=True, started=started)
        raise
    _report(args, ev, started=started)


def _report(args: argparse.Namespace, ev: Evaluation, interrupted: bool = False, started: float | None = None) -> None:
    c = ev.config
    speeds = f" target-speeds={'/'.join(f'{v:g}' for v in c.target_speeds)}" if c.target_speeds else ""
    print(f"scenario={ev.scenario} policy={ev.policy} obs={c.obs} {c.describe_safety()}{speeds} seed={ev.seed}")
    rows = [(str(k), m) for k, m in enumerate(ev.episodes)]
    print(metrics_table([*rows, ("mean", ev.mean)]))
    if args.json:
        out = ev.as_json() | ({"interrupted": True} if interrupted else {})
        if started is not None:
            out["provenance"] = provenance(started, ["ttc-sumo", *getattr(args, "argv", [])])
        write_json_atomically(Path(args.json), out)
        log.info("wrote %s%s", args.json, f" ({len(ev.episodes)} finished episodes)" if interrupted else "")
