#!/usr/bin/env python3
"""Tests scripts/walker_study.py, which the study scripts share: the Spearman correlation (ties
at their mean rank), the central segment's rise (after landing; the whole record of a run stopped
before it), and simulate_once (runs a command once per folder, again when it was cancelled, names
it when it fails)."""

import os
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from walker_study import central_rise, ranks, simulate_once, spearman  # noqa: E402


def close(a, b):
    return abs(a - b) < 1e-12


assert ranks([3.0, 1.0, 3.0, 2.0]) == [3.5, 1.0, 3.5, 2.0]
assert close(spearman([1, 2, 3, 4], [10, 20, 30, 40]), 1.0)
assert close(spearman([1, 2, 3, 4], [4, 3, 2, 1]), -1.0)
# Ranks [1, 2, 3] against [1.5, 1.5, 3]: covariance 1.5 over sqrt(2 * 1.5).
assert close(spearman([1, 2, 3], [5, 5, 9]), 1.5 / 3.0 ** 0.5)

header = ["t_s", "seg4_z_mm"]
landed = [[0.0, 1.0], [0.02, 1.5], [0.05, 0.9], [0.1, 0.95], [0.2, 0.92]]
rise, at = central_rise(header, landed)
assert close(rise, -50.0) and at == 0.1, (rise, at)  # the 1.5 mm before landing does not count
stopped = [[0.0, 1.0], [0.01, 1.02], [0.02, 1.01]]
rise, at = central_rise(header, stopped)
assert close(rise, 20.0) and at == 0.01, (rise, at)

with tempfile.TemporaryDirectory() as tmp:
    out = os.path.join(tmp, "sim")
    # A stand-in for `magevo simulate`: writes summary.json into the folder after --out.
    fake = [sys.executable, "-c", "import sys, os, json; d = sys.argv[-1]; os.makedirs(d); "
            "json.dump({'n': len(os.listdir(os.path.dirname(d)))}, open(os.path.join(d, 'summary.json'), 'w'))"]
    assert simulate_once(fake, out) == {"n": 1}
    # Finished: not run again (this command would fail).
    assert simulate_once([sys.executable, "-c", "raise SystemExit(3)"], out) == {"n": 1}
    # A run cancelled by a signal (the study stopped) is no result: it runs again.
    cancelled = os.path.join(tmp, "cancelled")
    os.makedirs(cancelled)
    with open(os.path.join(cancelled, "summary.json"), "w") as f:
        f.write('{"termination_reason": "cancelled"}')
    rerun = [sys.executable, "-c", "import sys, os, json; d = sys.argv[-1]; "
             "json.dump({'termination_reason': 'completed'}, open(os.path.join(d, 'summary.json'), 'w'))"]
    assert simulate_once(rerun, cancelled) == {"termination_reason": "completed"}
    try:
        simulate_once([sys.executable, "-c", "import sys; sys.exit('no such design')"], os.path.join(tmp, "bad"))
        raise AssertionError("a failed simulation must raise")
    except RuntimeError as e:
        assert "no such design" in str(e), e

print("test-walker-study: ok")
