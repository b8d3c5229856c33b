#!/usr/bin/env bash
# The final evaluation of every trained safety-study run, re-run with the current code: the
# same 20 episodes as the training's own final evaluation (seed 20000000 + the run's seed).
# Usage: bash scripts/safety/reeval.sh [RUNS]   (default RUNS=runs; skips runs already done)
# Writes results/safety/reeval/<task>/<method>/seed_<k>.json, then results/safety/reeval/table.md.
# Settings (environment): TASKS, METHODS, EPISODES (20), SEED0 (20000000), SEED_STEP (1: episode
# seeds start at SEED0 + SEED_STEP * the run's seed), OUT, TTC_SUMO (the command).
set -euo pipefail
cd "$(dirname "$0")/../.."
runs=${1:-runs}
cmd=${TTC_SUMO:-ttc-sumo}
out=${OUT:-results/safety/reeval}
for task in ${TASKS:-simple hard}; do
  for method in ${METHODS:-ttc_shield ttc_goal_shield ttc_sumo ttc_goal ttc_goal_scs}; do
    for d in "$runs/$task/$method"/seed_*; do
      [ -f "$d/done.json" ] || continue
      k=${d##*seed_}
      j="$out/$task/$method/seed_$k.json"
      [ -f "$j" ] && continue
      mkdir -p "$(dirname "$j")"
      $cmd eval --model "$d" --episodes "${EPISODES:-20}" --seed $((${SEED0:-20000000} + ${SEED_STEP:-1} * k)) \
        --json "$j" > /dev/null
    done
  done
done
python scripts/safety/reeval_table.py "$out" > "$out/table.md"
