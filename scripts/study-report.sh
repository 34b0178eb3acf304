#!/usr/bin/env bash
# The study's report from the committed run directories alone: every results/<study>/seed<N>/ that
# has a run.json, in the order scripts/study.sh runs the studies, into results/report/
# (figures as PNG and SVG, report.html, summary.md).
# Usage: scripts/study-report.sh [OUT]
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-results/report}
bin=${MAGEVO_BIN:-target/release/magevo}
[ -x "$bin" ] || cargo build --release -p magevo
dirs=()
for study in cmaes-thesis ga-thesis cmaes-restart-thesis cmaes-thesis-code ga-thesis-code \
             cmaes-restart-thesis-code cmaes-no-height cmaes-direction cmaes-levels cmaes-human-start cmaes-20hz; do
  for d in results/"$study"/seed*; do
    [ -f "$d/run.json" ] && dirs+=("$d")
  done
done
[ ${#dirs[@]} -gt 0 ] || { echo "no run directories under results/" >&2; exit 1; }
"$bin" report "${dirs[@]}" --out "$out"
