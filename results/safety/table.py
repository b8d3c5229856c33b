"""Markdown table of results/safety/*.json (reference policies under each safety layer)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

ORDER = ("none", "scs", "sumo", "shield")
COLS = ("arrivals", "collisions", "missed", "timeouts", "mean_speed", "interventions", "fallbacks", "brakings")


def main(root: Path) -> None:
    print("| scenario | policy | safety | episodes | " + " | ".join(COLS) + " |")
    print("|---" * (4 + len(COLS)) + "|")
    for sc in ("simple", "hard"):
        for pol in ("random", "idle", "sumo"):
            for safety in ORDER:
                path = root / f"{sc}_{pol}_{safety}.json"
                if not path.exists():
                    continue
                d = json.loads(path.read_text())
                m = d["mean"]
                cells = [f"{m.get(k, 0.0):.2f}" if k != "mean_speed" else f"{m[k]:.1f}" for k in COLS]
                print(f"| {sc} | {pol} | {safety} | {len(d['episodes'])} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).parent)
