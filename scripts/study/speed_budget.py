"""Where the shield's speed goes, premise by premise (issue 21): the exit rule of ``exit_rule.py``
(targets 10-33.33 m/s) on the held-out suite's first episodes under ``shield-yield``, then with
each of the shield's costliest premises relaxed, then under SUMO's own safety.

    python scripts/study/speed_budget.py --scenario simple --episodes 40 --out results/study/speed_budget/simple.json

Cases (same episodes): ``shield-yield``; then the two parts of ``shield-seek``, which relax no
premise (SUMO's lane-change order counted: ``shield-yield-ordered``; the gap-seeking replacement
alone: ``shield-seek-unordered``; both: ``shield-seek``); background cars that cannot brake beyond their
``decel`` (their ``emergencyDecel`` set to it, so the worst-case leader brakes at 4.5, not 9 m/s^2:
the guarantee's costliest premise removed by changing the world, not the shield); a SUMO-driven
new follower's secure gap without its ``tau`` term (``shield-yield-tau0`` of
``follower_headway.py``); both; SUMO's safety (``--safety sumo``). A probe, not a method: the
relaxed cases are other worlds or a weaker check. Writes ``--out`` (JSON) after each case, with
provenance; an existing file is kept unless ``--force``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import follower_headway
from exit_rule import measure

from agents.provenance import check_result_file, provenance
from agents.stress import Variant
from ttc_sumo.atomic_files import atomic_path
from ttc_sumo.road.scenario import load_scenario
from ttc_sumo.safety.base import SAFETY_LAYERS
from ttc_sumo.safety.shield import _shield_layer

SPEEDS = (10.0, 15.0, 20.0, 25.0, 30.0, 33.33)
#: probe layers: each half of shield-seek (not in the package's registry; nothing trains with them)
PARTS: dict[str, dict[str, Any]] = {
    "shield-yield-ordered": {"replacement": "yield", "lane_change_order": True},
    "shield-seek-unordered": {"replacement": "seek"},
}
for _name, _options in PARTS.items():
    if _name not in SAFETY_LAYERS.names():
        SAFETY_LAYERS.register(_name, _shield_layer(_name, f"probe: the shield with {_options}", **_options))


def cases(task: str) -> list[tuple[str, Any, str]]:
    """(what, scenario, safety layer) per case, in the order of the table."""
    decel = load_scenario(task).environmental.vehicle.decel
    bounded = Variant(f"{task}/emergency_decel", task, {"environmental": {"vehicle": {"emergency_decel": decel}}})
    relaxed = bounded.scenario()
    return [
        ("shield-yield", task, "shield-yield"),
        ("SUMO's lane-change order counted", task, "shield-yield-ordered"),
        ("gap-seeking replacement", task, "shield-seek-unordered"),
        ("shield-seek (both)", task, "shield-seek"),
        (f"background emergencyDecel = decel ({decel:g})", relaxed, "shield-yield"),
        ("new follower's secure gap without tau", task, follower_headway.NAME),
        ("both relaxations", relaxed, follower_headway.NAME),
        ("SUMO's safety", task, "sumo"),
    ]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="simple", choices=("simple", "hard"))
    parser.add_argument("--episodes", type=int, default=40, help="the suite's first N episodes (default: 40)")
    parser.add_argument("--out", type=Path, required=True, help="the JSON file to write")
    parser.add_argument("--force", action="store_true", help="replace an existing --out")
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error(f"--episodes {args.episodes}: give at least 1")
    check_result_file(parser, args.out, args.force)
    started = time.time()
    result: dict[str, Any] = {"scenario": args.scenario, "episodes": args.episodes, "target_speeds": SPEEDS}
    result["cases"] = []
    for what, scenario, safety in cases(args.scenario):
        try:
            row = {"case": what, "safety": safety, **measure(scenario, safety, SPEEDS, args.episodes)}
        except KeyboardInterrupt:
            print(f"interrupted: {len(result['cases'])} finished case(s) kept in {args.out}", file=sys.stderr)
            return 130
        result["cases"].append(row)
        result["provenance"] = provenance(started)
        with atomic_path(args.out) as tmp:  # written as each case ends: Ctrl-C keeps the finished ones
            tmp.write_text(json.dumps(result, indent=2) + "\n")
        print(f"{what}: {row['mean_speed']:.2f} m/s, {row['arrivals']:.2f} arrivals, {row['crashed_avs']} crashed AVs")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
