#!/usr/bin/env bash
# Reference policies under every safety layer, 100 episodes each, TTC observation; and the
# sumo rule-based driver. Usage: bash scripts/safety/run.sh  (writes results/safety/*.json,
# then results/safety/table.md). TTC_SUMO=... picks the command (default: ttc-sumo).
set -euo pipefail
cd "$(dirname "$0")/../.."
cmd=${TTC_SUMO:-ttc-sumo}
out=${OUT:-results/safety}
mkdir -p "$out"
for sc in simple hard; do
  for pol in random idle; do
    for safety in none scs sumo shield; do
      $cmd run --scenario "$sc" --policy "$pol" --episodes 100 --seed 1000 --obs ttc --safety "$safety" \
        --json "$out/${sc}_${pol}_${safety}.json" > /dev/null
    done
  done
  $cmd run --scenario "$sc" --policy sumo --episodes 100 --seed 1000 --json "$out/${sc}_sumo_none.json" > /dev/null
done
python scripts/safety/table.py "$out" > "$out/table.md"
