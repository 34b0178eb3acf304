#!/usr/bin/env bash
# The Python package's tests: builds the abi3 wheel with maturin, installs it into a virtual
# environment with numpy, pytest and Ray, builds the magevo CLI (the tests compare against it), and
# runs pytest. The Ray tests start their own cluster (a head and two worker nodes, separate
# processes, on 127.0.0.1) and stop it; if pytest dies, the trap below stops whatever is left.
#
# Needs: the Rust toolchain and CPython >= 3.9 with pip (and the package index).
# Env: MAGEVO_PY_VENV (default python/.venv), PYTHON (default python3), CARGO_TARGET_DIR,
#      PYTEST_ARGS (extra pytest arguments).
set -euo pipefail
cd "$(dirname "$0")/.."
REPO=$(pwd)
PYTHON=${PYTHON:-python3}
VENV=${MAGEVO_PY_VENV:-$REPO/python/.venv}
TARGET=${CARGO_TARGET_DIR:-$REPO/target}
export CARGO_TARGET_DIR=$TARGET

WORK=$(mktemp -d "${TMPDIR:-/tmp}/magevo-pytest.XXXXXX")
export MAGEVO_RAY_PIDFILE=$WORK/ray-node-pids
cleanup() {
  # Stop the Ray node processes the tests started (each `ray start --block` leads its own process
  # group), even when pytest failed or was killed. Only these processes: not other Ray users'.
  if [ -f "$MAGEVO_RAY_PIDFILE" ]; then
    while read -r pid; do kill -TERM -- "-$pid" 2>/dev/null || true; done < "$MAGEVO_RAY_PIDFILE"
    sleep 2
    while read -r pid; do kill -KILL -- "-$pid" 2>/dev/null || true; done < "$MAGEVO_RAY_PIDFILE"
  fi
  rm -rf "$WORK"
}
trap cleanup EXIT INT TERM

if [ ! -x "$VENV/bin/python" ]; then
  "$PYTHON" -m venv "$VENV"
fi
PY=$VENV/bin/python
"$PY" -m pip install --quiet --disable-pip-version-check "maturin>=1.5,<2" "numpy>=1.21" "pytest>=7" "ray>=2.9"

echo "== building the wheel (maturin, abi3)"
(cd python && "$VENV/bin/maturin" build --release --quiet --out "$WORK/wheels")
"$PY" -m pip install --quiet --disable-pip-version-check --force-reinstall --no-deps "$WORK"/wheels/magevo-*.whl

echo "== building the magevo CLI (the tests compare against it)"
cargo build --release --quiet -p magevo --bin magevo
export MAGEVO_CLI=$TARGET/release/magevo

echo "== pytest"
# Run outside python/ so that `import magevo` is the installed wheel, not the source tree.
cd "$WORK"
"$PY" -m pytest -p no:cacheprovider -q ${PYTEST_ARGS:-} "$REPO/python/tests"
