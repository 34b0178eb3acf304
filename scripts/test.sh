#!/usr/bin/env bash
# The test command of the README: every Rust test in release mode (physics tests are sized for it),
# scripts/compare-runs.py, scripts/walker_study.py, rise-2d-3d.py --pair, screen-2d-3d.py and
# screen-select.py, then
# the Python package and Ray cluster tests.
# MAGEVO_SKIP_PYTHON=1 skips the latter.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo test --release   # the default members: every crate but the Python extension
scripts/test-compare-runs.sh   # scripts/compare-runs.py (the study is tested in crates/cli/tests/study.rs)
python3 scripts/test-walker-study.py   # scripts/walker_study.py, shared by the study scripts
python3 scripts/test-rise-2d-3d.py   # scripts/rise-2d-3d.py --pair
python3 scripts/test-screen-2d-3d.py   # scripts/screen-2d-3d.py, with a stand-in for magevo
python3 scripts/test-screen-select.py   # scripts/screen-select.py, with a stand-in for magevo
if [ "${MAGEVO_SKIP_PYTHON:-0}" != "1" ] && [ -x scripts/test-python.sh ]; then
  scripts/test-python.sh
fi
