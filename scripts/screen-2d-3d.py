#!/usr/bin/env python3
"""Does a 2D check under small fabrication errors predict which 2D winners fail in 3D?

For every run in results/ whose best design was simulated in 3D (`magevo verify --dim 3`, the
verify/ folder, or `magevo simulate --run RUN --dim 3 --out RUN/3d-best`) and whose search did
not itself screen its bests (`[multi_fidelity]` with `fitness.robust`), the best design is
simulated again in 2D, in the scenario of that 3D check, K times with every segment's
magnetization turned by its own uniform angle in ±ANGLE degrees (`fitness.robust`, drawn from the
design's bits, so each run gives the same draws every time: docs/robustness.md). The screen
passes when all K copies complete; it predicts that the design holds in 3D. The table OUT/points.csv
has one row per run (the 3D outcome, the screen's outcome, its copies' fitnesses); OUT/summary.txt
counts the four cases and names the runs the screen gets wrong, then the share that fails in 3D
of all designs, of those that pass, of those whose centre stays MARGIN inside the height rule's
6.6 µm in 2D, and of those that do both. A run that repeats another
evaluation for evaluation (the same best design, the same 3D check) is counted once, under the
first of them.

The scenario of the 3D check: for verify/, the run's own with verify.json's overrides (less the
dimension); for 3d-best/, the run's own with the height rule's `max_rise_mm` and
`height_from_s` of 3d-best/scenario.resolved.toml (the only keys those checks set). Each screen
goes to RUN/screen-2d-angle<ANGLE>/ and is skipped when its summary.json exists.

  python3 scripts/screen-2d-3d.py [--results results] [--out RESULTS/screen-2d-3d] [--angle 2] [--copies 8]
      [--margin-um 25] [--jobs 2] [--magevo target/release/magevo]
"""

import argparse
import json
import os
from concurrent.futures import ThreadPoolExecutor

from walker_study import (central_rise, distinct_checked_runs, read_trajectory, simulate_run,
                          write_atomically, write_rows)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def screen(a, run, sets):
    return simulate_run(a.magevo, run, 2, os.path.join(run, f"screen-2d-angle{a.angle:g}"), sets,
                        screen=(a.copies, a.angle))["robust"]


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--results", default=os.path.join(ROOT, "results"))
    p.add_argument("--out", default=None, help="default: RESULTS/screen-2d-3d")
    p.add_argument("--angle", type=float, default=2.0)
    p.add_argument("--copies", type=int, default=8)
    p.add_argument("--margin-um", type=float, default=25.0,
                   help="the margin of the summary's last rows: the 2D rise at most 6.6 µm less this")
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--magevo", default=os.path.join(ROOT, "target", "release", "magevo"))
    a = p.parse_args()
    a.out = a.out or os.path.join(a.results, "screen-2d-3d")
    runs = distinct_checked_runs(a.results)
    with ThreadPoolExecutor(a.jobs) as pool:
        robust = list(pool.map(lambda r: screen(a, r[0], r[3]), runs))
    os.makedirs(a.out, exist_ok=True)
    rows = []
    for (run, reason3, dist3, _), r in zip(runs, robust):
        copies = r["perturbation_fitness_mm"]
        rise2, _ = central_rise(*read_trajectory(os.path.join(run, "gait", "best_trajectory.csv")))
        rows.append(dict(run=os.path.relpath(run, a.results),
                         outcome_3d=reason3, distance_3d_mm=dist3, rise_2d_um=rise2,
                         screen="pass" if r["worst_reason"] == "completed" else "fail",
                         screen_worst_reason=r["worst_reason"],
                         # A completed copy walks at most the backward limit (0.3 mm) backward; a
                         # stopped one scores the penalty, -3 mm·s over its time: below -15 mm.
                         copies_failed=sum(1 for c in copies if c < -1.0),
                         screen_mean_mm=r["fitness_mm"],
                         copies_mm=" ".join(f"{c:.4f}" for c in copies)))
    write_rows(os.path.join(a.out, f"points-angle{a.angle:g}.csv"), rows)
    holds = lambda r: r["outcome_3d"] == "completed"
    cases = {(s, h): [r for r in rows if r["screen"] == s and holds(r) == h]
             for s in ("pass", "fail") for h in (True, False)}
    passed = cases[("pass", True)] + cases[("pass", False)]
    limit = 6.6 - a.margin_um
    inside = lambda r: r["rise_2d_um"] <= limit

    def share(label, sel, names=True):
        """How many of `sel` fail in 3D, and (with `names`) which."""
        bad = [r["run"] for r in sel if not holds(r)]
        line = f"{label}: {len(bad)} of {len(sel)} fail in 3D" + (
            f" ({100 * len(bad) / len(sel):.1f}%)" if sel else "")
        return line + ("  " + " ".join(bad) if names else "")

    lines = [
        f"{len(rows)} distinct best designs simulated in 3D; screen: {a.copies} copies in 2D, "
        f"each segment's magnetization turned by up to ±{a.angle:g}°, pass = all complete",
        f"screen passes, holds in 3D:  {len(cases[('pass', True)])}",
        f"screen passes, fails in 3D:  {len(cases[('pass', False)])}  "
        + " ".join(r["run"] for r in cases[("pass", False)]),
        f"screen fails, holds in 3D:   {len(cases[('fail', True)])}  "
        + " ".join(r["run"] for r in cases[("fail", True)]),
        f"screen fails, fails in 3D:   {len(cases[('fail', False)])}",
        share("all designs", rows, names=False),
        share("the designs that pass the screen", passed, names=False),
        share(f"the 2D rise (gait/best_trajectory.csv) at most {limit:g} µm (a {a.margin_um:g} µm margin)",
              [r for r in rows if inside(r)]),
        share("both", [r for r in passed if inside(r)]),
    ]
    write_atomically(os.path.join(a.out, f"summary-angle{a.angle:g}.txt"), "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
