#!/usr/bin/env bash
# Does a study's winner walk on past the 0.2 s fitness window, or stall? For every study of
# scripts/study.sh whose seeds have all finished, the best seed's design (the highest fitness in
# best.toml) and the human design are simulated in that run's own scenario (`simulate --run`), in
# 2D for 1.2 s (twelve cycles of the 10 Hz field) without the height rule, into
# RUN/long-1.2s/best and RUN/long-1.2s/human; the report draws them under "Longer simulations".
# Simulations already there are kept. scripts/study.sh calls it after each run it takes and at its end. Then results/long-1.2s/studies.csv gets one row per study:
# the central segment's distance at 0.2, 0.6 and 1.2 s for its best design and the human design.
#
#   scripts/walks-on.sh      (MAGEVO_BIN: the binary, default target/release/magevo;
#                             MAGEVO_RESULTS: the results folder, default results)
#
# A simulation that fails is reported and the others go on; the exit status is then 1.
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${MAGEVO_BIN:-target/release/magevo}
results=${MAGEVO_RESULTS:-results}
duration=1.2
[ -x "$bin" ] || { echo "walks-on: no magevo binary at $bin (cargo build --release -p magevo)" >&2; exit 2; }

# distance_at TRAJECTORY T: the central segment's move along +y from t = 0 to the sample nearest
# T, in mm (trajectory.csv: t_s, then seg<k>_y_mm and seg<k>_z_mm for each segment).
distance_at() {
  awk -F, -v t="$2" '
    NR == 1 { c = 2 + 2 * int((NF - 1) / 4); next }
    NR == 2 { y0 = $c }
    { d = $1 - t; if (d < 0) d = -d; if (gap == "" || d < gap) { gap = d; y = $c } }
    END { printf "%.3f", y - y0 }' "$1"
}
done_in() { [ -f "$1/summary.json" ] && [ -f "$1/trajectory.csv" ]; }

mapfile -t dirs < <(MAGEVO_RESULTS="$results" scripts/study.sh --list)
mkdir -p "$results/long-1.2s"
csv=$results/long-1.2s/studies.csv
tmp=$(mktemp "$csv.XXXXXX")
trap 'rm -f "$tmp"' EXIT
echo "study,run,best_mm_0.2s,best_mm_0.6s,best_mm_1.2s,human_mm_0.2s,human_mm_0.6s,human_mm_1.2s" > "$tmp"
failed=0
for study in $(printf '%s\n' "${dirs[@]}" | sed 's#/[^/]*$##' | uniq); do
  best_dir="" best_f="" complete=true
  for d in "${dirs[@]}"; do
    [ "${d%/*}" = "$study" ] || continue
    grep -q '"status": "finished"' "$d/run.json" 2>/dev/null || { complete=false; break; }
    f=$(grep -m 1 '^fitness_mm = ' "$d/best.toml" | cut -d' ' -f3)
    if [ -z "$best_f" ] || awk -v a="$f" -v b="$best_f" 'BEGIN { exit !(a > b) }'; then
      best_f=$f best_dir=$d
    fi
  done
  $complete || { echo "skip   ${study#"$results"/}: not every seed has finished"; continue; }
  # The best design and the human design side by side, one per core.
  pids=()
  for design in best human; do
    out=$best_dir/long-${duration}s/$design
    done_in "$out" && continue
    which=(); [ "$design" = human ] && which=(--design human)
    echo "simulate $out"
    "$bin" simulate --run "$best_dir" "${which[@]}" --dim 2 --duration "$duration" \
      --set fitness.height_rule.rule=none --out "$out" -q > /dev/null &
    pids+=($!)
  done
  for p in "${pids[@]}"; do wait "$p" || true; done
  row="${study#"$results"/},${best_dir##*/}"
  for design in best human; do
    out=$best_dir/long-${duration}s/$design
    if ! done_in "$out"; then
      echo "failed $out: no trajectory written" >&2
      failed=1
      continue 2
    fi
    for t in 0.2 0.6 1.2; do row+=",$(distance_at "$out/trajectory.csv" "$t")"; done
  done
  echo "$row" >> "$tmp"
done
mv "$tmp" "$csv"
trap - EXIT
cat "$csv"
exit $failed
