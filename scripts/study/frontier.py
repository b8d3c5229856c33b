"""The safety/performance frontier on the held-out suite (issue 21): arrivals and mean speed against
crashed AVs per episode, per task, for every evaluation in ``results/heldout/`` (shipped
controllers and reference policies) and every method of ``results/study/`` (its runs pooled by
the hierarchical bootstrap), each with its 95 % intervals.

    python scripts/study/frontier.py                      # writes docs/frontier.png
    python scripts/study/frontier.py --out /tmp/f.png

An existing file is replaced only with ``--force`` or when it is the default (a figure the
README shows, rebuilt from the committed result files).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np
from figures import check_out, save

from agents.heldout import episode_columns, is_finished
from agents.methods import METHODS
from agents.statistics import hierarchical_interval

ROOT = Path(__file__).resolve().parents[2]
STUDY = ROOT / "results" / "study"
HELDOUT = ROOT / "results" / "heldout"
DEFAULT_OUT = ROOT / "docs" / "frontier.png"
TASKS = ("simple", "hard")
KEYS = ("arrivals", "collisions", "mean_speed")


def points(task: str, study: Path = STUDY, heldout: Path = HELDOUT) -> list[tuple[str, str, dict[str, tuple]]]:
    """(label, what it is, {metric: (mean, lo, hi)}) of every evaluation group of ``task``."""
    groups: list[tuple[str, str, list[dict[str, np.ndarray]]]] = []
    for name, method in METHODS.items():
        done = [p.parent for p in sorted((study / task / name).glob("seed_*/episodes.csv")) if is_finished(p.parent)]
        runs = [episode_columns(d, KEYS) for d in done]
        if runs:
            groups.append((method.label, f"{len(runs)} run{'s' if len(runs) > 1 else ''}", runs))
    for path in sorted(heldout.glob(f"{task}_*/episodes.csv")):
        name = path.parent.name.removeprefix(f"{task}_").replace("_", " ")
        groups.append((name, "shipped controller or reference", [episode_columns(path.parent, KEYS)]))
    keys = ("arrivals", "collisions", "mean_speed")
    return [
        (label, what, {k: hierarchical_interval([r[k] for r in runs]) for k in keys}) for label, what, runs in groups
    ]


def plot(out: Path, study: Path = STUDY, heldout: Path = HELDOUT) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    by_task = {task: points(task, study, heldout) for task in TASKS}
    labels = sorted({label for pts in by_task.values() for label, _, _ in pts})
    legend_in = 0.2 * -(-len(labels) // 2) + 0.3  # inches below the plots: two columns of 8-pt rows
    fig, axes = plt.subplots(2, 2, figsize=(12, 9 + legend_in))
    cmap = plt.get_cmap("tab20")
    palette = [cmap(i) for i in range(20)]
    style = {label: (palette[k % 20], "os^Dv"[k // 20 % 5]) for k, label in enumerate(labels)}
    handles: dict[str, Any] = {}
    whats: dict[str, dict[str, str]] = {}  # label -> task -> its runs there
    for col, task in enumerate(TASKS):
        for row, metric in enumerate(("arrivals", "mean_speed")):
            ax = axes[row, col]
            for label, what, s in by_task[task]:
                (cx, clo, chi), (y, lo, hi) = s["collisions"], s[metric]
                handles[label] = ax.errorbar(
                    cx, y, xerr=[[cx - clo], [chi - cx]], yerr=[[y - lo], [hi - y]], fmt=style[label][1],
                    capsize=3, color=style[label][0],
                )  # fmt: skip
                whats.setdefault(label, {})[task] = what
            ax.set_xlabel("crashed AVs per episode (95 % CI)")
            ax.set_ylabel("arrivals per episode" if metric == "arrivals" else "mean speed, m/s")
            ax.set_title(f"{task}: {'arrivals' if metric == 'arrivals' else 'speed'} vs crashes (held-out suite)")
            ax.grid(alpha=0.3)
    names = [f"{k} ({_runs_per_task(whats[k])})" for k in handles]
    fig.legend(list(handles.values()), names, loc="lower center", ncol=2, fontsize=8)
    fig.tight_layout(rect=(0, legend_in / (9 + legend_in), 1, 1))
    return save(fig, out, dpi=110)


def _runs_per_task(what: dict[str, str]) -> str:
    """``"10 runs"`` where every task has the same, else ``"simple: 10 runs, hard: 4 runs"``."""
    if len(set(what.values())) == 1:
        return next(iter(what.values()))
    return ", ".join(f"{task}: {runs}" for task, runs in what.items())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="the PNG to write (default: docs/frontier.png)")
    parser.add_argument("--force", action="store_true", help="replace an existing --out")
    args = parser.parse_args(argv)
    check_out(parser, args.out, DEFAULT_OUT, args.force)
    plot(args.out)
    print(args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
