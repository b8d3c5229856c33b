"""The paper's experiments: the ablation (Fig. 3/4) and the SCS threshold sweep (Fig. 6).

Runs go through a small :class:`Executor` interface; :class:`LocalExecutor` (a process
pool, one training run and one SUMO per process) is the default. A cluster backend on an
existing engine (e.g. Ray: ``ray.remote(run_training).remote(spec)``) only has to
implement ``map``. Every run lives in its own directory; a run with ``done.json`` is
skipped and an interrupted one resumes from its last checkpoint, so an experiment can be
stopped and started again at will.
"""

from __future__ import annotations

import csv
import json
import logging
import multiprocessing as mp
import os
import signal
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

import numpy as np

from agents.methods import METHODS, method_labels, method_order, paper_methods
from agents.provenance import provenance
from agents.seeds import HELDOUT_SEED, OFFSETS
from agents.statistics import mean_interval
from agents.train_config import TrainConfig, saved_train_config
from ttc_sumo.atomic_files import atomic_path
from ttc_sumo.envs.config import EnvConfig
from ttc_sumo.envs.metrics import EVAL_FIELDS, FINAL_FIELDS
from ttc_sumo.road.scenario import RewardWeights, load_scenario

if TYPE_CHECKING:
    from _typeshed import SupportsRichComparison

log = logging.getLogger(__name__)

TASK_TIMESTEPS = {"simple": 300_000, "hard": 500_000}
PLOT_METRICS = {"arrivals": "arrivals", "collisions": "collisions", "mean_speed": "velocity (m/s)"}
#: Final evaluations are seeded apart from training (``seed + k``) and from the periodic
#: evaluations (:data:`agents.train.EVAL_SEED_OFFSET`).
FINAL_EVAL_SEED_OFFSET = OFFSETS["final"]


def final_eval_seed(cfg: TrainConfig) -> int:
    """The first seed of a run's final evaluation (episode ``k``: this ``+ k``): the held-out
    suite's first episodes in the ``streams`` scheme (the same for every run and method), the run
    seed ``+ 20,000,000`` in ``offset``."""
    return HELDOUT_SEED if cfg.seed_scheme == "streams" else cfg.seed + FINAL_EVAL_SEED_OFFSET


@dataclass(frozen=True)
class RunSpec:
    """One training run and where it lives."""

    name: str
    config: TrainConfig
    out: Path
    final_eval_episodes: int = 20


class Executor(Protocol):
    def map(self, fn: Callable[[RunSpec], dict], specs: Iterable[RunSpec]) -> list[dict]:
        """Apply ``fn`` to every spec (in any order, in parallel); results in spec order."""


_stopping = False  # set in a worker process once the driver stopped it


def _worker_init() -> None:
    # Ctrl-C reaches the whole process group; the driver alone decides and then stops each
    # worker once (SIGTERM, raised as KeyboardInterrupt: the run saves a checkpoint and ends).
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _interrupt)


def _interrupt(signum: int, frame: object) -> None:
    global _stopping
    _stopping = True
    raise KeyboardInterrupt


def _run_unless_stopping(fn: Callable[[RunSpec], dict], spec: RunSpec) -> dict:
    """``fn(spec)`` in a worker, unless the driver stopped it (a run queued to the worker
    before the stop must not start)."""
    if _stopping:
        raise KeyboardInterrupt
    return fn(spec)


class LocalExecutor:
    """A pool of ``max_workers`` fresh processes (``spawn``: libsumo is per process).

    Interrupted (Ctrl-C), it cancels the runs not started, stops the running ones (each saves
    a checkpoint, see :func:`agents.train.train`), waits for them and raises
    ``KeyboardInterrupt``: running the experiment again resumes them."""

    def __init__(self, max_workers: int = 2) -> None:
        self.max_workers = max_workers

    def map(self, fn: Callable[[RunSpec], dict], specs: Iterable[RunSpec]) -> list[dict]:
        specs = list(specs)
        if self.max_workers <= 1:
            return [fn(s) for s in specs]
        pool = ProcessPoolExecutor(self.max_workers, mp_context=mp.get_context("spawn"), initializer=_worker_init)
        try:
            futures = [pool.submit(_run_unless_stopping, fn, s) for s in specs]
            return [f.result() for f in futures]
        except KeyboardInterrupt:
            for f in futures:
                f.cancel()
            # the pool has no public handle on its processes; _processes is stable since 3.2
            for proc in list(getattr(pool, "_processes", {}).values()):
                if proc.is_alive():
                    os.kill(proc.pid, signal.SIGTERM)
            raise
        finally:
            pool.shutdown(wait=True, cancel_futures=True)


class ReportOnly:
    """Runs nothing: rebuilds the CSVs and plots from the runs that exist."""

    def map(self, fn: Callable[[RunSpec], dict], specs: Iterable[RunSpec]) -> list[dict]:
        return []


def is_done(spec: RunSpec) -> bool:
    return (spec.out / "done.json").exists()


def run_training(spec: RunSpec) -> dict:
    """Train ``spec`` (resuming if it was interrupted), evaluate the final model, mark it done."""
    import torch

    torch.set_num_threads(1)
    # force: a pool worker trains several runs, each line names its own
    logging.basicConfig(level=logging.INFO, format=f"%(levelname)s [{spec.name}] %(message)s", force=True)
    if is_done(spec):
        return json.loads((spec.out / "done.json").read_text())
    from agents.evaluate import evaluate
    from agents.train import train

    started = time.time()
    resume = (spec.out / "config.json").exists()
    log.info("%s %s", "resuming" if resume else "starting", spec.name)
    model = train(spec.config, spec.out, resume=resume, progress=False)  # one line per run, not per evaluation
    cfg = saved_train_config(json.loads((spec.out / "config.json").read_text())["train"])  # as it ran
    final = evaluate(cfg.scenario, f"ppo:{model}", cfg.env, spec.final_eval_episodes, seed=final_eval_seed(cfg))
    stamp = provenance(started, command=f"ttc-sumo experiment: run {spec.name}")  # wall time: this session of it
    (spec.out / "final_eval.json").write_text(json.dumps(final.as_json() | {"provenance": stamp}, indent=2) + "\n")
    m = final.mean
    log.info(
        "done: arrivals %.2f, crashed AVs %.2f, missed %.2f, %.1f m/s (final evaluation, %d episodes)",
        m["arrivals"],
        m["collisions"],
        m["missed"],
        m["mean_speed"],
        spec.final_eval_episodes,
    )
    result = {"name": spec.name, "final": final.mean}
    (spec.out / "done.json").write_text(json.dumps(result, indent=2) + "\n")
    return result


def ablation_specs(
    task: str,
    seeds: int,
    root: Path,
    timesteps: int | None = None,
    methods: Sequence[str] | None = None,
    first_seed: int = 0,
    **overrides,
) -> list[RunSpec]:
    """The runs of ``methods`` (names of :data:`~agents.methods.METHODS`; default: the paper's)
    x ``seeds`` seeds from ``first_seed`` on ``task``."""
    methods = paper_methods() if methods is None else methods
    unknown = [m for m in methods if m not in METHODS]
    if unknown:
        raise ValueError(f"unknown method(s) {', '.join(unknown)}; choose from {', '.join(METHODS)}")
    specs = []
    for method in methods:
        m = METHODS.get(method)
        reward = None
        if m.reward:  # the task's weights with the method's on top
            reward = RewardWeights.model_validate({**load_scenario(task).reward.model_dump(), **m.reward})
        for seed in range(first_seed, first_seed + seeds):
            cfg = TrainConfig(
                scenario=task,
                env=m.env,
                reward=reward,
                timesteps=(timesteps or TASK_TIMESTEPS.get(task, 300_000)) * m.budget,
                seed=seed,
                n_workers=0,
                **overrides,
            )
            specs.append(RunSpec(f"{task}/{method}/seed_{seed}", cfg, root / task / method / f"seed_{seed}"))
    return specs


def threshold_specs(
    thresholds: list[float],
    root: Path,
    task: str = "hard",
    seeds: int = 1,
    timesteps: int | None = None,
    final_eval_episodes: int = 50,
    first_seed: int = 0,
    **overrides,
) -> list[RunSpec]:
    specs = []
    for t in thresholds:
        for seed in range(first_seed, first_seed + seeds):
            cfg = TrainConfig(
                scenario=task,
                env=EnvConfig(obs="ttc", safety="scs", ttc_threshold=t),
                timesteps=timesteps or TASK_TIMESTEPS.get(task, 500_000),
                seed=seed,
                n_workers=0,
                **overrides,
            )
            specs.append(
                RunSpec(
                    f"thresholds/{task}/t{t:g}/seed_{seed}",
                    cfg,
                    root / "thresholds" / task / f"t{t:g}" / f"seed_{seed}",
                    final_eval_episodes,
                )
            )
    return specs


def tidy_curves(specs: list[RunSpec], group: Callable[[RunSpec], str]) -> list[dict]:
    """One row per (run, evaluation): group, seed, timesteps and the evaluation means.

    Evaluations happen at the first update boundary past each ``eval_every`` mark, a few
    transitions later in some runs than in others; ``timesteps`` is that mark (so seeds
    line up for mean ± std) and ``timesteps_exact`` the true count.
    """
    read: list[tuple[RunSpec, dict[str, str]]] = []
    for s in specs:
        path = s.out / "metrics.csv"
        if path.exists():
            with path.open() as f:
                read += [(s, r) for r in csv.DictReader(f)]
    fields = _reported(EVAL_FIELDS, [r for _, r in read])
    return [
        {
            "group": group(s),
            "seed": s.config.seed,
            "timesteps": int(round(float(r["timesteps"]) / s.config.eval_every)) * s.config.eval_every,
            "timesteps_exact": int(float(r["timesteps"])),
            **{k: float(r.get(k, 0.0)) for k in fields},
        }
        for s, r in read
    ]


def _reported(fields: tuple[str, ...], records: list[dict]) -> list[str]:
    """The metrics some record has: runs that predate a metric (e.g. ``fallbacks``, which
    only the shield counts) leave it out of their files, and count 0 for it."""
    return [k for k in fields if any(k in r for r in records)]


def write_csv(rows: list[dict], path: Path) -> Path:
    """Write ``rows`` atomically (see :func:`ttc_sumo.atomic_files.atomic_path`)."""
    with atomic_path(path) as tmp, tmp.open("w", newline="") as f:
        if rows:
            fieldnames = list(dict.fromkeys(k for r in rows for k in r))
            w = csv.DictWriter(f, fieldnames=fieldnames, restval="")
            w.writeheader()
            w.writerows(rows)
    return path


def read_csv(path: Path) -> list[dict]:
    """The rows of a table written by :func:`write_csv` (none if it does not exist)."""
    if not path.is_file():
        return []
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


class ShrinkingTableError(ValueError):
    """A rebuilt table would hold fewer runs of a group than the existing one."""


def check_not_shrinking(path: Path, seeds: dict[str, int], force: bool = False) -> None:
    """Refuse (unless ``force``) to rebuild the final table at ``path`` with fewer runs of a
    group than it holds now: the committed 10-seed tables must not become 1-seed ones
    because an experiment ran where the runs directory lacks them."""
    if force:
        return
    shrunk = [
        f"{r['group']} {int(r['seeds'])} -> {seeds[r['group']]}"
        for r in read_csv(path)
        if r["group"] in seeds and seeds[r["group"]] < int(r["seeds"])
    ]
    if shrunk:
        raise ShrinkingTableError(
            f"{path} would be rebuilt from fewer runs ({', '.join(shrunk)} seeds); put the existing "
            "runs in --runs (e.g. cp -r results/runs/. runs/), choose another --results, or pass --force"
        )


def merge_rows(
    old: list[dict], new: list[dict], order: Callable[[str], SupportsRichComparison] | None = None
) -> list[dict]:
    """``new`` plus the rows of ``old`` whose group ``new`` does not have (a report adds to a
    table instead of replacing it), groups in ``order``."""
    groups = {r["group"] for r in new}
    rows = new + [r for r in old if r["group"] not in groups]
    if order is not None:
        rows = sorted(rows, key=lambda r: order(r["group"]))  # stable: keeps each group's row order
    return rows


def _pyplot():
    """matplotlib's pyplot on the file-only Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _curve(rows: list[dict], group: str, metric: str) -> tuple[list, np.ndarray, np.ndarray, np.ndarray, int]:
    """``group``'s timesteps marks, the mean over seeds of ``metric`` at each with its 95 %
    bootstrap interval over seeds (one seed: the point itself), and the most seeds at a mark."""
    mine = [r for r in rows if r["group"] == group]
    steps = sorted({r["timesteps"] for r in mine})
    seeds = [np.array([r[metric] for r in mine if r["timesteps"] == t], dtype=float) for t in steps]
    marks = np.array([mean_interval(v) for v in seeds]).reshape(-1, 3)
    return steps, marks[:, 0], marks[:, 1], marks[:, 2], max((v.size for v in seeds), default=0)


def plot_curves(rows: list[dict], out_dir: Path, prefix: str, labels: dict[str, str] | None = None) -> list[Path]:
    """One figure per metric: the mean over seeds against timesteps with its 95 % interval band
    (bootstrap over seeds, :func:`_curve`), one line per group."""
    plt = _pyplot()
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    groups = sorted({r["group"] for r in rows}, key=method_order)
    names = labels or method_labels()
    for metric, ylabel in PLOT_METRICS.items():
        fig, ax = plt.subplots(figsize=(6, 4))
        for g in groups:
            steps, mean, lo, hi, n = _curve(rows, g, metric)
            ax.plot(steps, mean, label=f"{names.get(g, g)} (n={n})")
            ax.fill_between(steps, lo, hi, alpha=0.2)
        ax.set_xlabel("timesteps")
        ax.set_ylabel(ylabel)
        ax.set_title(f"{prefix}: {ylabel}")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        path = out_dir / f"{prefix}_{metric}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def final_table(specs: list[RunSpec], group: Callable[[RunSpec], str]) -> list[dict]:
    """Mean ± std over seeds of each run's final evaluation."""
    by: dict[str, list[dict]] = {}
    for s in specs:
        done = s.out / "done.json"
        if done.exists():
            by.setdefault(group(s), []).append(json.loads(done.read_text())["final"])
    rows = []
    fields = _reported(FINAL_FIELDS, [f for finals in by.values() for f in finals])
    for g, finals in by.items():
        row: dict = {"group": g, "seeds": len(finals)}
        for k in fields:
            vals = [f.get(k, 0.0) for f in finals]
            row[k] = float(np.mean(vals))
            row[f"{k}_std"] = float(np.std(vals))
        rows.append(row)
    return rows


def plot_thresholds(specs: list[RunSpec], path: Path) -> Path:
    """Fig. 6: collisions per episode of each threshold's controller (box over episodes)."""
    plt = _pyplot()
    data: dict[float, list[float]] = {}
    for s in specs:
        fe = s.out / "final_eval.json"
        if fe.exists():
            eps = json.loads(fe.read_text())["episodes"]
            data.setdefault(s.config.ttc_threshold, []).extend(e["collisions"] for e in eps)
    ts = sorted(data)
    fig, ax = plt.subplots(figsize=(6, 4))
    if ts:
        ax.boxplot([data[t] for t in ts], positions=range(len(ts)), showmeans=True)
        ax.set_xticks(range(len(ts)), [f"{t:g} s" for t in ts])
    ax.set_xlabel("SCS time threshold")
    ax.set_ylabel("collisions per episode")
    ax.set_title("Collision evaluation with different thresholds")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def run_ablation(
    task: str, seeds: int, root: Path, results: Path, executor: Executor, force: bool = False, **kw
) -> dict[str, Path]:
    """Train what is missing of the requested methods and seeds, then rebuild the tables and
    plots from every run of every method found under ``root/task``, merged with the existing
    tables: a method without runs keeps its rows, and a method's rows are never rebuilt from
    fewer runs than the table has (checked before training; ``force`` allows it)."""
    specs = ablation_specs(task, seeds, root, **kw)
    group = lambda s: s.out.parent.name  # noqa: E731  (the method)
    final_path, curves_path = results / f"ablation_{task}_final.csv", results / f"ablation_{task}.csv"
    check_not_shrinking(final_path, _run_counts([*discover_ablation_runs(root, task), *specs], group), force)
    todo = [s for s in specs if not is_done(s)]
    log.info("ablation %s: %d runs, %d to do", task, len(specs), len(todo))
    executor.map(run_training, todo)
    found = discover_ablation_runs(root, task)
    check_not_shrinking(final_path, _run_counts([s for s in found if is_done(s)], group), force)
    curve_rows = merge_rows(read_csv(curves_path), tidy_curves(found, group), method_order)
    final_rows = merge_rows(read_csv(final_path), final_table(found, group), method_order)
    curves = write_csv(curve_rows, curves_path)
    final = write_csv(final_rows, final_path)
    plots = plot_curves(_numeric(curve_rows), results, f"ablation_{task}")
    return {"curves": curves, "final": final, **{p.stem: p for p in plots}}


def _run_counts(specs: Iterable[RunSpec], group: Callable[[RunSpec], str]) -> dict[str, int]:
    """Runs per group (each run directory once)."""
    dirs: dict[str, set[Path]] = {}
    for s in specs:
        dirs.setdefault(group(s), set()).add(s.out.resolve())
    return {g: len(d) for g, d in dirs.items()}


def _numeric(rows: list[dict]) -> list[dict]:
    """Curve rows read back from CSV (strings) as numbers, for plotting."""
    return [{k: (v if k in ("group", "run") else float(v or 0.0)) for k, v in r.items()} for r in rows]


def discover_ablation_runs(root: Path, task: str) -> list[RunSpec]:
    """Every run of a known method under ``root/task/<method>/seed_<k>`` (with its config as
    saved), in :data:`~agents.methods.METHODS` order, then by seed."""
    specs = []
    for method in METHODS:
        seeds = (root / task / method).glob("seed_*/config.json")
        for cfg_path in sorted(seeds, key=lambda p: int(p.parent.name.removeprefix("seed_"))):
            cfg = saved_train_config(json.loads(cfg_path.read_text())["train"])
            specs.append(RunSpec(f"{task}/{method}/{cfg_path.parent.name}", cfg, cfg_path.parent))
    return specs


def run_thresholds(
    thresholds: list[float], root: Path, results: Path, executor: Executor, force: bool = False, **kw
) -> dict[str, Path]:
    """Train the sweep's missing runs, then rebuild its tables (merged and guarded as in
    :func:`run_ablation`) and its figure (from the runs of this sweep)."""
    specs = threshold_specs(thresholds, root, **kw)
    group = lambda s: f"t{s.config.ttc_threshold:g}"  # noqa: E731
    final_path, curves_path = results / "thresholds_final.csv", results / "thresholds.csv"
    check_not_shrinking(final_path, _run_counts(specs, group), force)
    todo = [s for s in specs if not is_done(s)]
    log.info("thresholds: %d runs, %d to do", len(specs), len(todo))
    executor.map(run_training, todo)
    check_not_shrinking(final_path, _run_counts([s for s in specs if is_done(s)], group), force)
    by_threshold = lambda g: float(g[1:])  # noqa: E731
    final = write_csv(merge_rows(read_csv(final_path), final_table(specs, group), by_threshold), final_path)
    curves = write_csv(merge_rows(read_csv(curves_path), tidy_curves(specs, group), by_threshold), curves_path)
    fig = plot_thresholds(specs, results / "thresholds_collisions.png")
    return {"final": final, "curves": curves, "figure": fig}
