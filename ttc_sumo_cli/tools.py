"""``ttc-sumo report`` (plots from SUMO outputs), ``netgen`` (a scenario's network) and
``export`` (a trained model's controller): no SUMO simulation, so no libsumo."""

from __future__ import annotations

import argparse
from pathlib import Path

from ttc_sumo_cli.common import add_command, check_output_dir, check_output_file


def register(sub: argparse._SubParsersAction) -> None:
    rep = add_command(sub, "report", "TTC/conflict plots from --sumo-output directories")
    rep.add_argument("dirs", nargs="+", type=Path, help="one directory per policy (label = its name)")
    rep.add_argument("--out", type=Path, required=True)
    rep.set_defaults(func=cmd_report)

    net = add_command(sub, "netgen", "write a scenario's SUMO network")
    net.add_argument("--scenario", default="simple")
    net.add_argument("--out", required=True, type=Path)
    net.set_defaults(func=cmd_netgen)

    exp = add_command(sub, "export", "write a trained model's controller")
    exp.add_argument("--model", required=True, help="model zip or training output directory")
    exp.add_argument("--out", required=True, type=Path, help="the controller zip to write")
    exp.add_argument("--force", action="store_true", help="replace an existing --out")
    exp.set_defaults(func=cmd_export)


def cmd_report(args: argparse.Namespace) -> int:
    from ttc_sumo.viz.report import build_report

    check_output_dir("--out", args.out)
    for path in build_report(args.dirs, args.out):
        print(path)
    return 0


def cmd_netgen(args: argparse.Namespace) -> int:
    from ttc_sumo.road.network import build_ramp_net
    from ttc_sumo.road.scenario import load_scenario

    check_output_dir("--out", args.out)
    scenario = load_scenario(args.scenario)
    files = build_ramp_net(scenario.network, args.out)
    print(f"wrote {files.net} and {files.sumocfg} (open with: sumo-gui -c {files.sumocfg})")
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    from agents.model_files import resolve_model_path

    check_output_file("--out", args.out)
    if Path(args.out).exists() and not args.force:
        raise ValueError(f"--out {args.out} exists; pass --force to replace it")
    model = resolve_model_path(args.model)
    from agents.controller import export_controller  # torch: once there is a model to export

    out = export_controller(model, args.out)
    print(f"wrote {out} ({out.stat().st_size / 1e3:.0f} kB): ttc-sumo run --policy ppo:{out}")
    return 0
