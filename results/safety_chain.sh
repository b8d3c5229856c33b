#!/usr/bin/env bash
# The trained rows of the safety-layer study (issue 9), in the order they were run.
# Usage: bash results/safety_chain.sh   (resumable: finished runs are skipped)
# Runs live in runs/ (copy results/runs/. there first so that the tables keep the paper's rows).
set -euo pipefail
cd "$(dirname "$0")/.."
ex() { ttc-sumo experiment ablation --runs runs --results results "$@"; }
ex --task hard --seeds 5 --methods ttc_shield ttc_goal_shield ttc_sumo
ex --task hard --seeds 10 --methods ttc_shield ttc_goal_shield ttc_sumo
ex --task simple --seeds 10 --methods ttc_shield ttc_goal_shield ttc_sumo
ex --task hard --seeds 5 --methods ttc_goal ttc_goal_scs
ex --task simple --seeds 5 --methods ttc_goal ttc_goal_scs
