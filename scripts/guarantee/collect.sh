#!/usr/bin/env bash
# Copy the small outputs of scripts/guarantee/run.sh (and before.sh) into results/guarantee/:
# each run's summary.md/.csv and curves.png, its episodes gzipped, the braking tables, the
# efficiency, V2V and speed-anatomy tables. Usage: bash scripts/guarantee/collect.sh [RUNS] (default runs/guarantee).
# Refuses to overwrite an existing results/guarantee/<run> unless FORCE=1.
set -euo pipefail
cd "$(dirname "$0")/../.."
src=${1:-runs/guarantee}
dst=results/guarantee
mkdir -p "$dst"
for run in "$src"/*/; do
  name=$(basename "$run")
  [ -f "$run/episodes.csv" ] || continue
  if [ -e "$dst/$name" ] && [ "${FORCE:-0}" != 1 ]; then
    echo "collect.sh: $dst/$name exists (FORCE=1 to replace it)" >&2; exit 2
  fi
  mkdir -p "$dst/$name"
  for f in summary.md summary.csv curves.png; do [ -f "$run/$f" ] && cp "$run/$f" "$dst/$name/"; done
  gzip -9 -n -c "$run/episodes.csv" > "$dst/$name/episodes.csv.gz"
done
for f in "$src"/braking_*.md; do [ -f "$f" ] && cp "$f" "$dst/"; done
if [ -d "$src/before" ]; then
  python scripts/guarantee/efficiency.py "$src/before" "$src"/base_*/episodes.csv > "$dst/efficiency.md"
fi
v2v=("$src"/suite_all/episodes.csv "$src"/suite_*_ctrl/episodes.csv "$src"/v2v_*_scs_ctrl/episodes.csv)
if ls "${v2v[@]}" > /dev/null 2>&1; then
  python scripts/guarantee/v2v_table.py "${v2v[@]}" > "$dst/v2v.md"
fi
[ -f "$src/anatomy/anatomy.md" ] && cp "$src/anatomy/anatomy.md" "$dst/anatomy.md"
exit 0
