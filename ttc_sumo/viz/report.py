"""Traffic-engineer report from SUMO output files (ssm device, tripinfo).

Reads SUMO's own surrogate-safety-measure output (``--device.ssm.*``), so the numbers
are SUMO's, independent of the environment's TTC code::

    sumo -c ramp_merge.sumocfg --device.ssm.probability 1 \\
         --device.ssm.measures "TTC DRAC PET" --device.ssm.trajectories true \\
         --device.ssm.file /abs/run/ssm.xml --tripinfo-output /abs/run/tripinfo.xml

Give absolute output paths: SUMO resolves a relative ``--device.ssm.file`` against the
``.sumocfg``'s directory, not the working directory.

SUMO logs a conflict only while a measure passes its ``--device.ssm.thresholds``
(default TTC < 3 s, DRAC > 3 m/s², PET < 2 s), so min-TTC values above the TTC
threshold are rare unless it was raised. When both vehicles of an encounter carry the
device, SUMO writes it twice (ego and foe swapped); :func:`unique_conflicts` merges the
pair, and :func:`build_report` counts encounters, not records.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from lxml import etree

if TYPE_CHECKING:
    from matplotlib.axes import Axes

TTC_THRESHOLDS = (1.5, 3.0)
"""TTC thresholds (s) of the conflict-count chart: below 1.5 s is serious, below 3 s a conflict."""
DRAC_THRESHOLD = 3.4
"""DRAC (m/s²) above which a conflict counts as severe (AASHTO's 3.4 m/s² comfortable braking)."""

SSM_FILE = "ssm.xml"
TRIPINFO_FILE = "tripinfo.xml"
COLLISION_FILE = "collisions.xml"

_NAN = float("nan")


def _num(value: str | None) -> float:
    """SUMO's number text to float; ``None``, ``"NA"`` or junk give NaN."""
    if value is None:
        return _NAN
    try:
        return float(value)
    except ValueError:
        return _NAN


def _span(values: str | None) -> np.ndarray:
    if not values:
        return np.empty(0)
    return np.array([_num(v) for v in values.split()], dtype=float)


def _iter_root_children(path: Path, root_tag: str, child_tags: tuple[str, ...], what: str) -> Iterator[Any]:
    """Stream ``child_tags`` elements of a file whose root must be ``root_tag``.

    Each yielded element is cleared (with its earlier siblings) after use, so memory stays
    flat on large files. Raises ValueError naming the file if it is not that kind of output.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    depth = 0
    try:
        for event, elem in etree.iterparse(str(path), events=("start", "end"), huge_tree=True):
            if event == "start":
                depth += 1
                if depth == 1 and elem.tag != root_tag:
                    raise ValueError(f"{path}: not a SUMO {what} file (root <{elem.tag}>, expected <{root_tag}>)")
                continue
            depth -= 1
            if depth == 1:
                if elem.tag in child_tags:
                    yield elem
                _release(elem)
    except etree.XMLSyntaxError as err:
        raise ValueError(f"{path}: not a SUMO {what} file (XML error: {err})") from err
    if depth != 0:  # pragma: no cover - iterparse raises on truncated input
        raise ValueError(f"{path}: truncated {what} file")


def _release(elem: Any) -> None:
    """Clear a finished child of the root and drop it and its earlier siblings from the tree."""
    elem.clear()
    while elem.getprevious() is not None:
        del elem.getparent()[0]


def read_ssm(path: str | Path) -> list[dict[str, Any]]:
    """Parse an ssm device output file into one record per ``<conflict>``.

    Each record has:

    * ``ego``, ``foe`` (str), ``begin``, ``end`` (float, s);
    * ``min_ttc``, ``min_ttc_time``, ``max_drac``, ``max_drac_time``, ``pet``, ``pet_time``
      (float; NaN when the measure was not logged or is ``NA``);
    * ``extremes``: every ``min*``/``max*``/``PET`` child as ``{tag: value}`` (e.g. ``maxMDRAC``);
    * ``time``, ``ttc``, ``drac`` (``np.ndarray`` or ``None``): the per-step series, present
      with ``--device.ssm.trajectories true`` (``NA`` steps are NaN);
    * ``conflict_type``: SUMO's encounter type code at the min-TTC step (``None`` if absent).

    ``<globalMeasures>`` (BR, SGAP, TGAP) are skipped. An empty log gives ``[]``.
    Raises ValueError naming the file when it is not ssm output.
    """
    records: list[dict[str, Any]] = []
    for elem in _iter_root_children(Path(path), "SSMLog", ("conflict",), "ssm output"):
        extremes: dict[str, float] = {}
        attrs: dict[str, dict[str, str]] = {}
        spans: dict[str, np.ndarray] = {}
        for child in elem:
            tag = child.tag
            if not isinstance(tag, str):  # comments
                continue
            if tag in ("timeSpan", "TTCSpan", "DRACSpan"):
                spans[tag] = _span(child.get("values"))
            elif tag.startswith(("min", "max")) or tag == "PET":
                extremes[tag] = _num(child.get("value"))
                attrs[tag] = dict(child.attrib)
        ttc_type = attrs.get("minTTC", {}).get("type")
        records.append(
            {
                "ego": elem.get("ego"),
                "foe": elem.get("foe"),
                "begin": _num(elem.get("begin")),
                "end": _num(elem.get("end")),
                "min_ttc": extremes.get("minTTC", _NAN),
                "min_ttc_time": _num(attrs.get("minTTC", {}).get("time")),
                "max_drac": extremes.get("maxDRAC", _NAN),
                "max_drac_time": _num(attrs.get("maxDRAC", {}).get("time")),
                "pet": extremes.get("PET", _NAN),
                "pet_time": _num(attrs.get("PET", {}).get("time")),
                "extremes": extremes,
                "conflict_type": None if ttc_type in (None, "NA") else ttc_type,
                "time": spans.get("timeSpan"),
                "ttc": spans.get("TTCSpan"),
                "drac": spans.get("DRACSpan"),
            }
        )
    return records


def unique_conflicts(records: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """Merge the two records SUMO writes for one encounter (ego and foe swapped).

    Records are the same encounter when they have the same unordered vehicle pair and the
    same begin and end; the first one is kept, with the most critical extremes of both.
    """
    out: dict[tuple, dict[str, Any]] = {}
    for rec in records:
        key = (frozenset((rec["ego"], rec["foe"])), rec["begin"], rec["end"])
        kept = out.get(key)
        if kept is None:
            out[key] = dict(rec)
            continue
        for field, pick in (("min_ttc", min), ("max_drac", max), ("pet", min)):
            vals = [v for v in (kept[field], rec[field]) if not math.isnan(v)]
            if vals:
                kept[field] = pick(vals)
    return list(out.values())


def read_tripinfo(path: str | Path) -> list[dict[str, Any]]:
    """Parse a ``--tripinfo-output`` file: one dict per ``<tripinfo>``.

    Keys: ``id``, ``vType`` (str), ``depart``, ``arrival``, ``duration``, ``routeLength``,
    ``timeLoss`` (float; NaN if absent). Raises ValueError naming the file when it is not
    tripinfo output.
    """
    out = []
    for elem in _iter_root_children(Path(path), "tripinfos", ("tripinfo",), "tripinfo output"):
        out.append(
            {
                "id": elem.get("id"),
                "vType": elem.get("vType"),
                **{k: _num(elem.get(k)) for k in ("depart", "arrival", "duration", "routeLength", "timeLoss")},
            }
        )
    return out


def read_collisions(path: str | Path) -> list[dict[str, Any]]:
    """Parse a ``--collision-output`` file: one dict per ``<collision>``.

    Keys: ``time``, ``pos``, ``collider_speed``, ``victim_speed`` (float), ``type``, ``lane``,
    ``collider``, ``victim``, ``collider_type``, ``victim_type`` (str). SUMO writes one
    record per contact, the collider being the vehicle it holds (more) responsible, e.g.
    the follower of a rear-end collision. Raises ValueError naming the file when it is not
    collision output.
    """
    out = []
    for elem in _iter_root_children(Path(path), "collisions", ("collision",), "collision output"):
        out.append(
            {
                "time": _num(elem.get("time")),
                "type": elem.get("type"),
                "lane": elem.get("lane"),
                "pos": _num(elem.get("pos")),
                "collider": elem.get("collider"),
                "victim": elem.get("victim"),
                "collider_type": elem.get("colliderType"),
                "victim_type": elem.get("victimType"),
                "collider_speed": _num(elem.get("colliderSpeed")),
                "victim_speed": _num(elem.get("victimSpeed")),
            }
        )
    return out


# -- report -------------------------------------------------------------------------------


def _labelled_dirs(run_dirs: Mapping[str, str | Path] | Sequence[str | Path] | str | Path) -> dict[str, Path]:
    if isinstance(run_dirs, (str, Path)):
        return {Path(run_dirs).name: Path(run_dirs)}
    if isinstance(run_dirs, Mapping):
        return {str(k): Path(v) for k, v in run_dirs.items()}
    paths = [Path(p) for p in run_dirs]
    labels = [p.name for p in paths]
    if len(set(labels)) != len(labels):  # e.g. ppo/seed0 and idm/seed0
        labels = ["/".join(p.parts[-2:]) for p in paths]
    if len(set(labels)) != len(labels):
        raise ValueError(f"run directories do not have distinct names: {[str(p) for p in paths]}; pass a dict")
    return dict(zip(labels, paths, strict=True))


def _ssm_files(run_dir: Path) -> list[Path]:
    if run_dir.is_file():
        return [run_dir]
    main = run_dir / SSM_FILE
    if main.is_file():
        return [main]
    # one run of several episodes (ttc-sumo --sumo-output DIR): DIR/episode_*/ssm.xml
    found = sorted(run_dir.glob(f"episode_*/{SSM_FILE}"))
    found = found or sorted(run_dir.glob("ssm*.xml"))  # per-vehicle files when no global ssm file was set
    if not found:
        raise FileNotFoundError(f"{run_dir}: no {SSM_FILE} (nor ssm*.xml)")
    return found


def _read_beside_ssm(
    run_dir: Path, name: str, read: Callable[[Path], Iterable[dict[str, Any]]]
) -> list[dict[str, Any]] | None:
    """Records of every ``name`` file next to the run's ssm files; None if there is none."""
    paths = [p for p in dict.fromkeys(f.parent / name for f in _ssm_files(run_dir)) if p.is_file()]
    return [r for p in paths for r in read(p)] if paths else None


def _quantiles(values: np.ndarray) -> dict[str, float]:
    if values.size == 0:
        return {"min": _NAN, "p05": _NAN, "p25": _NAN, "median": _NAN}
    q = np.quantile(values, [0.05, 0.25, 0.5])
    return {"min": float(values.min()), "p05": float(q[0]), "p25": float(q[1]), "median": float(q[2])}


def _fmt(v: Any) -> Any:
    if isinstance(v, float):
        return "" if math.isnan(v) else f"{v:.4g}"
    return v


def _note_empty(ax: Axes, text: str = "no conflicts") -> None:
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", fontsize=12, color="0.4")


def build_report(
    run_dirs: Mapping[str, str | Path] | Sequence[str | Path] | str | Path,
    out_dir: str | Path,
    ttc_max: float = 10.0,
    *,
    ttc_thresholds: Sequence[float] = TTC_THRESHOLDS,
    drac_threshold: float = DRAC_THRESHOLD,
    dedupe: bool = True,
) -> list[Path]:
    """Write the safety report of one or more runs; return the written paths.

    Args:
        run_dirs: ``{label: directory}``, a list of directories (label = directory name,
            or its last two parts when names repeat), or one directory. Each directory holds
            ``ssm.xml`` (else every ``ssm*.xml``) and optionally ``tripinfo.xml`` and
            ``collisions.xml`` (SUMO's ``--collision-output``, counted in the CSV); a label
            may also map straight to an ssm file.
        out_dir: created if missing.
        ttc_max: upper end (s) of the TTC axes; larger min-TTC values are left out of the
            histogram (the ECDF and the CSV use them all).
        ttc_thresholds: TTC thresholds (s) of the count chart and CSV.
        drac_threshold: DRAC threshold (m/s²); its bars appear when any run logged DRAC.
        dedupe: count an encounter once though both vehicles logged it (:func:`unique_conflicts`).

    Writes ``ttc_distribution.png`` (histogram and ECDF of conflict min TTC per label),
    ``conflict_counts.png`` (conflicts per label under each threshold) and ``summary.csv``.
    """
    runs = _labelled_dirs(run_dirs)
    if not runs:
        raise ValueError("build_report needs at least one run directory")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    data = {label: _load_run(run_dir, dedupe) for label, run_dir in runs.items()}
    return [
        _plot_ttc_distribution(data, out_dir / "ttc_distribution.png", ttc_max, ttc_thresholds),
        _plot_conflict_counts(data, out_dir / "conflict_counts.png", ttc_thresholds, drac_threshold),
        _write_summary(data, out_dir / "summary.csv", ttc_thresholds, drac_threshold),
    ]


def _load_run(run_dir: Path, dedupe: bool) -> dict[str, Any]:
    """One run's conflicts (and their finite TTC/DRAC/PET values), trips and crashes."""
    # per file: vehicle ids repeat across the episodes of one run
    records = [r for f in _ssm_files(run_dir) for r in (unique_conflicts(read_ssm(f)) if dedupe else read_ssm(f))]
    ttc = np.array([r["min_ttc"] for r in records], dtype=float)
    drac = np.array([r["max_drac"] for r in records], dtype=float)
    pet = np.array([r["pet"] for r in records], dtype=float)
    return {
        "records": records,
        "ttc": ttc[np.isfinite(ttc)],
        "drac": drac[np.isfinite(drac)],
        "pet": pet[np.isfinite(pet)],
        "trips": _read_beside_ssm(run_dir, TRIPINFO_FILE, read_tripinfo),
        "crashes": _read_beside_ssm(run_dir, COLLISION_FILE, read_collisions),
    }


def _any_conflict(data: dict[str, dict[str, Any]]) -> bool:
    return any(d["records"] for d in data.values())


def _plot_ttc_distribution(
    data: dict[str, dict[str, Any]], path: Path, ttc_max: float, ttc_thresholds: Sequence[float]
) -> Path:
    """Histogram and ECDF of conflict min TTC per label."""
    from matplotlib.figure import Figure  # Agg canvas, no pyplot: no display, no global state
    from matplotlib.ticker import MaxNLocator

    fig = Figure(figsize=(10, 4), layout="constrained")
    ax_h, ax_e = fig.subplots(1, 2)
    bins = np.linspace(0.0, ttc_max, max(int(round(ttc_max / 0.25)), 1) + 1)
    for i, (label, d) in enumerate(data.items()):
        color = f"C{i % 10}"
        ttc = d["ttc"]
        legend = f"{label} (n={ttc.size})"
        if ttc.size:
            ax_h.hist(ttc[ttc <= ttc_max], bins=bins, histtype="step", linewidth=1.8, color=color, label=legend)
            xs = np.sort(ttc)
            ys = np.arange(1, xs.size + 1) / xs.size
            xs = np.concatenate([[0.0], xs, [max(ttc_max, xs[-1])]])
            ys = np.concatenate([[0.0], ys, [1.0]])
            ax_e.step(xs, ys, where="post", color=color, linewidth=1.5, label=legend)
        else:
            ax_h.plot([], [], color=color, label=legend)
            ax_e.plot([], [], color=color, label=legend)
    for ax in (ax_h, ax_e):
        for thr in ttc_thresholds:
            ax.axvline(thr, color="0.5", linestyle="--", linewidth=0.8)
        ax.set_xlim(0.0, ttc_max)
        ax.set_xlabel("conflict min TTC [s]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        if not _any_conflict(data):
            _note_empty(ax)
    ax_h.set_ylabel("conflicts")
    ax_h.set_ylim(bottom=0.0, top=max(1.0, ax_h.get_ylim()[1]))
    ax_h.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax_h.set_title("min TTC per conflict")
    ax_e.set_ylim(0.0, 1.02)
    ax_e.set_ylabel("fraction of conflicts with min TTC ≤ x")
    ax_e.set_title("ECDF of min TTC")
    fig.savefig(path, dpi=100)
    return path


def _ttc_below(threshold: float) -> Callable[[dict[str, Any]], int]:
    """Counts a run's conflicts whose min TTC is below ``threshold``."""
    return lambda d: int((d["ttc"] < threshold).sum())


def _drac_above(threshold: float) -> Callable[[dict[str, Any]], int]:
    """Counts a run's conflicts whose DRAC is above ``threshold``."""
    return lambda d: int((d["drac"] > threshold).sum())


def _plot_conflict_counts(
    data: dict[str, dict[str, Any]], path: Path, ttc_thresholds: Sequence[float], drac_threshold: float
) -> Path:
    """Conflicts per label under each TTC threshold (and above the DRAC one, if logged)."""
    from matplotlib.figure import Figure
    from matplotlib.ticker import MaxNLocator

    labels = list(data)
    groups: list[tuple[str, Callable[[dict[str, Any]], int]]]
    groups = [(f"TTC < {t:g} s", _ttc_below(t)) for t in ttc_thresholds]
    if any(d["drac"].size for d in data.values()):
        groups.append((f"DRAC > {drac_threshold:g} m/s²", _drac_above(drac_threshold)))
    fig = Figure(figsize=(max(6.0, 1.5 + 1.6 * len(labels)), 4), layout="constrained")
    ax = fig.subplots()
    x = np.arange(len(labels))
    bar_w = 0.8 / len(groups)
    top = 0
    for gi, (gname, count) in enumerate(groups):
        counts = [count(data[label]) for label in labels]
        top = max(top, *counts)
        bars = ax.bar(x + (gi - (len(groups) - 1) / 2) * bar_w, counts, bar_w, label=gname, color=f"C{gi}")
        ax.bar_label(bars, fontsize=8)
    ax.set_xticks(x, labels)
    ax.set_ylabel("conflicts")
    ax.set_ylim(0, max(1, top) * 1.15)
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_title("conflicts per run")
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    if not _any_conflict(data):
        _note_empty(ax)
    fig.savefig(path, dpi=100)
    return path


def _write_summary(
    data: dict[str, dict[str, Any]], path: Path, ttc_thresholds: Sequence[float], drac_threshold: float
) -> Path:
    """One CSV row per label: conflict counts and quantiles, trips, collisions."""
    fields = ["label", "conflicts", "conflicts_with_ttc"]
    fields += [f"ttc_{k}" for k in ("min", "p05", "p25", "median")]
    fields += [f"ttc_lt_{t:g}" for t in ttc_thresholds]
    fields += ["drac_max", f"drac_gt_{drac_threshold:g}", "pet_min", "trips", "mean_duration", "mean_time_loss"]
    fields += ["collisions"]
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=fields)
        writer.writeheader()
        for label, d in data.items():
            row = _summary_row(label, d, ttc_thresholds, drac_threshold)
            writer.writerow({k: _fmt(v) for k, v in row.items()})
    return path


def _summary_row(
    label: str, d: dict[str, Any], ttc_thresholds: Sequence[float], drac_threshold: float
) -> dict[str, Any]:
    row: dict[str, Any] = {"label": label, "conflicts": len(d["records"]), "conflicts_with_ttc": d["ttc"].size}
    row.update({f"ttc_{k}": v for k, v in _quantiles(d["ttc"]).items()})
    row.update({f"ttc_lt_{t:g}": int((d["ttc"] < t).sum()) for t in ttc_thresholds})
    row["drac_max"] = float(d["drac"].max()) if d["drac"].size else _NAN
    row[f"drac_gt_{drac_threshold:g}"] = int((d["drac"] > drac_threshold).sum())
    row["pet_min"] = float(d["pet"].min()) if d["pet"].size else _NAN
    row.update(_trip_columns(d["trips"]))
    row["collisions"] = "" if d["crashes"] is None else len(d["crashes"])
    return row


def _trip_columns(trips: list[dict[str, Any]] | None) -> dict[str, Any]:
    """The summary's trip columns: blank without a tripinfo file, NaN means when it has no trips."""
    if trips is None:
        return {"trips": "", "mean_duration": _NAN, "mean_time_loss": _NAN}
    return {
        "trips": len(trips),
        "mean_duration": float(np.nanmean([t["duration"] for t in trips])) if trips else _NAN,
        "mean_time_loss": float(np.nanmean([t["timeLoss"] for t in trips])) if trips else _NAN,
    }
