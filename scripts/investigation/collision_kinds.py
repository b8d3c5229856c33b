"""Classify every AV crash of evaluation runs made with ``--sumo-output`` and ``--save-trace``.

    ttc-sumo eval --model runs/hard/ttc_scs/seed_0 --episodes 20 --seed 20000000 \\
        --sumo-output OUT/ttc_scs/sumo --save-trace OUT/ttc_scs/trace
    python scripts/investigation/collision_kinds.py OUT/ttc_scs [OUT/ttc ...]  # all pairs below each

Per AV crash: who hit whom (SUMO's collision output: the collider is the vehicle SUMO holds
responsible, e.g. the follower of a rear-end collision), whether the AV's last executed action
was a lane change (a cut-in) and whether the SCS had replaced it. Barrier hits are the env's
own (no SUMO collision).
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

from ttc_sumo.envs.trace import read_trace
from ttc_sumo.state.actions import BRAKE, Action
from ttc_sumo.viz.report import read_collisions


def _kind(vid: str) -> str:
    return vid.split("_")[0]  # av / env / obstacle


def classify(run: Path) -> Counter:
    counts: Counter = Counter()
    for trace_path in sorted(run.glob("**/trace/episode_*.jsonl")):
        k = trace_path.stem.split("_")[1]
        trace = read_trace(trace_path)
        last: dict[str, dict] = {}  # agent -> its last decision record
        for d in trace.decisions:
            for a in d["executed"]:
                last[a] = d
        crashes = read_collisions(trace_path.parent.parent / "sumo" / f"episode_{k}" / "collisions.xml")
        roles: dict[str, str] = {}
        for c in crashes:
            for me, other, role in ((c["collider"], c["victim"], "hit"), (c["victim"], c["collider"], "was hit by")):
                if me.startswith("av_") and me not in roles:
                    roles[me] = f"{role} {_kind(other)}"
        counts["episodes"] += 1
        counts["crashed AVs (env)"] += trace.episode["collisions"]
        counts["barrier"] += trace.episode["barrier"]
        for av, role in roles.items():
            d = last[av]
            act = d["executed"][av]
            moved = "after a lane change" if act in (Action.LANE_LEFT, Action.LANE_RIGHT) else "in lane"
            if act == BRAKE:
                moved = "braking"
            scs = " (SCS replaced)" if av in (d.get("scs") or {}) else ""
            counts[f"{role}, {moved}{scs}"] += 1
    return counts


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+", type=Path, help="directories holding (at any depth) sumo/ and trace/ pairs")
    args = p.parse_args()
    table = {r.name: classify(r) for r in args.runs}
    keys = sorted({k for c in table.values() for k in c} - {"episodes"}, key=lambda k: (k[0].isupper(), k))
    print("| per episode | " + " | ".join(f"{n} ({c['episodes']} eps)" for n, c in table.items()) + " |")
    print("|---|" + "---|" * len(table))
    for k in keys:
        print(f"| {k} | " + " | ".join(f"{c[k] / max(c['episodes'], 1):.2f}" for c in table.values()) + " |")
    print(json.dumps({n: dict(c) for n, c in table.items()}))


if __name__ == "__main__":
    main()
