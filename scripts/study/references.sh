#!/usr/bin/env bash
# The reference policies (random, idle) under each safety layer on the held-out suite (issue 20):
# one `ttc-sumo heldout` per task, policy and layer, into OUT/<task>/<policy>_<layer>/ (resumable:
# a finished evaluation is skipped). SUMO's own driver is results/heldout/<task>_sumo_driver.
# Table: python scripts/study/table.py --write (docs/safety.md, "on the held-out suite").
#
#   bash scripts/study/references.sh OUT [EPISODES] [WORKERS]
#   bash scripts/study/references.sh results/study/references 500 2
set -euo pipefail
[ $# -ge 1 ] || { echo "usage: references.sh OUT [EPISODES] [WORKERS]" >&2; exit 2; }
out=$1
episodes=${2:-500}
workers=${3:-2}
[ ! -e "$out" ] || [ -d "$out" ] || { echo "references.sh: OUT $out is not a directory" >&2; exit 2; }
for task in simple hard; do
  for policy in random idle; do
    for layer in none scs sumo shield; do
      dest="$out/$task/${policy}_$layer"
      if [ -f "$dest/summary.json" ] && grep -q '"status": "ok"' "$dest/summary.json"; then
        continue
      fi
      echo "references: $task $policy $layer"
      ttc-sumo heldout --scenario "$task" --policy "$policy" --safety "$layer" --episodes "$episodes" \
        --workers "$workers" --out "$dest"
    done
  done
done
