#!/usr/bin/env bash
# Copy each finished run's small files (no models/checkpoints/TensorBoard) from runs/ to
# results/runs/, so that a later `ttc-sumo experiment ... --runs runs` can skip them after
# `cp -r results/runs/. runs/`.
set -euo pipefail
cd "$(dirname "$0")/.."
# runs/retrain holds models retrained for results/controllers (their small files are committed already)
find runs -path runs/retrain -prune -o -name done.json -print | while read -r done; do
  d=$(dirname "$done"); t="results/runs/${d#runs/}"
  mkdir -p "$t"
  cp "$d"/{done.json,metrics.csv,final_eval.json,config.json} "$t"/
done
du -sh results/runs
