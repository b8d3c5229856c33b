"""Retrain committed runs from their committed configs, when their models are gone.

    python scripts/controllers/retrain.py --code 84a1bee hard/ttc/seed_8 hard/kinematic/seed_9
    python scripts/controllers/retrain.py hard/ttc_shield/seed_4          # with the current code

Each ``results/runs/<task>/<method>/seed_<k>/config.json`` is trained again into
``<out>/<task>/<method>/seed_<k>`` (resumable, ``--parallel`` at a time), its final evaluation
is run on the same 20 episodes, and the result is compared with the committed ``done.json``:
``same`` or the differences. ``ship.py --runs <out>`` then exports the models.

A run is reproduced bit for bit only by the code that trained it: later fixes to the env
change the training episodes. ``--code COMMIT`` trains with that commit's ``agents`` and
``ttc_sumo`` (a temporary ``git worktree``; the training API used here is the same at every
commit since the first experiments). The paper's runs were trained at the commit that added
their rows (``results/controllers/README.md`` lists it per controller).
"""

from __future__ import annotations

import argparse
import json
import logging
import multiprocessing as mp
import os
import subprocess
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
COMMITTED = REPO / "results" / "runs"


def _train(name: str, out: str) -> dict:
    """Train one committed run with the ``agents`` on ``sys.path`` (in a fresh process)."""
    import torch

    torch.set_num_threads(1)
    logging.basicConfig(level=logging.INFO, format=f"%(levelname)s [{name}] %(message)s", force=True)
    from agents.experiment import RunSpec, run_training
    from agents.train import TrainConfig

    data = json.loads((COMMITTED / name / "config.json").read_text())["train"]
    try:  # the committed runs keep the seed scheme they ran with (code with seed schemes)
        from agents.train_config import saved_train_config

        cfg = saved_train_config(data)
    except ImportError:  # --code COMMIT: code from before the schemes
        cfg = TrainConfig.model_validate(data) if hasattr(TrainConfig, "model_validate") else TrainConfig(**data)
    return run_training(RunSpec(name, cfg, Path(out) / name))


def _train_all(names: list[str], out: Path, parallel: int) -> None:
    with ProcessPoolExecutor(parallel, mp_context=mp.get_context("spawn")) as pool:
        results = list(pool.map(_train, names, [str(out)] * len(names)))
    for name, result in zip(names, results, strict=True):
        committed = json.loads((COMMITTED / name / "done.json").read_text())["final"]
        diff = {k: (v, result["final"].get(k)) for k, v in committed.items() if result["final"].get(k) != v}
        print(f"{name}: {'same' if not diff else 'differs (committed, now): ' + repr(diff)}", flush=True)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("runs", nargs="+", help="committed runs, e.g. hard/ttc/seed_8")
    p.add_argument("--out", type=Path, default=Path("runs/retrain"), help="where the runs are trained")
    p.add_argument("--code", metavar="COMMIT", help="train with this commit's code (default: the current)")
    p.add_argument("--parallel", type=int, default=2)
    args = p.parse_args()
    for name in args.runs:
        if not (COMMITTED / name / "config.json").is_file():
            p.error(f"no committed run {name!r} (no {COMMITTED / name / 'config.json'})")
    out = args.out.resolve()
    if args.code is None:
        _train_all(args.runs, out, args.parallel)
        return
    with tempfile.TemporaryDirectory(prefix="ttc_sumo_code_") as tmp:
        tree = Path(tmp) / "code"
        subprocess.run(["git", "-C", str(REPO), "worktree", "add", "--detach", str(tree), args.code], check=True)
        try:
            env = {**os.environ, "PYTHONPATH": str(tree)}
            cmd = [sys.executable, __file__, *args.runs, "--out", str(out), "--parallel", str(args.parallel)]
            raise SystemExit(subprocess.run(cmd, env=env, cwd=tree).returncode)
        finally:
            subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force", str(tree)], check=False)


if __name__ == "__main__":
    main()
