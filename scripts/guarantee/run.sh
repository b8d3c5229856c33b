#!/usr/bin/env bash
# The guarantee's measurements (issue 19): the stress suite under every layer, the shipped
# scenarios for 2000 episodes per policy under the shield, the shipped controllers on their task's
# variants, the hardest braking per vehicle class. Usage: bash scripts/guarantee/run.sh [OUT]
# (default OUT=runs/guarantee; resumable: run it again after an interruption). About 1.5 h on
# 2 cores. The committed results/guarantee/ holds its summaries (scripts/guarantee/collect.sh).
# The "before" column of the efficiency table: scripts/guarantee/before.sh (the older code).
set -euo pipefail
cd "$(dirname "$0")/../.."
out=${1:-runs/guarantee}
C=results/controllers
S="ttc-sumo stress --workers ${WORKERS:-2}"
mkdir -p "$out"
# every variant: the shield with random and idle AVs, the other layers with random ones (one table)
$S --layers shield --policies random idle --episodes 50 --out "$out/suite_all"
$S --layers none scs sumo --policies random --episodes 50 --out "$out/suite_all"
$S --variants hard/base simple/base single/base --layers shield --policies random idle --episodes 2000 --out "$out/base_ref"
# the goal-aware controllers (the shipped default) 2000 episodes, the TTC-only ones 500 (same out)
$S --variants hard/base --layers shield --policies "ppo:$C/hard_ttc_goal_shield.zip" --episodes 2000 --out "$out/base_hard_ctrl"
$S --variants hard/base --layers shield --policies "ppo:$C/hard_ttc_shield.zip" --episodes 500 --out "$out/base_hard_ctrl"
$S --variants simple/base single/base --layers shield --policies "ppo:$C/simple_ttc_goal_shield.zip" \
  --episodes 2000 --out "$out/base_simple_ctrl"
$S --variants simple/base single/base --layers shield --policies "ppo:$C/simple_ttc_shield.zip" \
  --episodes 500 --out "$out/base_simple_ctrl"
$S --variants 'hard/*' --layers shield --policies "ppo:$C/hard_ttc_goal_shield.zip" --episodes 50 --out "$out/suite_hard_ctrl"
$S --variants 'simple/*' --layers shield --policies "ppo:$C/simple_ttc_goal_shield.zip" --episodes 50 \
  --out "$out/suite_simple_ctrl"
# the paper's SCS (its shipped controllers) on a faulty V2V channel, against no layer
for task in hard simple; do
  $S --variants "$task/v2v*" "$task/base" --layers scs none --policies "ppo:$C/${task}_ttc_scs.zip" \
    --episodes 50 --out "$out/v2v_${task}_scs_ctrl"
done
for v in hard hard/dense_idm hard/idm hard/env_emergency_12; do
  python scripts/guarantee/braking.py --scenario "$v" --episodes 200 --out "$out/braking_${v//\//_}.md"
done
