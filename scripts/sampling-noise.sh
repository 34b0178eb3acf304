#!/usr/bin/env bash
# A design's distance over particle-sampling seeds (random sampling) and over sub-cell placements
# of the robot relative to the grid (lattice sampling, which has no seed of its own): how much of a
# fitness is the design and how much the sampling. Both field programs unless FIELDS says otherwise.
# Usage: [FIELDS="thesis"] [PRESET=thesis-code] scripts/sampling-noise.sh DIM [SEEDS] [OUT] [DESIGN]
#   DESIGN  anything `magevo simulate --design` takes (default: human, the human design)
#   PRESET  the scenario preset laid under the overrides (default: thesis); a design evolved under
#           `thesis-code` is scored there with that preset's height rule
# Writes OUT/<field>-<sampling>-<k>/summary.json and OUT/summary.csv.
set -euo pipefail
dim=${1:-2}
seeds=${2:-5}
out=${3:-results/human-${dim}d}
design=${4:-human}
fields=${FIELDS:-thesis-code thesis}
bin=${MAGEVO_BIN:-target/release/magevo}
preset=${PRESET:-thesis}
mkdir -p "$out"
echo "field,sampling,k,particles,distance_mm,fitness_mm,termination_reason,wall_s" > "$out/summary.csv.tmp"
for field in $fields; do
  for sampling in random lattice; do
    for k in $(seq 0 $((seeds - 1))); do
      if [ "$sampling" = random ]; then
        extra=(--set sampling.kind=random --set sampling.per_cell=10 --set "sampling.seed=$k")
      else
        # Shift the robot by k/seeds of a cell along y: the lattice's position relative to the grid.
        y=$(python3 -c "print(3.8552 + $k * 0.1 / $seeds)")
        extra=(--set sampling.kind=lattice --set "robot.origin_mm=[3.0027, $y, 1.7409]")
      fi
      d="$out/$field-$sampling-$k"
      "$bin" simulate --preset "$preset" --dim "$dim" --design "$design" --set "field.program=$field" "${extra[@]}" --out "$d" -q > /dev/null
      python3 - "$d/summary.json" "$field" "$sampling" "$k" >> "$out/summary.csv.tmp" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
print(f"{sys.argv[2]},{sys.argv[3]},{sys.argv[4]},{s['particles']},{s['distance_mm']:.5f},{s['fitness_mm']:.5f},{s['termination_reason']},{s['wall_s']:.1f}")
PY
    done
  done
done
mv "$out/summary.csv.tmp" "$out/summary.csv"
python3 - "$out/summary.csv" <<'PY'
import csv, statistics, sys
rows = list(csv.DictReader(open(sys.argv[1])))
for field in ("thesis-code", "thesis"):
    for sampling in ("random", "lattice"):
        d = [float(r["distance_mm"]) for r in rows if r["field"] == field and r["sampling"] == sampling]
        if d:
            print(f"{field:12s} {sampling:8s} n={len(d)} mean={statistics.mean(d):.3f} mm  sd={statistics.stdev(d) if len(d) > 1 else 0:.3f} mm  min={min(d):.3f}  max={max(d):.3f}")
PY
