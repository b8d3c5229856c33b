"""Markdown table of results/scs/*.json (see run.sh).

python scripts/scs/table.py > results/scs/table.md
"""

import json
from pathlib import Path

RESULTS = Path(__file__).resolve().parents[2] / "results" / "scs"
print("| scenario | policy | SCS | arrivals | collisions | missed | timeouts | mean speed (m/s) | interventions |")
print("|---|---|---|---|---|---|---|---|---|")
for sc in ("simple", "hard"):
    for pol in ("random", "idle", "sumo"):
        for scs in ("no-scs", "scs"):
            f = RESULTS / f"{sc}_{pol}-{scs}.json"
            if not f.exists():
                if pol == "sumo" and scs == "scs":
                    print(f"| {sc} | {pol} | on | n/a (SUMO drives; no actions to check) | | | | | |")
                continue
            m = json.loads(f.read_text())["mean"]
            print(
                f"| {sc} | {pol} | {'on' if scs == 'scs' else 'off'} | {m['arrivals']:.2f} | {m['collisions']:.2f} "
                f"| {m['missed']:.2f} | {m['timeouts']:.2f} | {m['mean_speed']:.1f} | {m['interventions']:.1f} |"
            )
