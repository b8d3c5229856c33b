"""Markdown tables of the committed experiment results beside the paper's numbers.

python scripts/summarize.py > results/summary.md
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

RESULTS = Path(__file__).resolve().parents[1] / "results"
PAPER = {  # Fig. 3/4 converged values: (arrivals, collisions, velocity)
    "simple": {"kinematic": (2.31, 1.22, 23.9), "ttc": (2.33, 1.41, 28.1), "ttc_scs": (3.1, 0.47, 27.8)},
    "hard": {"kinematic": (2.5, 3.0, 23.7), "ttc": (4.8, 3.0, 23.0), "ttc_scs": (6.3, 1.4, 27.1)},
}
LABEL = {"kinematic": "PPO, kinematic", "ttc": "PPO, TTC", "ttc_scs": "PPO, TTC + SCS"}
AVS = {"simple": 4, "hard": 8}


def _rows(path: Path) -> list[dict]:
    return list(csv.DictReader(path.open())) if path.exists() else []


def _pm(r: dict, k: str, digits: int = 2) -> str:
    """``mean ± std`` of metric ``k`` of a table row (``–`` if the row predates the metric)."""
    if k not in r or r[k] == "":
        return "–"
    return f"{float(r[k]):.{digits}f} ± {float(r[k + '_std']):.{digits}f}"


def ablation(task: str) -> None:
    rows = {r["group"]: r for r in _rows(RESULTS / f"ablation_{task}_final.csv")}
    if not rows:
        print(f"_{task}: no results yet_\n")
        return
    print(f"**{task}** ({AVS[task]} AVs; ours: final greedy evaluation, 20 episodes per seed, mean ± std over seeds)\n")
    print("| method | seeds | arrivals (paper) | collisions (paper) | missed | velocity m/s (paper) | interventions |")
    print("|---|---|---|---|---|---|---|")
    for m in ("kinematic", "ttc", "ttc_scs"):
        if m not in rows:
            continue
        r = rows[m]
        pa, pc, pv = PAPER[task][m]
        print(
            f"| {LABEL[m]} | {r['seeds']} | {_pm(r, 'arrivals')} ({pa}) | {_pm(r, 'collisions')} ({pc}) "
            f"| {_pm(r, 'missed')} | {_pm(r, 'mean_speed', 1)} ({pv}) | {_pm(r, 'interventions')} |"
        )
    sumo = RESULTS / "scs" / f"{task}_sumo-no-scs.json"
    if sumo.exists():
        m = json.loads(sumo.read_text())["mean"]
        print(
            f"| `sumo` rule-based (reference, 50 episodes) | – | {m['arrivals']:.2f} | {m['collisions']:.2f} "
            f"| {m['missed']:.2f} | {m['mean_speed']:.1f} | – |"
        )
    print()


def thresholds() -> None:
    rows = _rows(RESULTS / "thresholds_final.csv")
    if not rows:
        print("_thresholds: no results yet_\n")
        return
    print(
        "**SCS threshold sweep** (hard, TTC + SCS trained with each threshold; 50 evaluation episodes "
        "per run; mean ± std over the runs' seeds)\n"
    )
    print("| threshold | runs | arrivals | collisions | missed | velocity m/s | interventions |")
    print("|---|---|---|---|---|---|---|")
    for r in sorted(rows, key=lambda r: float(r["group"][1:])):
        print(
            f"| {r['group'][1:]} s | {r['seeds']} | {_pm(r, 'arrivals')} | {_pm(r, 'collisions')} "
            f"| {_pm(r, 'missed')} | {_pm(r, 'mean_speed', 1)} | {_pm(r, 'interventions', 1)} |"
        )
    print()


SAFETY_LABEL = {
    "ttc": "PPO, TTC (no layer)",
    "ttc_scs": "PPO, TTC + SCS (paper)",
    "ttc_sumo": "PPO, TTC + SUMO safety",
    "ttc_shield": "PPO, TTC + shield",
    "ttc_goal": "PPO, TTC-goal (no layer)",
    "ttc_goal_scs": "PPO, TTC-goal + SCS",
    "ttc_goal_shield": "PPO, TTC-goal + shield",
}


def safety_layers(task: str) -> None:
    """The safety-layer study: every TTC method's final evaluation, with the layer's counts."""
    rows = {r["group"]: r for r in _rows(RESULTS / f"ablation_{task}_final.csv")}
    if not any(m in rows for m in SAFETY_LABEL if m not in ("ttc", "ttc_scs")):
        print(f"_{task} safety layers: no results yet_\n")
        return
    print(
        f"**{task}: safety layers** ({AVS[task]} AVs; final greedy evaluation, 20 episodes per seed, "
        "mean ± std over seeds)\n"
    )
    print("| method | seeds | arrivals | crashed AVs | missed | velocity m/s | interventions | fallbacks | brakings |")
    print("|---|---|---|---|---|---|---|---|---|")
    for m, label in SAFETY_LABEL.items():
        if m not in rows:
            continue
        r = rows[m]
        print(
            f"| {label} | {r['seeds']} | {_pm(r, 'arrivals')} | {_pm(r, 'collisions', 3)} | {_pm(r, 'missed')} "
            f"| {_pm(r, 'mean_speed', 1)} | {_pm(r, 'interventions', 1)} | {_pm(r, 'fallbacks', 1)} "
            f"| {_pm(r, 'brakings', 1)} |"
        )
    ref = RESULTS / "safety" / f"{task}_sumo_none.json"
    if ref.exists():
        m = json.loads(ref.read_text())["mean"]
        print(
            f"| `sumo` rule-based (reference, 100 episodes) | – | {m['arrivals']:.2f} | {m['collisions']:.3f} "
            f"| {m['missed']:.2f} | {m['mean_speed']:.1f} | – | – | – |"
        )
    print()


if __name__ == "__main__":
    ablation("simple")
    ablation("hard")
    thresholds()
    safety_layers("simple")
    safety_layers("hard")
