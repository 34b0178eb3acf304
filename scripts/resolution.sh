#!/usr/bin/env bash
# Resolution sensitivity of the human design in 2D (thesis preset): particles per cell per axis at
# dx = 0.1 mm, and a halved dx (with a halved dt). Usage: scripts/resolution.sh [OUT]
set -euo pipefail
out=${1:-results/resolution-2d}
bin=${MAGEVO_BIN:-target/release/magevo}
mkdir -p "$out"
echo "dx_mm,per_cell_per_axis,particles,distance_mm,wall_s" > "$out/summary.csv.tmp"
for spec in "0.1 7e-7 2" "0.1 7e-7 3" "0.1 7e-7 4" "0.05 3.5e-7 2" "0.05 3.5e-7 3"; do
  read -r dx dt n <<< "$spec"
  d="$out/dx$dx-n$n"
  "$bin" simulate --dim 2 --set "domain.dx_mm=$dx" --set "time.dt_s=$dt" --set "sampling.per_cell_per_axis=$n" -q --out "$d" > /dev/null
  python3 -c "import json,sys; s=json.load(open('$d/summary.json')); print(f\"$dx,$n,{s['particles']},{s['distance_mm']:.4f},{s['wall_s']:.1f}\")" >> "$out/summary.csv.tmp"
done
mv "$out/summary.csv.tmp" "$out/summary.csv"
cat "$out/summary.csv"
