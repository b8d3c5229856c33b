"""Where trained AVs lose speed: mean AV speed per start (ramp / main road) and road edge.

    ttc-sumo eval --model runs/hard/ttc_goal_shield/seed_1 --episodes 20 --seed 20000001 \\
        --save-trace OUT/ttc_goal_shield/trace
    python scripts/safety/speed_anatomy.py OUT/ttc_goal_shield [OUT/ttc_sumo ...]

Speeds are sampled at every decision while the AV drives (as the ``mean_speed`` metric is).
"""

from __future__ import annotations

import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from ttc_sumo.envs.trace import read_trace

EDGES = ("onramp", "accel", "upstream", "main", "decel", "offramp")


def speeds(run: Path) -> dict[tuple[str, str], list[float]]:
    """(start, edge) -> the AVs' speeds at the decisions; edge "all" pools the edges."""
    out: dict[tuple[str, str], list[float]] = defaultdict(list)
    for path in sorted(run.glob("trace/episode_*.jsonl")):
        start: dict[str, str] = {}
        for d in read_trace(path).decisions:
            v = d["vehicles"]
            for vid, lane, speed in zip(v["ids"], v["lane"], v["speed"], strict=True):
                if not vid.startswith("av_"):
                    continue
                origin = start.setdefault(vid, "ramp" if lane.startswith("onramp") else "main")
                edge = lane.rsplit("_", 1)[0]
                out[(origin, "all")].append(speed)
                out[(origin, edge)].append(speed)
                out[("any", "all")].append(speed)
    return out


def main(runs: list[Path]) -> None:
    print("| run | AVs from | all | " + " | ".join(EDGES) + " | share of decisions < 15 m/s |")
    print("|---|---|---|" + "---|" * len(EDGES) + "---|")
    for run in runs:
        s = speeds(run)
        slow = np.mean(np.array(s[("any", "all")]) < 15.0)
        for origin in ("main", "ramp"):
            cells = [f"{np.mean(s[(origin, e)]):.1f}" if s.get((origin, e)) else "–" for e in EDGES]
            print(
                f"| {run.name} | {origin} | {np.mean(s[(origin, 'all')]):.1f} | "
                + " | ".join(cells)
                + f" | {slow:.2f} |"
            )


if __name__ == "__main__":
    main([Path(p) for p in sys.argv[1:]])
