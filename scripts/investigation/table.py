"""Mean ± std over seeds of every variant in ``evals/`` (one JSON of ``ttc-sumo eval`` per seed).

python scripts/investigation/table.py
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parents[2] / "results" / "investigation"
LABELS = {
    "ttc": "PPO, TTC (ablation model)",
    "ttc_scs": "PPO, TTC + SCS (ablation model)",
    "ttc_scs_brake": "ablation TTC + SCS model, evaluated with --safety scs-brake",
    "brake_t4": "... with --safety scs-brake --ttc-threshold 4",
    "brake_t5": "... with --safety scs-brake --ttc-threshold 5",
    "scs_brake_trained": "PPO, TTC + SCS trained and evaluated with --safety scs-brake",
    "missed_penalty": "PPO, TTC + SCS trained with reward.missed = -10",
}
FIELDS = ("arrivals", "collisions", "missed", "mean_speed", "interventions")


def main() -> None:
    print("| variant (hard, 20 episodes per seed) | seeds | " + " | ".join(FIELDS) + " |")
    print("|---|---|" + "---|" * len(FIELDS))
    for name in LABELS:
        files = sorted((RESULTS / "evals" / name).glob("s*.json"))
        if not files:
            continue
        means = [json.loads(f.read_text())["mean"] for f in files]
        cells = []
        for k in FIELDS:
            v = np.array([m[k] for m in means], dtype=float)
            cells.append(f"{v.mean():.2f} ± {v.std():.2f}")
        seeds = ",".join(f.stem[1:] for f in files)
        print(f"| {LABELS[name]} | {seeds} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
