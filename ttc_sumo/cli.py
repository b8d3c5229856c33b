"""The ``ttc-sumo`` command line.

``ttc-sumo run``     run a policy on a scenario and print per-episode metrics.
``ttc-sumo netgen``  write a scenario's network (plain XML, .net.xml, .sumocfg).
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

from ttc_sumo.network import NetworkError
from ttc_sumo.scenario import ScenarioError, load_scenario
from ttc_sumo.simulation import SimulationError

log = logging.getLogger("ttc_sumo")
TABLE_FIELDS = ("arrivals", "collisions", "missed", "timeouts", "mean_speed", "interventions", "steps", "sim_time")


def _table(rows: list[tuple[str, dict[str, float]]]) -> str:
    head = f"{'episode':>8} " + " ".join(f"{f:>13}" for f in TABLE_FIELDS)
    lines = [head, "-" * len(head)]
    for label, m in rows:
        cells = []
        for f in TABLE_FIELDS:
            v = m.get(f, 0)
            cells.append(f"{v:>13.2f}" if isinstance(v, float) and not float(v).is_integer() else f"{v:>13g}")
        lines.append(f"{label:>8} " + " ".join(cells))
    return "\n".join(lines)


def cmd_run(args: argparse.Namespace) -> int:
    from agents.evaluate import mean_metrics, run_episodes
    from agents.reference import make_policy
    from ttc_sumo.env import RampMergeEnv

    scenario = load_scenario(args.scenario)
    policy = make_policy(args.policy)
    if args.scs and policy.av_driver == "sumo":
        raise ValueError("--scs wraps a policy's actions; the 'sumo' policy lets SUMO drive (use --no-scs)")
    env = RampMergeEnv(
        scenario, obs=args.obs, av_driver=policy.av_driver, gui=args.gui, scs=args.scs,
        ttc_threshold=args.ttc_threshold,
    )
    try:
        rows: list[tuple[str, dict[str, float]]] = []

        def show(k: int, m: dict[str, float]) -> None:
            rows.append((str(k), m))
            log.info("episode %d: %s", k, {f: m[f] for f in ("arrivals", "collisions", "missed")})

        episodes = run_episodes(env, policy, args.episodes, args.seed, on_episode=show)
    finally:
        env.close()
    mean = mean_metrics(episodes)
    scs = f"scs(threshold={args.ttc_threshold})" if args.scs else "no-scs"
    print(f"scenario={scenario.name} policy={policy.name} obs={args.obs} {scs} seed={args.seed}")
    print(_table([*rows, ("mean", mean)]))
    if args.json:
        out = {
            "scenario": scenario.name,
            "policy": policy.name,
            "obs": args.obs,
            "scs": args.scs,
            "ttc_threshold": args.ttc_threshold,
            "seed": args.seed,
            "episodes": episodes,
            "mean": mean,
        }
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(out, indent=2) + "\n")
        log.info("wrote %s", args.json)
    return 0


def cmd_netgen(args: argparse.Namespace) -> int:
    from ttc_sumo.network import build_ramp_net

    scenario = load_scenario(args.scenario)
    files = build_ramp_net(scenario.network, args.out)
    print(f"wrote {files.net} and {files.sumocfg} (open with: sumo-gui -c {files.sumocfg})")
    return 0


def _safety_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--scs", action=argparse.BooleanOptionalAction, default=False, help="safety check system (default: off)"
    )
    p.add_argument("--ttc-threshold", type=float, default=3.0, help="SCS TTC threshold, s (default 3)")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="ttc-sumo", description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    sub = p.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="run a policy and print episode metrics")
    run.add_argument("--scenario", default="simple", help="simple | hard | single | path/to/scenario.yaml")
    run.add_argument("--policy", default="random", help="idle | random | sumo")
    run.add_argument("--episodes", type=int, default=5)
    run.add_argument("--seed", type=int, default=0, help="episode k uses seed SEED+k")
    run.add_argument("--obs", choices=("kinematic", "ttc"), default="kinematic")
    _safety_args(run)
    run.add_argument("--gui", action="store_true", help="watch in sumo-gui (needs a display)")
    run.add_argument("--json", metavar="OUT", help="also write the metrics as JSON")
    run.set_defaults(func=cmd_run)

    net = sub.add_parser("netgen", help="write a scenario's SUMO network")
    net.add_argument("--scenario", default="simple")
    net.add_argument("--out", required=True, type=Path)
    net.set_defaults(func=cmd_netgen)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO, format="%(levelname)s %(name)s: %(message)s"
    )
    if getattr(args, "episodes", 1) < 1:
        print("ttc-sumo: error: --episodes must be >= 1", file=sys.stderr)
        return 2
    try:
        return args.func(args)
    except (ScenarioError, SimulationError, NetworkError, ValueError) as exc:
        print(f"ttc-sumo: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
