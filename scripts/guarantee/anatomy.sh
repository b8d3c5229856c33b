#!/usr/bin/env bash
# Where the guarantee costs speed: the hard controller under the older shield and under this
# checkout's, 50 episodes each (the base runs' first seeds) with traces, then
# scripts/safety/speed_anatomy.py over both. Usage (BEFORE: a checkout of 4a1ccec, as for before.sh):
#   bash scripts/guarantee/anatomy.sh /tmp/before runs/guarantee/anatomy
set -euo pipefail
cd "$(dirname "$0")/../.."
here=$(pwd); src=$(cd "$1" && pwd); out=$2
mkdir -p "$out"; out=$(cd "$out" && pwd)
model=results/controllers/hard_ttc_goal_shield.zip
for side in before after; do
  [ -e "$out/$side" ] && { echo "anatomy.sh: $out/$side exists" >&2; exit 2; }
done
(cd "$src" && PYTHONPATH="$src" ttc-sumo run --scenario hard --policy "ppo:$model" --safety shield \
  --episodes 50 --seed 7000000 --save-trace "$out/before/trace" > /dev/null)
ttc-sumo run --scenario hard --policy "ppo:$model" --safety shield --episodes 50 --seed 7000000 \
  --save-trace "$out/after/trace" > /dev/null
python "$here/scripts/safety/speed_anatomy.py" "$out/before" "$out/after" > "$out/anatomy.md"
cat "$out/anatomy.md"
