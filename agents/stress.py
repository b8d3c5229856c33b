"""The stress suite: schema-valid variants of the shipped scenarios, run under every safety layer.

:func:`variants` generates the variants (each a shipped base scenario with some fields changed:
traffic density up to what fits, IDM, driver imperfection, speed factor, AV and background
braking, short lanes, obstacle placement, decision period, SUMO step, spawn, V2V loss and delay,
the background drivers' lane changing).
:func:`run_suite` runs every (variant, layer, policy) for a number of episodes, in worker
processes, and appends one row per episode to a CSV as results come (rewritten atomically;
resumable: a rerun skips what the CSV has). :func:`summarise` turns the rows into a table with
confidence bounds, :func:`plot_curves` into the robustness curves (crashes and arrivals against
density, sigma and V2V loss). A variant whose env refuses to start (the scenario is rejected at
load, with one line saying why) is a row of its own with that reason.

    ttc-sumo stress --episodes 50 --out stress/      # the whole suite (see the CLI's --help)
"""

from __future__ import annotations

import csv
import logging
import math
import multiprocessing as mp
from collections.abc import Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from agents.statistics import binomial_upper, mean_interval, percent
from ttc_sumo.atomic_files import atomic_path
from ttc_sumo.envs.metrics import METRIC_FIELDS
from ttc_sumo.road.data import shipped_dir
from ttc_sumo.road.scenario import Scenario, scenario_from_dict

log = logging.getLogger(__name__)

LAYERS = ("none", "scs", "sumo", "shield")
POLICIES = ("random", "idle")
#: Per-episode columns of the CSV besides the metrics.
KEYS = ("variant", "base", "layer", "policy", "seed", "status")


@dataclass(frozen=True)
class Variant:
    """A shipped ``base`` scenario with ``overrides`` (nested mappings merged into its fields).

    ``axis``/``x``: the robustness curve it is a point of (``density``: background vehicles,
    ``sigma``, ``v2v_loss``), if any.
    """

    name: str
    base: str
    overrides: dict[str, Any] = field(default_factory=dict)
    axis: str = ""
    x: float = math.nan

    def scenario(self) -> Scenario:
        """The variant as a validated scenario (:class:`~ttc_sumo.road.scenario.ScenarioError` if not)."""
        with (shipped_dir("scenarios") / f"{self.base}.yaml").open() as f:
            data = yaml.safe_load(f)
        return scenario_from_dict(_merged(data, {"name": self.name, **self.overrides}), source=f"variant {self.name}")


def _merged(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merged(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def variants() -> list[Variant]:
    """Every variant of the suite (names are unique): the shipped scenarios as they are
    (``<name>/base``), then the changed ones."""
    out: list[Variant] = [Variant(f"{base}/base", base) for base in ("hard", "simple", "single")]
    for base, n_av in (("hard", (5, 3)), ("simple", (2, 2))):
        out += _density(base, n_av)
        out += [
            Variant(f"{base}/sigma_{s}", base, {"environmental": {"sigma": s}}, "sigma", s) for s in (0.0, 0.5, 1.0)
        ]
        out += [Variant(f"{base}/v2v_loss_{p}", base, {"v2v": {"loss": p}}, "v2v_loss", p) for p in (0.1, 0.3, 0.5)]
        out += _one_offs(base)
    out.append(  # the dense IDM case of the guarantee issue
        Variant(
            "hard/dense_idm",
            "hard",
            {
                "environmental": {"main": 33, "ramp": 10, "model": "idm", "sigma": 1.0, "speed_factor": 1.2},
                "autonomous": {"main": 5, "ramp": 3},
            },
        )
    )
    return out


def _density(base: str, n_av: tuple[int, int]) -> list[Variant]:
    """Background traffic from none to what fits on the start edges (spawn.min_spacing 15 m)."""
    sc = Variant(base, base).scenario()
    room_main = 2 * (int((sc.network.upstream_length - 2 * sc.spawn.margin) // sc.spawn.min_spacing) + 1) - n_av[0]
    room_ramp = int((sc.network.ramp_length - 2 * sc.spawn.margin) // sc.spawn.min_spacing) + 1 - n_av[1]
    out = []
    for frac in (0.0, 0.25, 0.5, 0.75, 1.0):
        main, ramp = round(frac * room_main), round(frac * room_ramp)
        out.append(
            Variant(
                f"{base}/density_{main + ramp}",
                base,
                {"environmental": {"main": main, "ramp": ramp}},
                "density",
                main + ramp,
            )
        )
    return out


def _one_offs(base: str) -> list[Variant]:
    v: list[tuple[str, dict[str, Any]]] = [
        ("idm", {"environmental": {"model": "idm"}}),
        ("speed_factor_0.8", {"environmental": {"speed_factor": 0.8}}),
        ("speed_factor_1.2", {"environmental": {"speed_factor": 1.2}}),
        ("av_decel_2", {"autonomous": {"vehicle": {"decel": 2.0}}}),
        ("av_decel_1", {"autonomous": {"vehicle": {"decel": 1.0}}}),
        ("env_decel_2.5", {"environmental": {"vehicle": {"decel": 2.5}}}),
        ("env_emergency_12", {"environmental": {"vehicle": {"emergency_decel": 12.0}}}),
        ("accel_lane_60", {"network": {"accel_length": 60.0}}),
        ("accel_lane_40", {"network": {"accel_length": 40.0}}),
        ("decel_lane_60", {"network": {"decel_length": 60.0}}),
        ("obstacle_left_lane", {"obstacles": [{"lane": 1, "position": 150.0}]}),
        ("obstacle_at_merge", {"obstacles": [{"lane": 0, "position": 10.0}]}),
        ("obstacle_before_exit", {"obstacles": [{"lane": 0, "position": 295.0}]}),
        ("two_obstacles", {"obstacles": [{"lane": 0, "position": 80.0}, {"lane": 1, "position": 220.0}]}),
        ("decision_0.5", {"decision_period": 0.5}),
        ("decision_2", {"decision_period": 2.0}),
        ("step_0.05", {"step_length": 0.05}),
        ("step_0.2", {"step_length": 0.2}),
        ("tight_spawn", {"spawn": {"min_spacing": 6.0}}),
        ("fast_spawn", {"spawn": {"main_speed": 33.0, "ramp_speed": 30.0}}),
        ("v2v_delay_1", {"v2v": {"delay": 1}}),
        ("v2v_delay_2_loss_0.1", {"v2v": {"delay": 2, "loss": 0.1}}),
        # background drivers that cut in on gaps a third of SUMO's secure gap, and ones that never
        # slow down or move over for a merging car
        ("lc_assertive_3", {"environmental": {"lane_change": {"assertive": 3.0}}}),
        ("lc_uncooperative", {"environmental": {"lane_change": {"cooperative": 0.0, "cooperative_speed": 0.0}}}),
    ]
    return [Variant(f"{base}/{name}", base, over) for name, over in v]


# -- running --------------------------------------------------------------------------


#: Episodes per task at most: a task's rows are written when it finishes, so an interrupted
#: run loses at most this many episodes per worker.
CHUNK = 50


@dataclass(frozen=True)
class Task:
    """``episodes`` episodes of one variant, layer and policy, seeded ``seed + k``."""

    variant: Variant
    layer: str
    policy: str
    episodes: int
    seed: int
    #: The env's whole config (EnvConfig JSON) when given: the held-out evaluation's; else the
    #: stress suite's (``layer`` and the policy's observation, every other option at its default).
    config: str = ""

    @property
    def key(self) -> tuple[str, str, str, int]:
        return (self.variant.name, self.layer, self.policy, self.seed)


def tasks(
    vs: Iterable[Variant], layers: Iterable[str], policies: Iterable[str], episodes: int, seed: int
) -> list[Task]:
    """Every combination, in chunks of at most :data:`CHUNK` episodes (seeds ``seed``,
    ``seed + CHUNK``, ...); a layer wrapping a policy's actions is skipped for the ``sumo`` policy."""
    return [
        Task(v, layer, pol, min(CHUNK, episodes - off), seed + off)
        for v in vs
        for layer in layers
        for pol in policies
        if not (pol == "sumo" and layer != "none")
        for off in range(0, episodes, CHUNK)
    ]


def run_task(task: Task) -> list[dict[str, Any]]:
    """The task's rows (in a worker: one env, one SUMO)."""
    import torch

    torch.set_num_threads(1)
    from agents.evaluate import run_episodes
    from agents.reference import make_policy
    from ttc_sumo.envs.ramp_merge import RampMergeEnv

    base = {"variant": task.variant.name, "base": task.variant.base, "layer": task.layer, "policy": task.policy}
    try:
        pol = make_policy(task.policy)
        if task.config:
            from ttc_sumo.envs.config import EnvConfig

            config = EnvConfig.model_validate_json(task.config)
            env = RampMergeEnv(task.variant.scenario(), config, av_driver=pol.av_driver)
        else:
            own = _policy_options(task.policy)
            env = RampMergeEnv(task.variant.scenario(), safety=task.layer, av_driver=pol.av_driver, **own)
    except ValueError as exc:  # ScenarioError and the env's refusals are ValueErrors
        return [{**base, "seed": task.seed, "status": f"rejected: {exc}"}]
    try:
        rows = []
        for k, (m, violations) in enumerate(_episodes(env, pol, task, run_episodes)):
            rows.append({**base, "seed": task.seed + k, "status": "ok", **m, "violation_causes": violations})
        return rows
    finally:
        env.close()


def _policy_options(policy: str) -> dict[str, Any]:
    """The env options a policy brings to the stress suite: a ``ppo:`` model's observation and
    target speeds (what its actions mean), else the TTC grid."""
    if policy.startswith("ppo:"):
        from agents.model_files import model_config

        env = (model_config(policy[4:]) or {}).get("train", {}).get("env", {})
        return {"obs": str(env.get("obs", "ttc")), "target_speeds": env.get("target_speeds")}
    return {"obs": "ttc"}


def _episodes(env: Any, pol: Any, task: Task, run_episodes: Any) -> Iterator[tuple[dict[str, Any], str]]:
    for k in range(task.episodes):
        (m,) = run_episodes(env, pol, 1, task.seed + k)
        sup = env._episode.supervision
        yield m, " ".join(sorted(v.cause for v in sup.violations))


def run_suite(todo: list[Task], csv_path: Path, workers: int = 2, progress: bool = False) -> list[dict[str, Any]]:
    """Run the tasks not yet in ``csv_path`` (appending their rows as they finish); all rows.
    ``progress``: a progress bar of episodes on stderr (a terminal's only)."""
    import sys

    from tqdm import tqdm

    rows = read_rows(csv_path)
    left = pending(todo, rows)
    log.info("%d tasks (%d done before)", len(left), len(todo) - len(left))
    if not left:
        return rows
    total = sum(t.episodes for t in left)
    bar = tqdm(total=total, unit="episode", disable=not (progress and sys.stderr.isatty()))
    with bar, ProcessPoolExecutor(max(workers, 1), mp_context=mp.get_context("spawn")) as pool:
        futures = {pool.submit(run_task, t): t for t in left}
        for f in as_completed(futures):
            rows += f.result()
            write_rows(rows, csv_path)
            bar.update(futures[f].episodes)
    return rows


def pending(todo: list[Task], rows: list[dict[str, Any]]) -> list[Task]:
    """The tasks without rows yet (a task's rows are written together: its first seed tells)."""
    done = {(r["variant"], r["layer"], r["policy"], int(r["seed"])) for r in rows}
    return [t for t in todo if t.key not in done]


def read_rows(path: Path) -> list[dict[str, Any]]:
    if not path.exists():
        return []
    with path.open() as f:
        return [_parsed(r) for r in csv.DictReader(f)]


def _parsed(r: dict[str, str]) -> dict[str, Any]:
    out: dict[str, Any] = dict(r)
    for k in (*METRIC_FIELDS, "seed"):
        if r.get(k) not in (None, ""):
            out[k] = float(r[k])
    return out


def write_rows(rows: list[dict[str, Any]], path: Path) -> None:
    cols = [*KEYS, *METRIC_FIELDS, "violation_causes"]
    ordered = sorted(rows, key=lambda r: (r["variant"], r["layer"], r["policy"], float(r["seed"])))
    with atomic_path(path) as tmp, tmp.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols, extrasaction="ignore")
        w.writeheader()
        w.writerows(ordered)


# -- statistics -------------------------------------------------------------------------


def summarise(rows: list[dict[str, Any]], n_avs: dict[str, int]) -> list[dict[str, Any]]:
    """One row per (variant, layer, policy): episodes, crashed AVs (total, per episode, the exact
    95 % upper bound per AV-episode), invariant violations (total, causes), arrivals and speed
    (mean with a 95 % bootstrap interval), timeouts; a rejected one with its reason."""
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["variant"], r["layer"], r["policy"]), []).append(r)
    out = []
    for (variant, layer, policy), rs in sorted(groups.items()):
        ok = [r for r in rs if r["status"] == "ok"]
        head = {"variant": variant, "layer": layer, "policy": policy, "episodes": len(ok)}
        if not ok:
            out.append({**head, "status": rs[0]["status"]})
            continue
        out.append({**head, "status": "ok", **_stats(ok, n_avs.get(variant, 1))})
    return out


def _stats(ok: list[dict[str, Any]], n_av: int) -> dict[str, Any]:
    crashed = int(sum(r["collisions"] for r in ok))
    arrivals = mean_interval(np.array([r["arrivals"] for r in ok]))
    speed = mean_interval(np.array([r["mean_speed"] for r in ok]))
    causes: dict[str, int] = {}
    for r in ok:
        for c in str(r.get("violation_causes") or "").split():
            causes[c] = causes.get(c, 0) + 1
    return {
        "crashed_avs": crashed,
        "crashed_per_episode": crashed / len(ok),
        "crash_rate_upper95": binomial_upper(crashed, len(ok) * n_av),
        "violations": int(sum(r.get("invariant_violations", 0) for r in ok)),
        "violation_causes": " ".join(f"{c}:{n}" for c, n in sorted(causes.items())),
        "arrivals": arrivals[0],
        "arrivals_lo": arrivals[1],
        "arrivals_hi": arrivals[2],
        "mean_speed": speed[0],
        "speed_lo": speed[1],
        "speed_hi": speed[2],
        "timeouts": float(np.mean([r["timeouts"] for r in ok])),
    }


def markdown(summary: list[dict[str, Any]]) -> str:
    """The summary as a markdown table."""
    head = (
        "| variant | layer | policy | episodes | crashed AVs (≤ rate, 95 %) | violations | arrivals (95 % CI) | speed "
        "| timeouts |"
    )
    lines = [head, "|---|---|---|---|---|---|---|---|---|"]
    for s in summary:
        if s["status"] != "ok":
            lines.append(f"| {s['variant']} | {s['layer']} | {s['policy']} | 0 | {s['status']} | | | | |")
            continue
        lines.append(
            f"| {s['variant']} | {s['layer']} | {s['policy']} | {s['episodes']} | "
            f"{s['crashed_avs']} (≤ {percent(s['crash_rate_upper95'])}) | {s['violations']} | "
            f"{s['arrivals']:.2f} ({s['arrivals_lo']:.2f}–{s['arrivals_hi']:.2f}) | {s['mean_speed']:.1f} | "
            f"{s['timeouts']:.2f} |"
        )
    return "\n".join(lines) + "\n"


def plot_curves(summary: list[dict[str, Any]], vs: list[Variant], path: Path, policy: str = "random") -> Path | None:
    """Crashed AVs per episode and arrivals (95 % interval bands) against each axis of the suite
    (density, sigma, V2V loss), one line per layer, for ``policy``; two rows of panels per base."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    by = {(s["variant"], s["layer"]): s for s in summary if s["policy"] == policy and s["status"] == "ok"}
    curves = _curves(vs)
    if not curves or not by:
        return None
    bases, axes_of = sorted({b for b, _ in curves}), sorted({a for _, a in curves})
    size = (4.2 * len(axes_of), 6.0 * len(bases))
    fig, grid = plt.subplots(2 * len(bases), len(axes_of), figsize=size, squeeze=False)
    for (base, axis), points in curves.items():
        b, a = bases.index(base), axes_of.index(axis)
        _panels(grid[2 * b][a], grid[2 * b + 1][a], points, by)
        grid[2 * b][a].set(title=f"{base}: {axis}", ylabel="crashed AVs / episode")
        grid[2 * b + 1][a].set(xlabel=axis.replace("_", " "), ylabel="arrivals / episode")
    grid[0][0].legend(fontsize=8)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return path


def _curves(vs: list[Variant]) -> dict[tuple[str, str], list[tuple[float, str]]]:
    """(base, axis) -> its points (x, variant name), sorted."""
    out: dict[tuple[str, str], list[tuple[float, str]]] = {}
    names = {v.name for v in vs}
    for v in vs:
        if v.axis:
            out.setdefault((v.base, v.axis), []).append((v.x, v.name))
    for (base, axis), points in out.items():
        if axis == "v2v_loss" and f"{base}/base" in names:  # the shipped channel is perfect: loss 0
            points.append((0.0, f"{base}/base"))
    return {k: sorted(p) for k, p in out.items()}


def _panels(crashes: Any, arrivals: Any, points: list[tuple[float, str]], by: dict) -> None:
    """One axis's lines, a line per layer: crashed AVs, and arrivals with their interval band."""
    for layer in LAYERS:
        rows = [(x, by[(name, layer)]) for x, name in points if (name, layer) in by]
        if not rows:
            continue
        x = [p for p, _ in rows]
        colour = f"C{LAYERS.index(layer)}"  # a layer keeps its colour in every panel
        crashes.plot(x, [r["crashed_per_episode"] for _, r in rows], marker="o", label=layer, color=colour)
        arrivals.plot(x, [r["arrivals"] for _, r in rows], marker="o", label=layer, color=colour)
        lo, hi = [r["arrivals_lo"] for _, r in rows], [r["arrivals_hi"] for _, r in rows]
        arrivals.fill_between(x, lo, hi, alpha=0.2, color=colour)


def select(vs: list[Variant], patterns: list[str] | None) -> list[Variant]:
    """The variants whose names match any of the shell-style ``patterns`` (all without)."""
    from fnmatch import fnmatch

    if not patterns:
        return vs
    out = [v for v in vs if any(fnmatch(v.name, p) for p in patterns)]
    if not out:
        raise ValueError(f"no variant matches {' '.join(patterns)} (ttc-sumo stress --list shows them)")
    return out


def _n_avs(names: set[str], vs: list[Variant]) -> dict[str, int]:
    """AVs per episode of each variant named (1 for one the env rejects, whose rows have no
    episodes); a name neither in ``vs`` nor in today's :func:`variants` is an error."""
    known = {v.name: v for v in variants()} | {v.name: v for v in vs}
    if missing := sorted(names - known.keys()):
        raise ValueError(f"episodes.csv has rows of variants the suite no longer has: {', '.join(missing)}")
    out = {}
    for name in names:
        try:
            out[name] = known[name].scenario().n_avs
        except ValueError:
            out[name] = 1
    return out


def write_outputs(rows: list[dict[str, Any]], vs: list[Variant], out: Path) -> dict[str, Path]:
    """``summary.csv``, ``summary.md`` and ``curves.png`` of ``rows`` in ``out`` (atomically).

    ``rows`` may hold variants an earlier command ran into ``out`` besides ``vs``: each row's
    AV count (the crash bound's denominator) comes from its own variant."""
    summary = summarise(rows, _n_avs({r["variant"] for r in rows}, vs))
    paths = {"summary_csv": out / "summary.csv", "summary_md": out / "summary.md"}
    cols = sorted({k for s in summary for k in s}, key=lambda k: (k not in ("variant", "layer", "policy"), k))
    with atomic_path(paths["summary_csv"]) as tmp, tmp.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols)
        w.writeheader()
        w.writerows(summary)
    with atomic_path(paths["summary_md"]) as tmp:
        tmp.write_text(markdown(summary))
    curves = plot_curves(summary, vs, out / "curves.png")
    if curves is not None:
        paths["curves"] = curves
    return paths
