#!/usr/bin/env bash
# More evaluation episodes of the trained safety-study runs than their final evaluation's 20,
# for the crash counts (e.g. "0 crashes in 200 episodes"): EPISODES per run (default 70), on
# episodes no training or evaluation used (seed 30000000 + 1000 * the run's seed).
# Usage: bash results/safety/extra.sh TASK [RUNS]   writes results/safety/extra/<task>/<method>/seed_<k>.json
set -euo pipefail
cd "$(dirname "$0")/../.."
task=$1
runs=${2:-runs}
cmd=${TTC_SUMO:-ttc-sumo}
out=${OUT:-results/safety/extra}
episodes=${EPISODES:-70}
for method in ttc_shield ttc_goal_shield ttc_sumo; do
  for d in "$runs/$task/$method"/seed_*; do
    [ -f "$d/done.json" ] || continue
    k=${d##*seed_}
    j="$out/$task/$method/seed_$k.json"
    [ -f "$j" ] && continue
    mkdir -p "$(dirname "$j")"
    $cmd eval --model "$d" --episodes "$episodes" --seed $((30000000 + 1000 * k)) --json "$j" > /dev/null
  done
done
python results/safety/reeval_table.py "$out" > "$out/table.md"
