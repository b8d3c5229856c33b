"""How often the premise of ``--safety shield-seek``'s lane-change order is put to the test, from
SUMO's own output: changes into one lane from both sides in the same SUMO step.

Usage: python scripts/guarantee/lane_change_order.py [--scenario simple] [--policy random]
[--safety shield-seek] [--episodes 100] [--seed 7600000] --out results/guarantee/lane_change_order/NAME.json

``shield-seek`` no longer counts a SUMO car in the lane beyond an AV's target as in the target
when the car is behind the AV on the same edge (SUMO decides that car's change after the AV's and
with the AV in the target lane). Runs episodes with SUMO's fcd output and finds every step in
which an AV and a SUMO car both entered the same lane of one edge from opposite sides (the car's
side, the bumper gap and both speeds after the step), and counts the AV changes that needed the
premise: a car behind on that edge, in the lane beyond the AV's target, inside its secure gap. Crashed AVs come
from SUMO's collision output. Writes ``--out`` (JSON, with provenance) when done; an existing
file is kept unless ``--force``.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from lxml import etree

from agents.evaluate import evaluate
from agents.provenance import check_result_file, provenance
from ttc_sumo.atomic_files import atomic_path
from ttc_sumo.envs.config import EnvConfig
from ttc_sumo.road.scenario import load_scenario
from ttc_sumo.safety import SAFETY_LAYERS

State = tuple[str, float, float]  # lane id, front position on it, speed


def read_fcd(fcd: Path) -> list[dict[str, State]]:
    """Per SUMO step of an fcd file, every vehicle's (lane, front position on it, speed)."""
    out = []
    for _, ts in etree.iterparse(str(fcd), tag="timestep"):
        out.append({v.get("id"): (v.get("lane"), float(v.get("pos")), float(v.get("speed"))) for v in ts})
        ts.clear()
    return out


def _changed(before: dict[str, State], after: dict[str, State]) -> dict[str, tuple[str, str]]:
    """The vehicles that changed lanes within one edge in a step: (from lane, to lane)."""
    out = {}
    for vid, (lane, _, _) in after.items():
        old = before.get(vid)
        if old and old[0] != lane and old[0].rsplit("_", 1)[0] == lane.rsplit("_", 1)[0]:
            out[vid] = (old[0], lane)
    return out


def premise_used(
    steps: list[dict[str, State]], av_length: float, decel: float, min_gap: float, tau: float = 1.0
) -> int:
    """AV lane changes that needed the premise: a SUMO car behind the AV on the same edge, in the
    lane beyond its target, closer than the car's secure gap to the AV (SUMO's formula with
    ``tau``, the car's ``decel`` and ``minGap``, continuous braking distances)."""
    used = 0
    for before, after in zip(steps, steps[1:], strict=False):
        for av, (src, dst) in _changed(before, after).items():
            if not av.startswith("av"):
                continue
            edge, a, b = dst.rsplit("_", 1)[0], int(src.rsplit("_", 1)[1]), int(dst.rsplit("_", 1)[1])
            beyond, (_, av_pos, av_v) = f"{edge}_{2 * b - a}", after[av]
            for car, (lane, pos, v) in after.items():
                if car.startswith("av") or lane != beyond or pos >= av_pos:
                    continue
                need = v * tau + max(0.0, (v * v - av_v * av_v) / (2 * decel)) + min_gap
                if av_pos - av_length - pos < need:
                    used += 1
                    break
    return used


def same_step_entries(steps: list[dict[str, State]], av_length: float) -> list[dict[str, Any]]:
    """Every step in which an AV and a SUMO car entered one lane of one edge from opposite sides."""
    found = []
    for t, (before, after) in enumerate(zip(steps, steps[1:], strict=False), start=1):
        changed = _changed(before, after)
        for av, (av_from, av_to) in changed.items():
            if not av.startswith("av"):
                continue
            for car, (car_from, car_to) in changed.items():
                if car.startswith("av") or car_to != av_to or car_from == av_from:
                    continue
                (_, av_pos, av_v), (_, car_pos, car_v) = after[av], after[car]
                behind = car_pos < av_pos
                gap = (av_pos - av_length - car_pos) if behind else (car_pos - av_length - av_pos)
                found.append(
                    {"step": t, "av": av, "car": car, "lane": av_to, "car_behind": behind, "gap": round(gap, 2),
                     "av_speed": av_v, "car_speed": car_v}
                )  # fmt: skip
    return found


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="simple", help="simple | hard | a scenario file (default: simple)")
    parser.add_argument("--policy", default="random", help="random | idle | ppo:PATH (default: random)")
    parser.add_argument("--safety", default="shield-seek", choices=SAFETY_LAYERS.names(), help="default: shield-seek")
    parser.add_argument("--episodes", type=int, default=100, help="default: 100")
    parser.add_argument("--seed", type=int, default=7_600_000, help="episode k uses SEED+k (default: 7600000)")
    parser.add_argument("--out", type=Path, required=True, help="the JSON file to write")
    parser.add_argument("--force", action="store_true", help="replace an existing --out")
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error(f"--episodes {args.episodes}: give at least 1")
    check_result_file(parser, args.out, args.force)
    try:
        scenario = load_scenario(args.scenario)
    except (FileNotFoundError, ValueError) as exc:
        parser.error(f"--scenario {args.scenario}: {exc}")
    started = time.time()
    with tempfile.TemporaryDirectory() as tmp:
        try:
            ev = evaluate(scenario, args.policy, EnvConfig(obs="ttc_goal", safety=args.safety), args.episodes,
                          args.seed, sumo_output=tmp)  # fmt: skip
        except KeyboardInterrupt:
            print("interrupted: nothing written", file=sys.stderr)
            return 130
        except ValueError as exc:
            parser.error(f"--policy {args.policy}: {exc}")
        entries, used, length, env = [], 0, scenario.autonomous.vehicle.length, scenario.environmental.vehicle
        for k in range(args.episodes):
            steps = read_fcd(Path(tmp) / f"episode_{k}" / "fcd.xml")
            entries += [{"episode": k, **e} for e in same_step_entries(steps, length)]
            used += premise_used(steps, length, env.decel, env.min_gap)
    crashed = int(sum(ep["collisions"] for ep in ev.episodes))
    result = {
        "scenario": args.scenario, "policy": args.policy, "safety": args.safety, "episodes": args.episodes,
        "seed": args.seed, "crashed_avs": crashed, "premise_used": used, "same_step_entries": len(entries),
        "car_behind": sum(e["car_behind"] for e in entries), "entries": entries,
        "provenance": provenance(started),
    }  # fmt: skip
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(args.out) as tmp_out:
        tmp_out.write_text(json.dumps(result, indent=2) + "\n")
    print(
        f"{args.scenario} {args.policy} {args.safety}: {used} AV changes with a car behind in the lane beyond, "
        f"inside its secure gap; {len(entries)} same-step entries into one lane ({result['car_behind']} with the "
        f"car behind) in {args.episodes} episodes, {crashed} crashed AVs"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
