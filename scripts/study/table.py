"""The README's headline table from the study's held-out evaluations (issue 20).

    python scripts/study/table.py            # print the tables
    python scripts/study/table.py --write    # README.md's study section; docs/results.md's paired
                                             # differences, sweep, what changed; docs/safety.md's references

Three tables: the rows (README), their paired differences (:func:`paired_table`) and what changed against
the first published means (:func:`changed_table`), in docs/results.md as the sweep's (:func:`threshold_section`).
Per method and task: every run of ``results/study/<task>/<method>/seed_<k>/`` (one ``ttc-sumo heldout`` each,
made by ``scripts/study/heldout.sh``), the mean over runs with a 95 % interval resampling runs and then their
episodes (:func:`agents.statistics.hierarchical_interval`), where one *new* run evaluated on 100 unseen episodes
lands (95 %, :func:`agents.statistics.run_prediction_interval`), crashed AVs as a total with their exact bound.
Reference policies (no training: one evaluation of the suite) come from ``results/heldout/``.
A test fails when the README's table differs from what this prints (tests/test_docs.py).
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from agents.heldout import episode_columns, is_finished
from agents.methods import METHODS
from agents.statistics import (
    binomial_upper,
    hierarchical_interval,
    paired_runs_difference,
    percent,
    probability_of_improvement,
    run_prediction_interval,
)
from ttc_sumo.envs.config import EnvConfig

ROOT = Path(__file__).resolve().parents[2]
STUDY = ROOT / "results" / "study"
REFERENCES = ROOT / "results" / "heldout"
README = ROOT / "README.md"
#: The first published tables (each run's final evaluation: 20 episodes shared by all seeds).
FIRST_PUBLISHED = ROOT / "results" / "ablation_{task}_final.csv"
#: Metrics of the first-published comparison: (column, digits, label).
CHANGED = (("arrivals", 2, "arrivals"), ("collisions", 2, "crashed AVs per episode"), ("mean_speed", 1, "m/s"))
BEGIN, END = "<!-- study-results -->", "<!-- /study-results -->"
RESULTS_DOC = ROOT / "docs" / "results.md"
SWEEP_BEGIN, SWEEP_END = "<!-- threshold-results -->", "<!-- /threshold-results -->"
#: Observation against layer on the held-out suite, in docs/results.md: the columns (methods).
OBS_LAYER = ("ttc", "ttc_goal", "ttc_scs", "ttc_goal_scs", "ttc_shield", "ttc_goal_shield")
OBS_BEGIN, OBS_END = "<!-- observation-layer -->", "<!-- /observation-layer -->"
#: The paired differences and what changed against the first published means, in docs/results.md.
PAIRED_BEGIN, PAIRED_END = "<!-- study-paired -->", "<!-- /study-paired -->"
CHANGED_BEGIN, CHANGED_END = "<!-- study-changed -->", "<!-- /study-changed -->"
#: The sweep's first published means (2 runs per threshold, 50 final-evaluation episodes each).
FIRST_SWEEP = ROOT / "results" / "thresholds_final.csv"
#: The sweep's default threshold (the paper's 3 s): its row is the ablation's TTC + SCS runs
#: (``ttc_scs``, the same training config) unless the sweep has runs of its own.
DEFAULT_THRESHOLD = EnvConfig().ttc_threshold
#: The reference policies under each safety layer (``scripts/study/references.sh``), in docs/safety.md.
SAFETY_DOC = ROOT / "docs" / "safety.md"
REF_BEGIN, REF_END = "<!-- reference-results -->", "<!-- /reference-results -->"
REF_POLICIES = ("random", "idle")
REF_LAYERS = ("none", "scs", "sumo", "shield")
REF_KEYS = tuple("arrivals collisions missed timeouts mean_speed interventions fallbacks invariant_violations".split())
#: The sweep's task (the paper's Fig. 6, ``ttc-sumo experiment thresholds``'s default).
SWEEP_TASK = "hard"
#: The sweep's rows are also paired with this method: the same policy and features, no SCS.
SWEEP_BASE = "ttc"
N_AVS = {"simple": 4, "hard": 8}
#: The evaluations of results/heldout/ shown beside the methods (one shipped controller or a
#: reference policy each, no training), and their labels.
REFERENCE_ROWS = {
    "ttc_goal_shield": "shipped controller: PPO, TTC-goal + shield",
    "ttc_goal_yield_slow": "shipped controller: PPO, TTC-goal + yielding shield, speeds 10-30",
    "ttc_goal_yield_limit": "shipped controller: PPO, TTC-goal + yielding shield, speeds 10-33.33",
    "ttc_goal_seek_limit": "shipped controller: PPO, TTC-goal + gap-seeking shield, speeds 10-33.33",
    "ttc_sumo": "shipped controller: PPO, TTC + SUMO safety",
    "ttc_scs": "shipped controller: PPO, TTC + SCS (the paper's)",
    "sumo_driver": "`sumo` rule-based driver (reference)",
}
NEW_RUN_EPISODES = 100
KEYS = ("seed", "arrivals", "collisions", "missed", "mean_speed", "interventions", "invariant_violations")
#: Every other row of a task is paired with this method's runs on the same episodes (or, where the
#: study has no runs of it, with its shipped controller).
BASELINE = "ttc_goal_shield"
PAIRED = (("arrivals", 2), ("collisions", 2), ("missed", 2), ("mean_speed", 1))
#: Further pairs (row, minus) shown where a task has both: the paper's claims (the SCS helps a TTC
#: policy, TTC features beat kinematic ones), what the goal-aware observation adds and whether the
#: SCS helps it, each step of issue 21 (speed, budget), and its best rows against SUMO's driver.
CONTRASTS = (
    ("ttc_scs", "ttc"),
    ("ttc", "kinematic"),
    ("ttc_goal", "ttc"),
    ("ttc_goal_scs", "ttc_goal"),
    ("ttc_goal_yield_limit", "ttc_goal_yield_slow"),
    ("ttc_goal_yield_limit_long", "ttc_goal_yield_limit"),
    ("ttc_goal_seek_limit", "ttc_goal_yield_limit"),
    ("ttc_goal_yield_slow", "shipped:sumo_driver"),
    ("ttc_goal_yield_limit", "shipped:sumo_driver"),
    ("ttc_goal_seek_limit", "shipped:sumo_driver"),
)


def _cell(runs: list[dict[str, np.ndarray]], key: str, digits: int, predict: bool) -> str:
    mean, lo, hi = hierarchical_interval([r[key] for r in runs])
    text = f"{mean:.{digits}f} ({lo:.{digits}f}–{hi:.{digits}f})"
    if predict and len(runs) > 1:
        plo, phi = run_prediction_interval([r[key] for r in runs], NEW_RUN_EPISODES)
        text += f" [{plo:.{digits}f}–{phi:.{digits}f}]"
    return text


def _row(label: str, task: str, runs: list[dict[str, np.ndarray]], commits: set[str]) -> str:
    episodes = sum(len(r["arrivals"]) for r in runs)
    crashed = int(sum(r["collisions"].sum() for r in runs))
    bound = binomial_upper(crashed, episodes * N_AVS[task])
    violations = int(sum(r["invariant_violations"].sum() for r in runs))
    return (
        f"| {task} | {label} | {len(runs)} × {episodes // len(runs)} | {_cell(runs, 'arrivals', 2, True)} | "
        f"{crashed} (≤ {percent(bound)}) | {_cell(runs, 'missed', 2, False)} | {_cell(runs, 'mean_speed', 1, True)} | "
        f"{_cell(runs, 'interventions', 1, False)} | {violations} | {', '.join(sorted(commits))} |"
    )


def _commit(summary: Path) -> str:
    s = json.loads(summary.read_text())
    return str(s.get("episodes_provenance", s["provenance"])["commit"])[:7]  # the code that ran the episodes


@dataclass
class Group:
    """One row: a method's runs or a reference's one evaluation, on one task."""

    task: str
    name: str
    label: str
    runs: list[dict[str, np.ndarray]]
    commits: set[str]


def runs_group(task: str, name: str, label: str, runs_dir: Path) -> Group | None:
    """The finished held-out evaluations in ``runs_dir/seed_*`` as one row, if any."""
    dirs = [p.parent for p in sorted(runs_dir.glob("seed_*/episodes.csv")) if is_finished(p.parent)]
    if not dirs:
        return None
    runs = [episode_columns(d, KEYS) for d in dirs]
    return Group(task, name, label, runs, {_commit(d / "summary.json") for d in dirs})


def method_group(study: Path, task: str, name: str) -> Group | None:
    """The finished held-out evaluations of method ``name``'s runs on ``task``, if any."""
    return runs_group(task, name, METHODS.get(name).label, study / task / name)


def groups(study: Path = STUDY, references: Path = REFERENCES) -> list[Group]:
    """Per task (simple, hard, then others): the methods with runs in ``study``, then the references."""
    found = []
    tasks = {p.name for p in study.iterdir() if p.is_dir()} if study.is_dir() else set()
    tasks |= {p.parent.name.split("_")[0] for p in references.glob("*/episodes.csv")}
    for task in sorted(tasks, key=lambda t: (t not in N_AVS, list(N_AVS).index(t) if t in N_AVS else 0, t)):
        found += [g for name in METHODS if (g := method_group(study, task, name)) is not None]
        for ref, label in REFERENCE_ROWS.items():
            if ((path := references / f"{task}_{ref}") / "episodes.csv").is_file():
                runs, commits = [episode_columns(path, KEYS)], {_commit(path / "summary.json")}
                found.append(Group(task, f"shipped:{ref}", label, runs, commits))
    return found


def table(found: list[Group]) -> str:
    """One row per group of :func:`groups`: the methods with runs, then the references, per task."""
    rows = [_row(g.label, g.task, g.runs, g.commits) for g in found]
    head = (
        "| task | method | runs × episodes | arrivals (95 % CI) [a new run, 100 episodes] | crashed AVs (≤ rate) "
        "| missed exits | m/s (95 % CI) [a new run] | interventions | invariant violations | evaluated at |\n"
        "|---|---|---|---|---|---|---|---|---|---|\n"
    )
    return head + "\n".join(rows) + "\n"


def _paired_cells(a: Group, b: Group) -> tuple[int, list[str]]:
    """The episodes every run of ``a`` and ``b`` has, and ``a - b`` on them per :data:`PAIRED` metric."""
    common = sorted(set.intersection(*(set(r["seed"].tolist()) for r in a.runs + b.runs)))

    def on_common(runs: list[dict[str, np.ndarray]], key: str) -> list[np.ndarray]:
        # each run's rows in the order of ``common`` (a run's episodes.csv is in the order its chunks ended)
        return [r[key][np.argsort(r["seed"])][np.searchsorted(np.sort(r["seed"]), common)] for r in runs]

    cells = []
    for key, digits in PAIRED:
        mean, lo, hi = paired_runs_difference(on_common(a.runs, key), on_common(b.runs, key))
        cells.append(f"{mean:+.{digits}f} ({lo:+.{digits}f} to {hi:+.{digits}f})")
    p, lo, hi = probability_of_improvement(on_common(a.runs, "arrivals"), on_common(b.runs, "arrivals"))
    cells.append(f"{p:.2f} ({lo:.2f} to {hi:.2f})")
    return len(common), cells


def paired_table(found: list[Group]) -> str:
    """Every row of a task minus its baseline (:data:`BASELINE`'s runs, else its shipped
    controller), then the :data:`CONTRASTS` it has, paired on the episodes both evaluated
    (:func:`agents.statistics.paired_runs_difference`)."""
    rows = []
    for task in dict.fromkeys(g.task for g in found):
        mine = [g for g in found if g.task == task]
        base = next((g for g in mine if g.name == BASELINE), None) or next(
            (g for g in mine if g.name == f"shipped:{BASELINE}"), None
        )
        pairs = [(g, base) for g in mine if base is not None and g is not base]
        by_name = {g.name: g for g in mine}
        pairs += [(by_name[a], by_name[b]) for a, b in CONTRASTS if a in by_name and b in by_name]
        rows += [_paired_row(g, minus) for g, minus in pairs]
    return PAIRED_HEAD + "\n".join(rows) + "\n"


PAIRED_HEAD = (
    "| task | method | minus | paired episodes | arrivals (95 % CI) | crashed AVs per episode (95 % CI) "
    "| missed exits (95 % CI) | m/s (95 % CI) | P(more arrivals) (95 % CI) |\n"
    "|---|---|---|---|---|---|---|---|---|\n"
)


def _paired_row(g: Group, minus: Group) -> str:
    n, cells = _paired_cells(g, minus)
    return f"| {g.task} | {g.label} | {minus.label} | {n} | " + " | ".join(cells) + " |"


def verdict(first: float, lo: float, hi: float) -> str:
    """Where a first-published mean stands against the held-out interval ``[lo, hi]``."""
    return "holds" if lo <= first <= hi else ("lower now" if hi < first else "higher now")


def _first_published(task: str, pattern: Path | None = None) -> dict[str, dict[str, str]]:
    """Rows by group of the first-published CSV (``pattern``, default :data:`FIRST_PUBLISHED`)."""
    path = Path(str(pattern or FIRST_PUBLISHED).format(task=task))
    if not path.is_file():
        return {}
    with path.open(newline="") as f:
        return {row["group"]: row for row in csv.DictReader(f)}


def changed_table(found: list[Group], first_published: Path | None = None) -> str:
    """Each group that has both: its first-published mean (``first_published``, default
    :data:`FIRST_PUBLISHED`) against its held-out mean and interval, per :data:`CHANGED` metric,
    with :func:`verdict`."""
    rows = []
    published = {task: _first_published(task, first_published) for task in dict.fromkeys(g.task for g in found)}
    for g in found:
        first = published[g.task].get(g.name)
        if first is None or g.name.startswith("shipped:"):
            continue
        cells = []
        for key, digits, _ in CHANGED:
            mean, lo, hi = hierarchical_interval([r[key] for r in g.runs])
            old = float(first[key])
            cells.append(
                f"{old:.{digits}f} → {mean:.{digits}f} ({lo:.{digits}f}–{hi:.{digits}f}): {verdict(old, lo, hi)}"
            )
        rows.append(f"| {g.task} | {g.label} | {first['seeds']} / {len(g.runs)} | " + " | ".join(cells) + " |")
    labels = " | ".join(f"{label}: first published → held-out (95 % CI)" for _, _, label in CHANGED)
    head = f"| task | method | runs: first published / held-out | {labels} |\n|---|---|---|" + "---|" * len(CHANGED)
    return head + "\n" + "\n".join(rows) + "\n"


def shield_total(found: list[Group]) -> str:
    """One line: the crashed AVs and invariant violations of every trained run under a shield
    layer (``shield``, ``shield-yield``, ...), pooled over tasks, with the exact bound of the rate."""
    shielded = [
        g for g in found if not g.name.startswith("shipped:") and METHODS.get(g.name).env.safety.startswith("shield")
    ]
    av_episodes = sum(len(r["arrivals"]) * N_AVS[g.task] for g in shielded for r in g.runs)
    crashed = int(sum(r["collisions"].sum() for g in shielded for r in g.runs))
    violations = int(sum(r["invariant_violations"].sum() for g in shielded for r in g.runs))
    runs = sum(len(g.runs) for g in shielded)
    return (
        f"Under the shield layers, {runs} trained runs: {crashed} crashed AVs and {violations} invariant "
        f"violations in {av_episodes:,} AV-episodes (≤ {percent(binomial_upper(crashed, av_episodes))} at 95 %).\n"
    )


def section(study: Path = STUDY, references: Path = REFERENCES, found: list[Group] | None = None) -> str:
    """What goes between the README's markers (``found``: :func:`groups`' rows, if read already)."""
    found = found or groups(study, references)
    doc = "docs/results.md](docs/results.md#"
    return (
        f"{BEGIN}\n{table(found)}\n{shield_total(found)}\nPaired differences on the same held-out episodes: "
        f"[{doc}paired-differences-on-the-held-out-suite); what changed against each row's first published mean: "
        f"[{doc}what-changed-against-the-first-published-means).\n{END}"
    )


def paired_section(study: Path = STUDY, references: Path = REFERENCES, found: list[Group] | None = None) -> str:
    """What goes between docs/results.md's paired-differences markers."""
    return (
        f"{PAIRED_BEGIN}\nPaired differences on the same held-out episodes (each run's evaluation aligned by episode "
        "seed; the interval resamples each side's runs and the episodes, once for both; P(more arrivals): rliable's "
        "probability of improvement, the chance that a run of the method arrives more often than a run of the other "
        f"on these episodes):\n\n{paired_table(found or groups(study, references))}{PAIRED_END}"
    )


def observation_layer_table(found: list[Group]) -> str:
    """Per task, each :data:`OBS_LAYER` method's held-out means: arrivals / crashed AVs per episode /
    missed exits / m/s, and its runs (a method without runs on a task: a dash)."""
    by = {(g.task, g.name): g for g in found}
    rows = []
    for task in dict.fromkeys(g.task for g in found if g.name in OBS_LAYER):
        cells = []
        for name in OBS_LAYER:
            g = by.get((task, name))
            if g is None:
                cells.append("–")
                continue
            means = [f"{np.mean([r[key].mean() for r in g.runs]):.{digits}f}" for key, digits in PAIRED]
            cells.append(" / ".join(means) + f" ({len(g.runs)})")
        rows.append(f"| {task} | " + " | ".join(cells) + " |")
    head = "| task | " + " | ".join(METHODS.get(n).label.removeprefix("PPO, ") for n in OBS_LAYER) + " |\n"
    return head + "|---" * (len(OBS_LAYER) + 1) + "|\n" + "\n".join(rows) + "\n"


def observation_section(study: Path = STUDY, references: Path = REFERENCES, found: list[Group] | None = None) -> str:
    """What goes between docs/results.md's observation-layer markers."""
    return f"{OBS_BEGIN}\n{observation_layer_table(found or groups(study, references))}{OBS_END}"


def changed_section(study: Path = STUDY, references: Path = REFERENCES, found: list[Group] | None = None) -> str:
    """What goes between docs/results.md's what-changed markers."""
    rows = changed_table(found or groups(study, references))
    return (
        f"{CHANGED_BEGIN}\nEach re-run row's first published mean (its runs' final evaluations, 20 episodes "
        "shared by every seed, `results/ablation_<task>_final.csv`) against its held-out mean and interval; the "
        f"shield rows also run the corrected shield of the guarantee issue:\n\n{rows}{CHANGED_END}"
    )


def threshold_of(name: str) -> float | None:
    try:
        return float(name[1:]) if name.startswith("t") else None
    except ValueError:
        return None


def threshold_label(t: float, ablation: bool = False) -> str:
    default = " (default; the ablation's TTC + SCS runs)" if ablation else " (default)"
    return f"SCS threshold {t:g} s" + (default if t == DEFAULT_THRESHOLD else "")


def threshold_groups(study: Path = STUDY) -> list[Group]:
    """Per task and threshold: the finished runs of ``study/thresholds/<task>/t<T>/seed_*``
    (``scripts/study/heldout.sh RUNS/thresholds study/thresholds``), in threshold order; the
    default threshold's row falls back on the task's ``ttc_scs`` runs (see :data:`DEFAULT_THRESHOLD`)."""
    found = []
    sweep = study / "thresholds"
    tasks = {SWEEP_TASK} | ({p.name for p in sweep.iterdir() if p.is_dir()} if sweep.is_dir() else set())
    for task in sorted(tasks):
        task_dir = sweep / task
        dirs_of = {t: d for d in task_dir.glob("t*") if d.is_dir() and (t := threshold_of(d.name)) is not None}
        if DEFAULT_THRESHOLD not in dirs_of:
            dirs_of[DEFAULT_THRESHOLD] = study / task / "ttc_scs"
        for t in sorted(dirs_of):
            label = threshold_label(t, ablation=dirs_of[t].name == "ttc_scs")
            if (g := runs_group(task, f"t{t:g}", label, dirs_of[t])) is not None:
                found.append(g)
    return found


def threshold_tables(found: list[Group], without: dict[str, Group] | None = None) -> str:
    """The sweep's rows; each threshold minus the default, then minus ``without`` (per task: the
    same policy without the SCS, :data:`SWEEP_BASE`) on the same episodes; what changed against
    the first published sweep (:data:`FIRST_SWEEP`)."""
    default = {g.task: g for g in found if g.name == f"t{DEFAULT_THRESHOLD:g}"}
    without = without or {}
    pairs = [_paired_row(g, default[g.task]) for g in found if g.task in default and g is not default[g.task]]
    pairs += [_paired_row(g, without[g.task]) for g in found if g.task in without]
    fewest: dict[str, tuple[str, float]] = {}
    for g in (g for g in found if sum(h.task == g.task for h in found) > 1):
        mean = hierarchical_interval([r["collisions"] for r in g.runs])[0]
        if g.task not in fewest or mean < fewest[g.task][1]:
            fewest[g.task] = (g.label, mean)
    best = "; ".join(f"{task}: {label} ({mean:.2f})" for task, (label, mean) in fewest.items())
    return (
        f"{table(found)}\nFewest crashed AVs per episode: {best or 'one threshold has runs so far'}.\n\n"
        f"Each threshold minus the default, then minus TTC without the SCS, paired on the same held-out "
        f"episodes:\n\n"
        f"{PAIRED_HEAD + chr(10).join(pairs)}\n\nWhat changed against the first published sweep "
        f"(`results/thresholds_final.csv`):\n\n{changed_table(found, FIRST_SWEEP)}"
    )


def without_scs(study: Path, found: list[Group]) -> dict[str, Group]:
    """Per task of ``found``: the :data:`SWEEP_BASE` runs, where the study has them."""
    tasks = dict.fromkeys(g.task for g in found)
    return {task: g for task in tasks if (g := method_group(study, task, SWEEP_BASE)) is not None}


def threshold_section(study: Path = STUDY) -> str:
    """What goes between docs/results.md's sweep markers."""
    found = threshold_groups(study)
    return f"{SWEEP_BEGIN}\n{threshold_tables(found, without_scs(study, found))}{SWEEP_END}"


def reference_rows(study: Path = STUDY, references: Path = REFERENCES) -> list[tuple[str, str, str, Path]]:
    """(task, policy, layer, evaluation dir) of the finished reference evaluations: random and idle
    AVs under each layer (``study/references/<task>/<policy>_<layer>``), then SUMO's driver."""
    found = []
    for task in N_AVS:
        known = {f"{policy}_{layer}" for policy in REF_POLICIES for layer in REF_LAYERS}
        task_dir = study / "references" / task
        if unknown := sorted(d.name for d in task_dir.glob("*") if d.is_dir() and d.name not in known):
            raise ValueError(
                f"{task_dir}: {', '.join(unknown)} not in REF_POLICIES x REF_LAYERS of scripts/study/table.py "
                "(add it there, or it stays out of the table)"
            )
        for policy in REF_POLICIES:
            for layer in REF_LAYERS:
                out = study / "references" / task / f"{policy}_{layer}"
                if (out / "episodes.csv").is_file() and is_finished(out):
                    found.append((task, policy, layer, out))
        if is_finished(references / f"{task}_sumo_driver"):
            found.append((task, "sumo", "none (SUMO drives)", references / f"{task}_sumo_driver"))
    return found


def reference_table(found: list[tuple[str, str, str, Path]]) -> str:
    """One row per reference evaluation: means with their 95 % bootstrap interval, crashed AVs as
    a total with the exact bound of their rate."""
    head = (
        "| task | policy | layer | episodes | arrivals (95 % CI) | crashed AVs (≤ rate) | missed exits | timeouts "
        "| m/s (95 % CI) | interventions | fallbacks | invariant violations | evaluated at |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|\n"
    )
    rows = []
    for task, policy, layer, out in found:
        cols = episode_columns(out, REF_KEYS)
        n, crashed = len(cols["arrivals"]), int(cols["collisions"].sum())
        bound = binomial_upper(crashed, n * N_AVS[task])
        cell = {
            k: _cell([cols], k, 1 if k in ("mean_speed", "interventions", "fallbacks") else 2, False) for k in REF_KEYS
        }
        rows.append(
            f"| {task} | {policy} | {layer} | {n} | {cell['arrivals']} | {crashed} (≤ {percent(bound)}) "
            f"| {cell['missed']} | {cell['timeouts']} | {cell['mean_speed']} | {cell['interventions']} "
            f"| {cell['fallbacks']} | {int(cols['invariant_violations'].sum())} | {_commit(out / 'summary.json')} |"
        )
    return head + "\n".join(rows) + "\n"


def reference_section(study: Path = STUDY, references: Path = REFERENCES) -> str:
    """What goes between docs/safety.md's reference markers."""
    return f"{REF_BEGIN}\n{reference_table(reference_rows(study, references))}{REF_END}"


def _between(doc: str, begin: str, end: str, text: str) -> str:
    start, stop = doc.index(begin), doc.index(end) + len(end)
    return doc[:start] + text + doc[stop:]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help="write it into README.md")
    args = parser.parse_args(argv)
    try:
        return _write() if args.write else _print()
    except ValueError as exc:
        parser.error(str(exc))


def _print() -> int:
    found, sweep = groups(), threshold_groups()
    sys.stdout.write(
        table(found) + "\n" + paired_table(found) + "\n" + changed_table(found) + "\n"
        + threshold_tables(sweep, without_scs(STUDY, sweep)) + "\n" + reference_table(reference_rows())
    )  # fmt: skip
    return 0


def _write() -> int:
    found = groups()  # read once for the four sections made of the methods' rows
    targets = (
        (README, BEGIN, END, lambda: section(found=found)),
        (RESULTS_DOC, PAIRED_BEGIN, PAIRED_END, lambda: paired_section(found=found)),
        (RESULTS_DOC, SWEEP_BEGIN, SWEEP_END, threshold_section),
        (RESULTS_DOC, CHANGED_BEGIN, CHANGED_END, lambda: changed_section(found=found)),
        (RESULTS_DOC, OBS_BEGIN, OBS_END, lambda: observation_section(found=found)),
        (SAFETY_DOC, REF_BEGIN, REF_END, reference_section),
    )
    docs = {path: path.read_text() for path, *_ in targets}
    for path, begin, end, _ in targets:  # all checked and made before any is written
        if begin not in docs[path] or end not in docs[path]:
            raise ValueError(f"{path}: no {begin} ... {end} markers")
    for path, begin, end, make in targets:  # two sections of one file go in one after the other
        docs[path] = _between(docs[path], begin, end, make())
    for path, text in docs.items():
        path.write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
