#!/usr/bin/env bash
# Reference policies with and without the safety check system, 50 episodes each.
# Usage: bash scripts/scs/run.sh   (writes results/scs/*.json, then results/scs/table.md)
set -euo pipefail
cd "$(dirname "$0")/../.."
for sc in simple hard; do
  for pol in random idle; do
    for layer in none:no-scs scs:scs; do  # --safety NAME : the JSON's tag
      ttc-sumo run --scenario "$sc" --policy "$pol" --episodes 50 --seed 1000 --obs ttc --safety "${layer%%:*}" \
        --json "results/scs/${sc}_${pol}-${layer#*:}.json" > /dev/null
    done
  done
  ttc-sumo run --scenario "$sc" --policy sumo --episodes 50 --seed 1000 --json "results/scs/${sc}_sumo-no-scs.json" > /dev/null
done
python scripts/scs/table.py > results/scs/table.md
