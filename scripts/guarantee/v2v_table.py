"""What V2V faults cost each layer: crashed AVs, arrivals and speed per episode on the base
scenario and its V2V variants, a row per task, layer and policy.

    python scripts/guarantee/v2v_table.py OUT/suite_all/episodes.csv OUT/suite_*_ctrl/episodes.csv \\
        OUT/v2v_*_scs_ctrl/episodes.csv > results/guarantee/v2v.md

Cells: crashed AVs per episode / arrivals per episode / mean speed (m/s), over the runs' episodes.
"""

from __future__ import annotations

import argparse
import csv
import sys
from collections import defaultdict
from pathlib import Path

COLUMNS = ("base", "v2v_loss_0.1", "v2v_loss_0.3", "v2v_loss_0.5", "v2v_delay_1", "v2v_delay_2_loss_0.1")
HEADS = ("perfect channel", "loss 0.1", "loss 0.3", "loss 0.5", "delay 1", "delay 2, loss 0.1")


def table(paths: list[Path]) -> str:
    cells: dict[tuple[str, str, str], dict[str, list[dict[str, str]]]] = defaultdict(lambda: defaultdict(list))
    for path in paths:
        with path.open() as f:
            for r in csv.DictReader(f):
                task, _, kind = r["variant"].partition("/")
                if kind in COLUMNS and r["status"] == "ok":
                    policy = (
                        Path(r["policy"].removeprefix("ppo:")).stem if r["policy"].startswith("ppo:") else r["policy"]
                    )
                    cells[(task, r["layer"], policy)][kind].append(r)
    lines = [
        "| task | layer | policy | " + " | ".join(HEADS) + " |",
        "|---|---|---|" + "---|" * len(HEADS),
    ]
    for (task, layer, policy), by_kind in sorted(cells.items()):
        if not any(k != "base" for k in by_kind):
            continue  # a layer that does not model faults (rejected on the V2V variants)
        row = [task, layer, policy] + [_cell(by_kind.get(k, [])) for k in COLUMNS]
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


def _cell(rows: list[dict[str, str]]) -> str:
    if not rows:
        return "–"
    n = len(rows)

    def mean(c: str) -> float:
        return sum(float(r[c]) for r in rows) / n

    return f"{mean('collisions'):.2f} / {mean('arrivals'):.2f} / {mean('mean_speed'):.1f}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("csv", nargs="+", type=Path, help="episodes.csv files of ttc-sumo stress runs")
    args = parser.parse_args(argv)
    for p in args.csv:
        if not p.is_file():
            parser.error(f"csv: {p} is not a file")
    sys.stdout.write(table(args.csv))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
