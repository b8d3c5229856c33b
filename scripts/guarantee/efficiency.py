"""Efficiency before and after the guarantee, paired by episode (same seeds).

Usage: python scripts/guarantee/efficiency.py BEFORE_DIR AFTER_CSV... > table.md

``BEFORE_DIR``: the JSON of scripts/guarantee/before.sh (``<scenario>_<random|idle|goal>.json``,
``ttc-sumo run --json``, episode ``k`` = seed ``seed + k``); ``AFTER_CSV``: ``ttc-sumo stress``
episode files with the same seeds (``<scenario>/base`` rows). Per scenario and policy: arrivals and
mean speed before, after, and the paired difference with a 95 % bootstrap interval; fallbacks per
episode, timeouts and crashed AVs (totals) before and after.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from agents.stress import mean_interval, read_rows

KINDS = {"random": "random", "idle": "idle", "goal": "controller TTC-goal + shield"}


def kind_of(policy: str) -> str:
    return "goal" if policy.endswith("_ttc_goal_shield.zip") else policy


def main(argv: list[str]) -> str:
    before_dir, after = Path(argv[0]), [r for p in argv[1:] for r in read_rows(Path(p))]
    lines = [
        "| scenario | policy | episodes | arrivals before | after | Δ (95 % CI) | speed before | after | Δ (95 % CI) "
        "| fallbacks before / after | timeouts before / after | crashed AVs before / after |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for path in sorted(before_dir.glob("*.json")):
        scenario, kind = path.stem.split("_", 1)
        doc = json.loads(path.read_text())
        seed0, eps = int(doc["seed"]), doc["episodes"]
        by_seed = {
            int(r["seed"]): r
            for r in after
            if r["variant"] == f"{scenario}/base" and kind_of(r["policy"]) == kind and r["status"] == "ok"
        }
        pairs = [(b, by_seed[seed0 + k]) for k, b in enumerate(eps) if seed0 + k in by_seed]
        if not pairs:
            continue
        row = [scenario, KINDS.get(kind, kind), str(len(pairs))]
        for key in ("arrivals", "mean_speed"):
            b = np.array([p[0][key] for p in pairs], dtype=float)
            a = np.array([p[1][key] for p in pairs], dtype=float)
            d, lo, hi = mean_interval(a - b)
            row += [f"{b.mean():.2f}", f"{a.mean():.2f}", f"{d:+.2f} ({lo:+.2f} to {hi:+.2f})"]
        for key, fmt in (("fallbacks", "{:.1f}"), ("timeouts", "{:.0f}"), ("collisions", "{:.0f}")):
            b = sum(float(p[0].get(key, 0)) for p in pairs)
            a = sum(float(p[1].get(key, 0)) for p in pairs)
            if key == "fallbacks":
                b, a = b / len(pairs), a / len(pairs)
            row.append(f"{fmt.format(b)} / {fmt.format(a)}")
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    if len(sys.argv) < 3:
        raise SystemExit("usage: efficiency.py BEFORE_DIR AFTER_CSV...")
    print(main(sys.argv[1:]), end="")
