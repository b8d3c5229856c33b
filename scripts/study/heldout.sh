#!/usr/bin/env bash
# Evaluate every finished run of a study on the held-out suite (issue 20): one `ttc-sumo heldout`
# per run, into OUT/<task>/<method>/seed_<k>/ (episodes.csv, summary.json/.md with provenance).
# Resumable: a finished evaluation is skipped, a partial one goes on. Tables: scripts/study/table.py.
#
#   bash scripts/study/heldout.sh RUNS_ROOT OUT [EPISODES] [WORKERS]
#   bash scripts/study/heldout.sh /work/study_v2/runs results/study 500 2
set -euo pipefail
[ $# -ge 2 ] || { echo "usage: heldout.sh RUNS_ROOT OUT [EPISODES] [WORKERS]" >&2; exit 2; }
runs=$1
out=$2
episodes=${3:-500}
workers=${4:-2}
[ -d "$runs" ] || { echo "heldout.sh: RUNS_ROOT $runs is not a directory" >&2; exit 2; }
for done in "$runs"/*/*/seed_*/done.json; do
  [ -e "$done" ] || continue
  run=$(dirname "$done")
  seed=$(basename "$run"); method=$(basename "$(dirname "$run")"); task=$(basename "$(dirname "$(dirname "$run")")")
  dest="$out/$task/$method/$seed"
  if [ -f "$dest/summary.json" ] && grep -q '"status": "ok"' "$dest/summary.json"; then
    continue
  fi
  echo "heldout: $task/$method/$seed"
  ttc-sumo heldout --scenario "$task" --policy "ppo:$run" --episodes "$episodes" --workers "$workers" --out "$dest"
done
