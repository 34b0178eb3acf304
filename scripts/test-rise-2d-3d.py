#!/usr/bin/env python3
"""Tests scripts/rise-2d-3d.py --pair: each model's rise, and the heights side by side every
10 ms from landing, a model left out where its run had stopped."""

import importlib.util
import io
import os
import sys
import tempfile
from contextlib import redirect_stdout

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
spec = importlib.util.spec_from_file_location("rise_2d_3d", os.path.join(HERE, "rise-2d-3d.py"))
rise_2d_3d = importlib.util.module_from_spec(spec)
spec.loader.exec_module(rise_2d_3d)


def write(path, rows):
    with open(path, "w") as f:
        f.write("t_s,seg4_x_mm,seg4_z_mm\n")
        for t, z in rows:
            f.write(f"{t},0.0,{z}\n")


with tempfile.TemporaryDirectory() as tmp:
    t2, t3 = os.path.join(tmp, "2d.csv"), os.path.join(tmp, "3d.csv")
    # 2D: lands 1 mm below its start, climbs to 5 um below at 0.1 s and falls back; every 5 ms.
    write(t2, [(k * 0.005, 1.0 if k == 0 else (0.995 if k == 20 else 0.0)) for k in range(41)])
    # 3D: the same, but 2 um above its start at 0.1 s, where its run stops.
    write(t3, [(k * 0.005, 1.0 if k == 0 else (1.002 if k == 20 else 0.0)) for k in range(21)])
    summaries, rows = rise_2d_3d.pair_table(t2, t3)
    (l2, r2, at2, end2), (l3, r3, at3, end3) = summaries
    assert (l2, l3) == ("2D", "3D")
    assert abs(r2 + 5.0) < 1e-9 and at2 == 0.1 and end2 == 0.2, summaries
    assert abs(r3 - 2.0) < 1e-9 and at3 == 0.1 and end3 == 0.1, summaries
    assert sorted(rows) == list(range(5, 21)), sorted(rows)
    assert abs(rows[10]["2D"] + 5.0) < 1e-9 and abs(rows[10]["3D"] - 2.0) < 1e-9, rows[10]
    assert abs(rows[5]["2D"] + 1000.0) < 1e-9, rows[5]
    # After 0.1 s only the 2D run has rows.
    assert "3D" not in rows[11] and abs(rows[20]["2D"] + 1000.0) < 1e-9, rows[20]
    out = io.StringIO()
    with redirect_stdout(out):
        rise_2d_3d.pair(t2, t3)
    text = out.getvalue()
    assert "2D: rise -5.0 µm at 0.1000 s, run ends at 0.2000 s" in text, text
    assert "3D: rise 2.0 µm at 0.1000 s, run ends at 0.1000 s" in text, text
    assert "| 0.10 | -5.0 | 2.0 |" in text and "| 0.20 | -1000.0 |  |" in text, text

print("rise-2d-3d --pair: ok")
