#!/usr/bin/env bash
# The shield before the guarantee, on the seeds of run.sh's base runs (500 of them), for the
# efficiency table. Run it in a checkout of the commit before the guarantee (4a1ccec):
#   git worktree add /tmp/before 4a1ccec && bash scripts/guarantee/before.sh /tmp/before runs/guarantee/before
# (it runs that checkout's code: PYTHONPATH=<checkout>).
set -euo pipefail
src=$(cd "$1" && pwd); out=$2
C=results/controllers
mkdir -p "$out"; out=$(cd "$out" && pwd)
cd "$src"
run() { [ -s "$out/$1.json" ] || PYTHONPATH="$src" ttc-sumo run --scenario "$2" --policy "$3" --safety shield \
  --episodes 500 --seed 7000000 --json "$out/$1.json" > /dev/null; }
run hard_random hard random & run simple_random simple random; wait
run hard_goal hard "ppo:$C/hard_ttc_goal_shield.zip" & run simple_goal simple "ppo:$C/simple_ttc_goal_shield.zip"; wait
run single_random single random & run single_goal single "ppo:$C/simple_ttc_goal_shield.zip"; wait
run hard_idle hard idle & run simple_idle simple idle; wait
