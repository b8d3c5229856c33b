"""The held-out table of docs/results.md from the committed summaries in results/heldout/.

    python scripts/heldout/table.py            # print the table
    python scripts/heldout/table.py --write    # put it between docs/results.md's heldout markers

A test fails when the docs' table differs from what this prints (tests/test_docs.py).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from agents.statistics import percent

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "results" / "heldout"
DOC = ROOT / "docs" / "results.md"
BEGIN, END = "<!-- heldout-results -->", "<!-- /heldout-results -->"


def _ci(s: dict, digits: int) -> str:
    return f"{s['mean']:.{digits}f} ({s['lo']:.{digits}f}–{s['hi']:.{digits}f})"


def table(results: Path = RESULTS) -> str:
    """One row per summary (task, then name), with the paired difference in arrivals and speed to
    the evaluation it was run ``--against``."""
    rows = []
    for path in sorted(results.glob("*/summary.json")):
        s = json.loads(path.read_text())
        if s.get("status") != "ok":
            continue
        c = s["crashed_avs"]
        versus = "–"
        if "against" in s:
            p = s["against"]["paired"]
            name = Path(s["against"]["dir"]).name
            versus = (
                f"vs `{name}`: arrivals {p['arrivals']['diff']:+.2f} ({p['arrivals']['lo']:+.2f} to "
                f"{p['arrivals']['hi']:+.2f}), m/s {p['mean_speed']['diff']:+.2f} ({p['mean_speed']['lo']:+.2f} to "
                f"{p['mean_speed']['hi']:+.2f})"
            )
        rows.append(
            f"| {s['scenario']} | `{path.parent.name}` | {s['config']['safety']} | {s['episodes']} | "
            f"{_ci(s['arrivals'], 2)} | {c['total']} (≤ {percent(c['rate_upper95'])}) | {_ci(s['missed'], 2)} | "
            f"{_ci(s['mean_speed'], 1)} | {s.get('episodes_provenance', s['provenance'])['commit'][:7]} | {versus} |"
        )
    head = (
        "| scenario | evaluation | layer | episodes | arrivals (95 % CI) | crashed AVs (≤ rate per AV-episode) "
        "| missed exits | m/s | code | paired difference |\n|---|---|---|---|---|---|---|---|---|---|\n"
    )
    return head + "\n".join(rows) + "\n"


def section(results: Path = RESULTS) -> str:
    """What goes between the markers."""
    return (
        f"{BEGIN}\nOn the held-out suite (`results/heldout/<evaluation>/summary.json`; each made by the "
        "command in its `provenance`; this table: `python scripts/heldout/table.py --write`):\n\n"
        f"{table(results)}{END}"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help="write it into docs/results.md")
    args = parser.parse_args(argv)
    if not args.write:
        sys.stdout.write(table())
        return 0
    doc = DOC.read_text()
    if BEGIN not in doc or END not in doc:
        parser.error(f"{DOC}: no {BEGIN} ... {END} markers")
    start, end = doc.index(BEGIN), doc.index(END) + len(END)
    DOC.write_text(doc[:start] + section() + doc[end:])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
