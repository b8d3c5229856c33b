"""The held-out evaluation suite: a fixed set of episodes per shipped scenario that no training or
selection ever sees, the same for every method, run and policy, so results are compared on paired
episodes.

Episode ``k`` of the suite is seeded ``HELDOUT_SEED + k`` (``k < HELDOUT_EPISODES`` by default,
at most :data:`MAX_EPISODES`). Every other stream of the package stays below it: training episodes
``seed + k``, periodic evaluations ``seed + 10,000,000 + k``, final evaluations
``seed + 20,000,000 + k`` in runs of the ``offset`` seed scheme (run seeds below
:data:`agents.train_config.MAX_RUN_SEED`, fewer than 10,000,000 episodes per stream;
:func:`check_disjoint` proves the arithmetic), below :data:`agents.seeds.SEED_LIMIT` by
construction in the ``streams`` scheme, whose final evaluations are the suite's first episodes
(:mod:`agents.seeds`); the stress suite from 7,000,000 and the braking runs from 7,500,000.

    ttc-sumo heldout --scenario hard --policy ppo:results/controllers/hard_ttc_goal_shield.zip --out DIR

writes ``DIR/episodes.csv`` (a row per episode, as it comes; resumable), ``DIR/summary.json``
(means with 95 % bootstrap intervals, crashed AVs with their exact bound) and ``summary.md``, each
with its provenance (:mod:`agents.provenance`); ``--against DIR2`` adds the paired differences. A
summary made again without new episodes (e.g. paired anew) keeps the episodes' own provenance as
``episodes_provenance``.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from agents import stress
from agents.model_files import model_config
from agents.provenance import provenance
from agents.seeds import HELDOUT_SEED, OFFSETS
from agents.statistics import binomial_upper, mean_interval, paired_difference, percent
from ttc_sumo.atomic_files import atomic_path

HELDOUT_EPISODES = 500
MAX_EPISODES = 100_000
#: The metrics a held-out summary gives a mean and an interval of.
METRICS = ("arrivals", "collisions", "missed", "barrier", "timeouts", "mean_speed", "interventions", "fallbacks")


def check_disjoint(max_run_seed: int, episodes_per_stream: int = 10_000_000) -> bool:
    """True when every training/periodic/final-evaluation seed of a run seeded below
    ``max_run_seed`` stays below the suite's first seed."""
    highest = max_run_seed - 1 + max(OFFSETS.values()) + episodes_per_stream - 1
    return highest < HELDOUT_SEED


def tasks(scenario: str, policy: str, config_json: str, layer: str, episodes: int) -> list[stress.Task]:
    """The suite's episodes of one policy under one env config, in the stress suite's chunks."""
    if not 1 <= episodes <= MAX_EPISODES:
        raise ValueError(f"--episodes {episodes}: the held-out suite has 1 to {MAX_EPISODES} episodes")
    variant = stress.Variant(f"{scenario}/base", scenario)
    return [
        stress.Task(variant, layer, policy, min(stress.CHUNK, episodes - off), HELDOUT_SEED + off, config_json)
        for off in range(0, episodes, stress.CHUNK)
    ]


def summarise(rows: list[dict[str, Any]], n_avs: int) -> dict[str, Any]:
    """Means with 95 % bootstrap intervals; crashed AVs as a total with the exact 95 % upper bound
    of their rate per AV-episode."""
    ok = [r for r in rows if r["status"] == "ok"]
    if not ok:
        return {"episodes": 0, "status": rows[0]["status"] if rows else "no episodes"}
    out: dict[str, Any] = {"episodes": len(ok), "status": "ok"}
    for m in METRICS:
        mean, lo, hi = mean_interval(np.array([float(r[m]) for r in ok]))
        out[m] = {"mean": mean, "lo": lo, "hi": hi}
    crashed = int(sum(float(r["collisions"]) for r in ok))
    out["crashed_avs"] = {
        "total": crashed,
        "av_episodes": len(ok) * n_avs,
        "rate_upper95": binomial_upper(crashed, len(ok) * n_avs),
    }
    out["invariant_violations"] = int(sum(float(r.get("invariant_violations") or 0) for r in ok))
    return out


def paired(rows: list[dict[str, Any]], other: list[dict[str, Any]]) -> dict[str, Any]:
    """``rows - other`` per metric over the episodes (seeds) both evaluated: pairs, mean, interval."""

    def by_seed(rs: list[dict[str, Any]], m: str) -> dict[int, float]:
        return {int(float(r["seed"])): float(r[m]) for r in rs if r["status"] == "ok"}

    out: dict[str, Any] = {}
    for m in METRICS:
        n, d, lo, hi = paired_difference(by_seed(rows, m), by_seed(other, m))
        out[m] = {"pairs": n, "diff": d, "lo": lo, "hi": hi}
    return out


def _other(against: Path, variant: str) -> list[dict[str, Any]]:
    """The one evaluation in ``against`` on the same scenario (refused if there is none or several)."""
    path = against / "episodes.csv"
    if not path.is_file():
        raise ValueError(f"--against {against}: no episodes.csv there (a ttc-sumo heldout output directory)")
    rows = [r for r in stress.read_rows(path) if r["variant"] == variant]
    groups = {(r["layer"], r["policy"]) for r in rows}
    if len(groups) != 1:
        found = (
            "none" if not groups else f"{len(groups)}: " + ", ".join(f"{p} under {lay}" for lay, p in sorted(groups))
        )
        raise ValueError(f"--against {against}: needs one evaluation on {variant}, found {found}")
    return rows


def markdown(label: str, summary: dict[str, Any], diff: dict[str, Any] | None = None, against: str = "") -> str:
    if summary["status"] != "ok":
        return f"{label}: {summary['status']}\n"
    c = summary["crashed_avs"]
    lines = [
        f"**{label}**, {summary['episodes']} held-out episodes (seeds {HELDOUT_SEED}+): crashed AVs "
        f"{c['total']} in {c['av_episodes']} AV-episodes (≤ {percent(c['rate_upper95'])} at 95 %), "
        f"invariant violations {summary['invariant_violations']}",
        "",
        "| metric | mean | 95 % CI |" + (f" paired difference vs {against} (95 % CI) |" if diff else ""),
        "|---|---|---|" + ("---|" if diff else ""),
    ]
    for m in METRICS:
        s = summary[m]
        row = f"| {m} | {s['mean']:.3f} | {s['lo']:.3f}–{s['hi']:.3f} |"
        if diff:
            d = diff[m]
            row += f" {d['diff']:+.3f} ({d['lo']:+.3f} to {d['hi']:+.3f}; {d['pairs']} pairs) |"
        lines.append(row)
    return "\n".join(lines) + "\n"


def evaluate(
    scenario: str,
    policy: str,
    config_json: str,
    layer: str,
    out: Path,
    episodes: int = HELDOUT_EPISODES,
    workers: int = 2,
    against: Path | None = None,
    progress: bool = True,
    argv: list[str] | None = None,
) -> dict[str, Any]:
    """Run (or resume) the suite for one policy into ``out``; write the summary files; the summary."""
    started = time.time()
    todo = tasks(scenario, policy, config_json, layer, episodes)
    previous = _finished_summary(out, todo)
    if against is None and previous is not None:
        return previous  # nothing new: the summary (and its provenance) stands
    keys = {t.key[:3] for t in todo}
    rows = [
        r
        for r in stress.run_suite(todo, out / "episodes.csv", workers, progress)
        if (r["variant"], r["layer"], r["policy"]) in keys
    ]
    summary = summarise(rows, todo[0].variant.scenario().n_avs)
    result: dict[str, Any] = {
        "scenario": scenario,
        "policy": policy,
        "config": json.loads(config_json),
        "suite_seed": HELDOUT_SEED,
        **summary,
        **_training(policy),
        "provenance": provenance(started, argv),
    }
    if previous is not None:  # re-summarised (e.g. paired anew): the episodes' own stamp stays
        result["episodes_provenance"] = previous.get("episodes_provenance", previous["provenance"])
    diff = None
    if against is not None:
        diff = paired(rows, _other(against, todo[0].variant.name))
        result["against"] = {"dir": str(against), "paired": diff}
    _write(out, result, markdown(f"{scenario}, {policy}, {layer}", summary, diff, str(against or "")))
    return result


def _training(policy: str) -> dict[str, Any]:
    """``{"training": {"seed", "sessions"}}`` of a model or controller that records them (its
    run's seed and train sessions: was it resumed, at which commits, on which CPUs); else ``{}``."""
    if not policy.startswith("ppo:"):
        return {}
    cfg = model_config(policy[4:]) or {}
    if "sessions" not in cfg:  # trained before runs recorded their sessions
        return {}
    return {"training": {"seed": cfg.get("train", {}).get("seed"), "sessions": cfg["sessions"]}}


def is_finished(out: Path) -> bool:
    """Whether ``out`` holds a complete evaluation (an evaluation under way is not)."""
    summary = out / "summary.json"
    return summary.is_file() and json.loads(summary.read_text()).get("status") == "ok"


def episode_columns(out: Path, keys: tuple[str, ...]) -> dict[str, np.ndarray]:
    """Columns ``keys`` of the episodes of ``out``'s ``episodes.csv`` that ran (status ok)."""
    rows = [r for r in stress.read_rows(out / "episodes.csv") if r["status"] == "ok"]
    return {k: np.array([float(r[k] or 0) for r in rows]) for k in keys}


def _finished_summary(out: Path, todo: list[stress.Task]) -> dict[str, Any] | None:
    """The summary of ``out`` if every episode of ``todo`` is in it already, else None."""
    done = out / "summary.json"
    if not done.is_file() or stress.pending(todo, stress.read_rows(out / "episodes.csv")):
        return None
    return dict(json.loads(done.read_text()))


def _write(out: Path, result: dict[str, Any], text: str) -> None:
    with atomic_path(out / "summary.json") as tmp:
        tmp.write_text(json.dumps(result, indent=1) + "\n")
    with atomic_path(out / "summary.md") as tmp:
        tmp.write_text(text)
