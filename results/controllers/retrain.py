"""Retrain committed runs from their committed configs, when their models are gone.

    python results/controllers/retrain.py --out runs/retrain hard/ttc/seed_8 simple/ttc/seed_9 ...

Each ``results/runs/<task>/<method>/seed_<k>/config.json`` is trained again into
``<out>/<task>/<method>/seed_<k>`` (resumable, two at a time, like ``experiment ablation``), its
final evaluation is run on the same 20 episodes, and the result is compared with the committed
``done.json``: ``same`` or the differences. ``ship.py --runs <out>`` then exports the models.
"""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path

from agents.experiment import LocalExecutor, RunSpec, run_training
from agents.train import TrainConfig

COMMITTED = Path(__file__).parent.parent / "runs"


def spec_for(name: str, out: Path) -> RunSpec:
    committed = COMMITTED / name / "config.json"
    if not committed.is_file():
        raise SystemExit(f"retrain.py: error: no committed run {name!r} (no {committed})")
    cfg = TrainConfig.model_validate(json.loads(committed.read_text())["train"])
    return RunSpec(name, cfg, out / name)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("runs", nargs="+", help="committed runs, e.g. hard/ttc/seed_8")
    p.add_argument("--out", type=Path, default=Path("runs/retrain"))
    p.add_argument("--parallel", type=int, default=2)
    args = p.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
    specs = [spec_for(name, args.out) for name in args.runs]
    results = LocalExecutor(args.parallel).map(run_training, specs)
    for spec, result in zip(specs, results, strict=True):
        committed = json.loads((COMMITTED / spec.name / "done.json").read_text())["final"]
        diff = {k: (v, result["final"].get(k)) for k, v in committed.items() if result["final"].get(k) != v}
        print(f"{spec.name}: {'same' if not diff else 'differs (committed, now): ' + repr(diff)}")


if __name__ == "__main__":
    main()
