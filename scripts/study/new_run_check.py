"""Does a new run land inside the README's bracket for its row? (issue 20's target, leave-one-out)

    python scripts/study/new_run_check.py --task simple --method ttc_goal_shield --runs RUNS --out FILE.json
    python scripts/study/new_run_check.py --rebracket --out FILE.json   # the bracket again, no models

For each run ``k`` of the method in ``results/study/<task>/<method>/``: the bracket of
:func:`agents.statistics.run_prediction_interval` made from the *other* runs' held-out evaluations
(as the README's is made from all of them), and run ``k``'s model evaluated on 100 episodes that
no run trained, selected or was evaluated on (the suite's episodes 500-599, seeds
``HELDOUT_SEED + 500 + i``): inside or not, for arrivals and mean speed. Writes ``FILE.json`` with
each run's numbers, the count inside, and provenance; an existing file is kept (``--force``).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from agents.evaluate import evaluate
from agents.heldout import HELDOUT_SEED, episode_columns
from agents.model_files import model_config, resolve_model_path
from agents.provenance import provenance
from agents.statistics import run_prediction_interval
from ttc_sumo.atomic_files import atomic_path
from ttc_sumo.envs.config import EnvConfig

ROOT = Path(__file__).resolve().parents[2]
FRESH_OFFSET, FRESH_EPISODES = 500, 100
METRICS = ("arrivals", "mean_speed")


def _evaluations(study: Path, task: str, method: str) -> dict[str, dict[str, np.ndarray]]:
    """Each run's suite evaluation (``study/<task>/<method>/seed_k``), by run name."""
    return {
        p.parent.name: episode_columns(p.parent, METRICS)
        for p in sorted((study / task / method).glob("seed_*/episodes.csv"))
    }


def check(task: str, method: str, runs: Path, study: Path) -> dict:
    evaluations = _evaluations(study, task, method)
    if len(evaluations) < 3:
        raise ValueError(f"--method {method}: {len(evaluations)} evaluated runs in {study / task / method}; need 3+")
    missing = [name for name in evaluations if not (runs / task / method / name / "model.zip").is_file()]
    if missing:
        raise ValueError(
            f"--runs {runs}: no model of {task}/{method}/{', '.join(missing)} (each evaluated run needs one)"
        )
    out = []
    for name in evaluations:
        others = [e for n, e in evaluations.items() if n != name]
        model = resolve_model_path(runs / task / method / name)
        cfg = model_config(model)
        if cfg is None:
            raise ValueError(f"--runs {runs}: {model} has no training config")
        env = EnvConfig.from_saved(cfg["train"]["env"])
        fresh = evaluate(task, f"ppo:{model}", env, FRESH_EPISODES, seed=HELDOUT_SEED + FRESH_OFFSET).mean
        row: dict = {"run": name}
        for m in METRICS:
            lo, hi = run_prediction_interval([e[m] for e in others], FRESH_EPISODES)
            row[m] = {"fresh": fresh[m], "lo": lo, "hi": hi, "inside": bool(lo <= fresh[m] <= hi)}
        out.append(row)
    inside = {m: sum(r[m]["inside"] for r in out) for m in METRICS}
    return {"task": task, "method": method, "fresh_episodes": FRESH_EPISODES, "runs": out, "inside": inside}


def rebracket(result: dict, study: Path) -> dict:
    """``result`` with each run's bracket made again by today's :func:`run_prediction_interval` from
    the other runs' suite evaluations; the fresh evaluations stay (no model is needed)."""
    task, method = result["task"], result["method"]
    evaluations = _evaluations(study, task, method)
    missing = sorted({r["run"] for r in result["runs"]} - set(evaluations))
    if missing:
        raise ValueError(f"--rebracket: no suite evaluation of {', '.join(missing)} in {study / task / method}")
    for row in result["runs"]:
        others = [e for n, e in evaluations.items() if n != row["run"]]
        for m in METRICS:
            lo, hi = run_prediction_interval([e[m] for e in others], result["fresh_episodes"])
            row[m].update(lo=lo, hi=hi, inside=bool(lo <= row[m]["fresh"] <= hi))
    result["inside"] = {m: sum(r[m]["inside"] for r in result["runs"]) for m in METRICS}
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="simple", choices=("simple", "hard"))
    parser.add_argument("--method", help="the method (not with --rebracket: --out names it)")
    parser.add_argument("--runs", type=Path, help="the study's runs: RUNS/<task>/<method>/seed_k")
    parser.add_argument("--study", type=Path, default=ROOT / "results" / "study")
    parser.add_argument("--out", type=Path, required=True, help="the JSON file to write")
    parser.add_argument("--force", action="store_true", help="replace an existing --out")
    parser.add_argument(
        "--rebracket",
        action="store_true",
        help="keep --out's fresh evaluations, make its brackets again with today's interval (no --runs)",
    )
    args = parser.parse_args(argv)
    started = time.time()
    if args.rebracket:
        if not args.out.is_file():
            parser.error(f"--out {args.out}: --rebracket needs an existing result file")
        try:
            result = json.loads(args.out.read_text())
            result["provenance"] = {"evaluated": result["provenance"].get("evaluated", result["provenance"])}
        except (json.JSONDecodeError, KeyError, AttributeError) as exc:
            parser.error(f"--out {args.out}: not a new_run_check result ({exc})")
        try:
            result = rebracket(result, args.study)
        except ValueError as exc:
            parser.error(str(exc))
        result["provenance"]["bracketed"] = provenance(started)
    else:
        if args.method is None:
            parser.error("--method is required (except with --rebracket)")
        if args.runs is None or not (args.runs / args.task / args.method).is_dir():
            parser.error(f"--runs {args.runs}: no {args.task}/{args.method}/ in it")
        if args.out.exists() and not args.force:
            parser.error(f"--out {args.out} exists: pass --force to replace it")
        try:
            result = check(args.task, args.method, args.runs, args.study)
        except ValueError as exc:
            parser.error(str(exc))
        result["provenance"] = provenance(started)
    with atomic_path(args.out) as tmp:
        tmp.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result["inside"]), f"of {len(result['runs'])} runs inside; {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
