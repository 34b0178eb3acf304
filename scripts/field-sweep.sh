#!/usr/bin/env bash
# How the walking distance in 0.2 s depends on the field program (the thesis fixes 10 Hz and 8 mT):
# a design simulated in 2D at several frequencies (8 mT) and several peak fields (10 Hz).
# Usage: scripts/field-sweep.sh OUT [DESIGN]
#   DESIGN  anything `magevo simulate --design` takes (default: human)
# Writes OUT/f<HZ>-b<MT>/summary.json and OUT/summary.csv.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:?usage: scripts/field-sweep.sh OUT [DESIGN]}
design=${2:-human}
bin=${MAGEVO_BIN:-target/release/magevo}
mkdir -p "$out"
points=()
for f in 5 8 10 12 15 20 30; do points+=("$f 8"); done
for b in 4 6 10 12 16; do points+=("10 $b"); done
echo "frequency_hz,b_max_mt,distance_mm,fitness_mm,termination_reason" > "$out/summary.csv.tmp"
for p in "${points[@]}"; do
  read -r f b <<< "$p"
  d="$out/f$f-b$b"
  "$bin" simulate --dim 2 --design "$design" --set "field.frequency_hz=$f" --set "field.b_max_mt=$b" \
    --out "$d" -q > /dev/null
  python3 - "$d/summary.json" "$f" "$b" >> "$out/summary.csv.tmp" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
print(f"{sys.argv[2]},{sys.argv[3]},{s['distance_mm']:.4f},{s['fitness_mm']:.4f},{s['termination_reason']}")
PY
done
mv "$out/summary.csv.tmp" "$out/summary.csv"
cat "$out/summary.csv"
