"""Markdown table of ``reeval.sh``'s evaluations: per task and method, mean ± std over seeds of
each run's 20-episode means, and the crashed AVs summed over all its episodes.

    python scripts/safety/reeval_table.py results/safety/reeval > results/safety/reeval/table.md
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

REEVAL = Path(__file__).resolve().parents[2] / "results" / "safety" / "reeval"
METHODS = ("ttc_shield", "ttc_goal_shield", "ttc_sumo", "ttc_goal", "ttc_goal_scs")
COLUMNS = ("arrivals", "collisions", "missed", "timeouts", "mean_speed", "interventions", "fallbacks", "brakings")


def main(root: Path) -> None:
    print("| task | method | seeds | episodes | crashed AVs (sum) | " + " | ".join(COLUMNS) + " |")
    print("|---|---|---|---|---|" + "---|" * len(COLUMNS))
    for task in ("simple", "hard"):
        for method in METHODS:
            runs = sorted((root / task / method).glob("seed_*.json"), key=lambda p: int(p.stem[5:]))
            if not runs:
                continue
            data = [json.loads(p.read_text()) for p in runs]
            episodes = [e for d in data for e in d["episodes"]]
            crashes = sum(e["collisions"] for e in episodes)
            cells = []
            for k in COLUMNS:
                vals = np.array([d["mean"].get(k, 0.0) for d in data], float)
                digits = 1 if k in ("mean_speed", "interventions", "fallbacks", "brakings") else 2
                cells.append(f"{vals.mean():.{digits}f} ± {vals.std():.{digits}f}")
            print(f"| {task} | {method} | {len(data)} | {len(episodes)} | {crashes} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else REEVAL)
