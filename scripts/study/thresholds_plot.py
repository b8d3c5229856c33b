"""The SCS threshold sweep on the held-out suite as the paper's Fig. 6 (issue 20): crashed AVs,
arrivals and missed exits per episode against the threshold, the mean over runs with its 95 %
interval band (the hierarchical bootstrap of the tables), and TTC without the SCS as a band.
The rows are :func:`table.threshold_groups`' (``results/study/thresholds/``).

    python scripts/study/thresholds_plot.py                    # writes docs/thresholds_heldout.png
    python scripts/study/thresholds_plot.py --out /tmp/t.png

An existing file is replaced only with ``--force`` or when it is the default (a figure the docs
show, rebuilt from the committed result files).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from figures import check_out, save
from table import STUDY, threshold_groups, threshold_of, without_scs

from agents.statistics import hierarchical_interval

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_OUT = ROOT / "docs" / "thresholds_heldout.png"
PANELS = (
    ("collisions", "crashed AVs per episode"),
    ("arrivals", "arrivals per episode"),
    ("missed", "missed exits per episode"),
)


def plot(out: Path, study: Path = STUDY) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    found = threshold_groups(study)
    if not found:
        raise ValueError(f"--study {study}: no threshold runs evaluated on the held-out suite in it")
    base = without_scs(study, found)
    tasks = list(dict.fromkeys(g.task for g in found))
    fig, axes = plt.subplots(len(tasks), len(PANELS), figsize=(13, 3.8 * len(tasks)), squeeze=False)
    for row, task in zip(axes, tasks, strict=True):
        groups = [g for g in found if g.task == task]
        x = np.array([threshold_of(g.name) for g in groups], dtype=float)
        for ax, (key, title) in zip(row, PANELS, strict=True):
            stats = np.array([hierarchical_interval([r[key] for r in g.runs]) for g in groups])
            ax.fill_between(x, stats[:, 1], stats[:, 2], alpha=0.25, color="C0")
            ax.plot(x, stats[:, 0], "o-", color="C0", label="TTC + SCS (runs pooled)")
            for xi, g, (mean, _, _) in zip(x, groups, stats, strict=True):
                ax.annotate(f"{len(g.runs)}", (xi, mean), textcoords="offset points", xytext=(4, 4), fontsize=7)
            if task in base:
                mean, lo, hi = hierarchical_interval([r[key] for r in base[task].runs])
                ax.axhspan(lo, hi, color="C1", alpha=0.2)
                ax.axhline(mean, color="C1", ls="--", label=f"TTC, no SCS ({len(base[task].runs)} runs)")
            ax.set_xticks(x)
            ax.set_xlabel("SCS threshold (s)")
            ax.set_title(f"{task}: {title}", fontsize=10)
            ax.grid(alpha=0.3)
        row[0].legend(fontsize=8, loc="upper left")
    fig.suptitle("SCS threshold sweep on the held-out suite (500 episodes per run; 95 % intervals; runs per point)")
    fig.tight_layout()
    return save(fig, out, dpi=90)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="the PNG to write (default: %(default)s)")
    parser.add_argument("--study", type=Path, default=STUDY, help="the study's results (default: %(default)s)")
    parser.add_argument("--force", action="store_true", help="replace an existing --out")
    args = parser.parse_args(argv)
    check_out(parser, args.out, DEFAULT_OUT, args.force)
    try:
        print(plot(args.out, args.study))
    except ValueError as exc:
        parser.error(str(exc))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
