"""Export the median seed of each trained method and task as a shipped controller.

    python scripts/controllers/ship.py [--runs runs] [--methods ttc_shield ...] [--tasks simple hard]

For every ``runs/<task>/<method>/seed_<k>`` with a ``model.zip`` and a ``done.json``: the median
seed by the final evaluation (seeds ordered by arrivals, then by fewer crashed AVs; the lower
median of an even count) is exported with ``agents.controller.export_controller`` to
``results/controllers/<task>_<method>.zip`` and evaluated again on its final-evaluation episodes
(20, seed 20000000 + k) with the current code; ``results/controllers/README.md`` lists them
(the rows of controllers not shipped again are kept, and so is its text above the table). With
``--heldout STUDY`` the median is picked by the runs' held-out evaluations instead
(``STUDY/<task>/<method>/seed_<k>/summary.json``, ``scripts/study/heldout.sh``; same order and
rule), and only runs evaluated there count. A committed controller is replaced only with
``--force``: without it, ship.py names the files it would overwrite and stops before exporting any.
"""

from __future__ import annotations

import argparse
import json
import logging
import tempfile
from pathlib import Path

from agents.controller import export_controller
from agents.evaluate import evaluate
from agents.experiment import final_eval_seed
from agents.methods import METHODS
from agents.model_files import model_config
from agents.train_config import saved_train_config
from ttc_sumo.atomic_files import atomic_path

CONTROLLERS = Path(__file__).resolve().parents[2] / "results" / "controllers"
log = logging.getLogger("ship")


def median_seed(method_dir: Path, heldout: Path | None = None) -> Path | None:
    """The lower-median run by arrivals, then fewer crashed AVs, then name: by each run's final
    evaluation, or by its held-out evaluation in ``heldout`` (the method's directory there)."""
    runs = [d for d in method_dir.glob("seed_*") if (d / "model.zip").exists() and (d / "done.json").exists()]
    if heldout is not None:
        runs = [d for d in runs if (heldout / d.name / "summary.json").exists()]
    if not runs:
        return None
    score = {d: _score(d, heldout) for d in runs}
    ranked = sorted(runs, key=lambda d: (score[d][0], -score[d][1], d.name))
    return ranked[(len(ranked) - 1) // 2]


def _score(run: Path, heldout: Path | None) -> tuple[float, float]:
    if heldout is None:
        final = json.loads((run / "done.json").read_text())["final"]
        return final["arrivals"], final["collisions"]
    summary = json.loads((heldout / run.name / "summary.json").read_text())
    return summary["arrivals"]["mean"], summary["collisions"]["mean"]


TABLE_HEAD = "| task | method | seed | file | arrivals (as trained / now) | crashed AVs | missed | m/s |"


def _kept_prose() -> list[str]:
    """The README's text down to its table's rule, as it stands (notes written since the template
    are kept); empty if there is no README or no table in it."""
    readme = CONTROLLERS / "README.md"
    lines = readme.read_text().splitlines() if readme.exists() else []
    if TABLE_HEAD not in lines:
        return []
    return lines[: lines.index(TABLE_HEAD) + 2]


def _shipped_rows() -> dict[tuple[str, str], str]:
    readme = CONTROLLERS / "README.md"
    rows = {}
    for line in readme.read_text().splitlines() if readme.exists() else []:
        cells = [c.strip() for c in line.split("|")]
        if len(cells) > 3 and cells[1] in ("simple", "hard") and cells[2] in METHODS:
            rows[(cells[1], cells[2])] = line
    return rows


TEMPLATE = [
    "# Shipped controllers",
    "",
    "The median seed of each method and task (`python scripts/controllers/ship.py`; runs of the",
    "held-out study: `--heldout results/study`, picked by their 500 held-out episodes), actor only",
    "(`agents.controller`), each with its training config: `ttc-sumo run --policy",
    "ppo:results/controllers/<file>` uses its observation and safety layer. Final evaluation: 20",
    "episodes, seed 20000000 + the run's seed; *as trained* is the run's own final evaluation,",
    "*now* the same episodes with the current code.",
    "",
    "`simple_ttc_goal_shield.zip` and `simple_ttc_sumo.zip` are the held-out medians of the",
    "study's 10 runs each (seed streams, trained at `166e6bc`; `ship.py --runs <study runs>",
    "--methods ttc_goal_shield ttc_sumo --heldout results/study`): their final evaluation is the",
    "suite's first 20 episodes.",
    "",
    "The paper's methods (kinematic, ttc, ttc_scs) had no models left: their median seeds were",
    "retrained from the committed configs with the code that trained them, and each final",
    "evaluation equals the committed row (`retrain.py` printed `same` for all six):",
    "",
    "```bash",
    "python scripts/controllers/retrain.py --code 84a1bee hard/kinematic/seed_9 hard/ttc/seed_8",
    "python scripts/controllers/retrain.py --code 6cb7b43 hard/ttc_scs/seed_1",
    "python scripts/controllers/retrain.py --code 9b4d9a6 simple/kinematic/seed_0 simple/ttc_scs/seed_0",
    "python scripts/controllers/retrain.py --code 1131b8a simple/ttc/seed_9",
    "python scripts/controllers/ship.py --runs runs/retrain --methods kinematic ttc ttc_scs",
    "```",
    "",
    "*Now* differs from *as trained* where the env changed since (e.g. `698ac11`: an AV leaving",
    "the exit lane at its very end is handed to SUMO only after its change).",
    "",
    TABLE_HEAD,
    "|---|---|---|---|---|---|---|---|",
]


def write_readme(task: str, method: str, seed: str, name: str, t: dict, n: dict) -> None:
    """Put one controller's row into results/controllers/README.md (atomically), keeping the others."""
    lines = _kept_prose() or list(TEMPLATE)
    table = _shipped_rows()
    table[(task, method)] = (
        f"| {task} | {method} | {seed} | `{name}` | {t['arrivals']:.2f} / {n['arrivals']:.2f} "
        f"| {t['collisions']:.2f} / {n['collisions']:.2f} | {t['missed']:.2f} / {n['missed']:.2f} "
        f"| {t['mean_speed']:.1f} / {n['mean_speed']:.1f} |"
    )
    order = list(METHODS)
    lines += [table[k] for k in sorted(table, key=lambda k: (k[0] != "simple", order.index(k[1])))]
    with atomic_path(CONTROLLERS / "README.md") as tmp:
        tmp.write_text("\n".join(lines) + "\n")


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--runs", type=Path, default=Path("runs"))
    p.add_argument("--methods", nargs="+", default=list(METHODS), choices=list(METHODS), metavar="METHOD")
    p.add_argument("--tasks", nargs="+", default=["simple", "hard"], choices=["simple", "hard"])
    p.add_argument("--heldout", type=Path, default=None, help="pick by the held-out evaluations in this study dir")
    p.add_argument("--force", action="store_true", help="replace controllers already in results/controllers")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    if not args.runs.is_dir():
        p.error(f"--runs {args.runs} is not a directory (runs/<task>/<method>/seed_<k>)")
    if args.heldout is not None and not args.heldout.is_dir():
        p.error(f"--heldout {args.heldout} is not a directory (results/study, made by scripts/study/heldout.sh)")
    picked = {}
    for task in args.tasks:
        for method in args.methods:
            study = None if args.heldout is None else args.heldout / task / method
            run = median_seed(args.runs / task / method, study)
            if run is not None:
                picked[(task, method)] = run
    if not picked:
        p.error(f"--runs {args.runs}: no finished run (model.zip and done.json) of the --tasks and --methods asked")
    existing = [f"{t}_{m}.zip" for t, m in picked if (CONTROLLERS / f"{t}_{m}.zip").exists()]
    if existing and not args.force:
        p.error(f"would replace {', '.join(existing)} in {CONTROLLERS}; add --force to ship them again")
    for (task, method), run in picked.items():
        # exported and evaluated aside, then moved in beside its README row: Ctrl-C keeps them paired
        with tempfile.TemporaryDirectory(dir=CONTROLLERS) as staging:
            out = export_controller(run, Path(staging) / f"{task}_{method}.zip")
            config = model_config(out)
            assert config is not None  # export_controller refuses a model without one
            cfg = saved_train_config(config["train"])
            ev = evaluate(cfg.scenario, f"ppo:{out}", cfg.env, 20, seed=final_eval_seed(cfg))
            trained = json.loads((run / "done.json").read_text())["final"]
            out.replace(CONTROLLERS / out.name)
        write_readme(task, method, run.name, out.name, trained, ev.mean)
        log.info("%s: %s -> arrivals %.2f, crashed AVs %.2f", out.name, run, ev.mean["arrivals"], ev.mean["collisions"])


if __name__ == "__main__":
    main()
