"""Markdown table and figure (layers.png) of results/safety/*.json: the reference policies
under each safety layer. Usage: python scripts/safety/table.py [DIR] > DIR/table.md (DIR: results/safety;
DIR/layers.png is written too)"""

from __future__ import annotations

import json
import sys
from pathlib import Path

RESULTS = Path(__file__).resolve().parents[2] / "results" / "safety"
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


def figure(root: Path, out: Path) -> Path:
    """Arrivals and crashed AVs per episode of the reference policies under each layer."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(10, 6), sharex=True)
    for col, sc in enumerate(("simple", "hard")):
        for row, metric in enumerate(("collisions", "arrivals")):
            ax = axes[row, col]
            for k, pol in enumerate(("random", "idle")):
                vals = []
                for safety in ORDER:
                    path = root / f"{sc}_{pol}_{safety}.json"
                    vals.append(json.loads(path.read_text())["mean"][metric] if path.exists() else 0.0)
                x = [i + 0.4 * k - 0.2 for i in range(len(ORDER))]
                bars = ax.bar(x, vals, 0.4, label=pol)
                ax.bar_label(bars, fmt="%.2f", fontsize=7)
            ax.set_xticks(range(len(ORDER)), ORDER)
            ax.set_title(f"{sc}: {metric} per episode")
            ax.grid(axis="y", alpha=0.3)
            if row == 0 and col == 0:
                ax.legend(fontsize=8)
    fig.suptitle("reference policies under each safety layer (100 episodes each)")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


if __name__ == "__main__":
    root = Path(sys.argv[1]) if len(sys.argv) > 1 else RESULTS
    main(root)
    figure(root, root / "layers.png")
