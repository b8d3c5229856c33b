#!/usr/bin/env bash
# The trained rows of the safety-layer study (issue 9), in the order they were run.
# Usage: bash scripts/safety_chain.sh   (resumable: finished runs are skipped)
# Runs live in runs/ (copy results/runs/. there first so that the tables keep the paper's rows).
set -euo pipefail
cd "$(dirname "$0")/.."
ex() { ttc-sumo experiment ablation --runs runs --results results "$@"; }
# done (see results/README.md): hard 5 then 10 seeds, then simple 3 seeds of the three layers
ex --task hard --seeds 5 --methods ttc_shield ttc_goal_shield ttc_sumo
ex --task hard --seeds 10 --methods ttc_shield ttc_goal_shield ttc_sumo
ex --task simple --seeds 3 --methods ttc_shield ttc_goal_shield ttc_sumo
# hard --seeds 1 of ttc_goal, ttc_goal_scs also ran; not run yet:
ex --task hard --seeds 3 --methods ttc_goal ttc_goal_scs
ex --task simple --seeds 5 --methods ttc_shield ttc_goal_shield ttc_sumo
ex --task hard --seeds 5 --methods ttc_goal ttc_goal_scs
ex --task simple --seeds 10 --methods ttc_shield ttc_goal_shield ttc_sumo
ex --task simple --seeds 5 --methods ttc_goal ttc_goal_scs
