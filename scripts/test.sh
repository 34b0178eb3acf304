#!/usr/bin/env bash
# The test command of the README: every Rust test in release mode (physics tests are sized for it),
# the study script's bookkeeping, then the Python package and Ray cluster tests.
# MAGEVO_SKIP_PYTHON=1 skips the latter.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo test --release   # the default members: every crate but the Python extension
scripts/test-study.sh   # the study script: --status, --list and its steps (with a stand-in binary)
if [ "${MAGEVO_SKIP_PYTHON:-0}" != "1" ] && [ -x scripts/test-python.sh ]; then
  scripts/test-python.sh
fi
