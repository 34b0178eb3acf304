#!/usr/bin/env bash
# Tests `scripts/study.sh --status` and `--list` on a made-up results folder: a finished and
# verified run, an interrupted one, one killed before its first generation, the rest not started.
set -euo pipefail
cd "$(dirname "$0")/.."
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
header="generation,evaluations,best_mm,best_so_far_mm,mean_mm,sigma"
run() { # run DIR STATUS [LAST_ROW]
  mkdir -p "$tmp/$1"
  printf '{\n  "label": "x",\n  "status": "%s"\n}\n' "$2" > "$tmp/$1/run.json"
  { echo "$header"; [ -z "${3:-}" ] || echo "$3"; } > "$tmp/$1/generations.csv"
}
run cmaes-thesis/seed1 finished "99,1200,2.1,2.5,1.0,0.3"
mkdir -p "$tmp/cmaes-thesis/seed1/verify" && echo '{}' > "$tmp/cmaes-thesis/seed1/verify/verify.json"
run cmaes-thesis/seed2 interrupted "66,804,1.9,2.0218,1.0,0.5"
run ga-thesis/seed1 running

fail() { echo "test-study-status: $*" >&2; exit 1; }
status=$(MAGEVO_RESULTS="$tmp" scripts/study.sh --status | sed 's/  */ /g')
expect() { grep -qxF "$1" <<< "$status" || fail "no line \"$1\" in:"$'\n'"$status"; }
expect "$tmp/cmaes-thesis/seed1 finished after 100 generations, best so far 2.5000 mm, verified in 3D"
expect "$tmp/cmaes-thesis/seed2 interrupted after 67 generations, best so far 2.0218 mm"
expect "$tmp/ga-thesis/seed1 running after 0 generations, best so far none"
expect "$tmp/cmaes-thesis/seed3 not started"
expect "1 of 46 runs finished, 2 started and not finished"

list=$(MAGEVO_RESULTS="$tmp" scripts/study.sh --list)
[ "$(wc -l <<< "$list")" = 46 ] || fail "--list gave $(wc -l <<< "$list") runs, expected 46"
[ "$(head -n 1 <<< "$list")" = "$tmp/cmaes-thesis/seed1" ] || fail "--list starts with $(head -n 1 <<< "$list")"
[ "$(sort <<< "$list" | uniq -d)" = "" ] || fail "--list names a run twice"
echo "test-study-status: ok"
