#!/usr/bin/env bash
# The background drivers' lane changing as an attack and as a speed lead (issues 19 and 21): the
# stress variants lc_assertive_3 and lc_uncooperative of both tasks under every layer (random and
# idle AVs under the shields, random ones under the others), SUMO's driver on them and on the
# shipped scenarios (100 episodes, paired by seed), and the fastest shipped yielding-shield
# controllers of each task. Usage: bash scripts/guarantee/lane_change.sh OUT (resumable; a few
# minutes on 2 cores). Committed: results/guarantee/stress_lane_change/.
set -euo pipefail
[ $# -ge 1 ] || { echo "usage: lane_change.sh OUT" >&2; exit 2; }
cd "$(dirname "$0")/../.."
out=$1
C=results/controllers
S="ttc-sumo stress --workers ${WORKERS:-2}"
$S --variants '*/lc_*' --layers shield shield-yield shield-least --policies random idle --episodes 50 --out "$out"
$S --variants '*/lc_*' --layers none scs sumo --policies random --episodes 50 --out "$out"
$S --variants '*/lc_*' '*/base' --layers none --policies sumo --episodes 100 --out "$out"
$S --variants 'simple/lc_*' simple/base --layers shield-yield --episodes 100 --out "$out" \
  --policies "ppo:$C/simple_ttc_goal_yield_limit.zip"
$S --variants 'hard/lc_*' hard/base --layers shield-yield --episodes 100 --out "$out" \
  --policies "ppo:$C/hard_ttc_goal_yield_slow.zip"
