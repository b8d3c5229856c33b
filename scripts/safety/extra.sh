#!/usr/bin/env bash
# More evaluation episodes of the trained safety-study runs than their final evaluation's 20,
# for the crash counts (e.g. "0 crashes in 200 episodes"): EPISODES per run (default 70), on
# episodes no training or evaluation used (seed 30000000 + 1000 * the run's seed).
# Usage: bash scripts/safety/extra.sh TASK [RUNS]   writes results/safety/extra/<task>/<method>/seed_<k>.json
set -euo pipefail
TASKS=$1 METHODS="ttc_shield ttc_goal_shield ttc_sumo" EPISODES=${EPISODES:-70} SEED0=30000000 SEED_STEP=1000 \
  OUT=${OUT:-results/safety/extra} exec bash "$(dirname "$0")/reeval.sh" "${@:2}"
