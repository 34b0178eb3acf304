#!/usr/bin/env python3
"""The central segment's rise in 2D and in 3D, side by side, for every 2D best in results/ that
was checked in 3D (`magevo verify --dim 3`, the verify/ folders).

Usage: scripts/rise-2d-3d.py [--markdown]
       scripts/rise-2d-3d.py --pair 2D_TRAJECTORY 3D_TRAJECTORY

With --pair, two trajectories of one design (any trajectory.csv that magevo writes): each one's
rise and its time, then the central segment's height above its start every 10 ms from landing,
side by side.

Reads only committed files: a run's gait/best_trajectory.csv (its best design in 2D, in the run's
own scenario) and verify/rank1_trajectory.csv (the same design in 3D), and verify/verify.csv for the
3D outcome. The rise is the central segment's highest mean height after landing (t >= 0.05 s, the
walker falls onto the floor first) above its height at t = 0, which is what the thesis's height
rule compares with 6.6 um; a 3D run the rule stopped ends at the moment it tripped, so its rise is
the rise up to then. Times are those of the highest point.
"""

import csv
import glob
import os
import sys

from walker_study import central_rise, read_trajectory

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def rise(path):
    """The central rise (um), the time of its highest point and the run's end time (s)."""
    header, data = read_trajectory(path)
    rise_um, at = central_rise(header, data)
    return rise_um, at, data[-1][0]


def main():
    out = []
    for vdir in sorted(glob.glob(os.path.join(ROOT, "results", "*", "seed*", "verify"))):
        run = os.path.dirname(vdir)
        t2 = os.path.join(run, "gait", "best_trajectory.csv")
        t3 = os.path.join(vdir, "rank1_trajectory.csv")
        if not (os.path.exists(t2) and os.path.exists(t3)):
            continue
        with open(os.path.join(vdir, "verify.csv")) as f:
            v = [r for r in csv.DictReader(f) if r["rank"] == "1"][0]
        r2, at2, end2 = rise(t2)
        r3, at3, end3 = rise(t3)
        out.append(dict(run=os.path.relpath(run, os.path.join(ROOT, "results")), rise2=r2, at2=at2,
                        rise3=r3, at3=at3, end3=end3, reason=v["verify_reason"],
                        dist2=float(v["search_fitness_mm"]), dist3=float(v["verify_distance_mm"])))
    print("| run | 2D rise (µm) | at (s) | 3D rise (µm) | at (s) | 3D outcome (ends at s) | 2D / 3D distance (mm) |")
    print("|---|---|---|---|---|---|---|")
    for r in out:
        print(f'| {r["run"]} | {r["rise2"]:.1f} | {r["at2"]:.3f} | {r["rise3"]:.1f} | {r["at3"]:.3f} | '
              f'{r["reason"]} ({r["end3"]:.3f}) | {r["dist2"]:.3f} / {r["dist3"]:.3f} |')
    fail = [r for r in out if r["reason"] == "height"]
    ok = [r for r in out if r["reason"] == "completed"]
    mean = lambda xs: sum(xs) / len(xs) if xs else float("nan")
    print()
    print(f"{len(out)} runs; {len(fail)} break the height rule in 3D. Mean 2D rise: "
          f"{mean([r['rise2'] for r in fail]):.1f} µm for those, {mean([r['rise2'] for r in ok]):.1f} µm "
          f"for the {len(ok)} that complete; mean 3D rise of the completing ones "
          f"{mean([r['rise3'] for r in ok]):.1f} µm; the 3D − 2D rise: "
          f"{mean([r['rise3'] - r['rise2'] for r in fail]):.1f} µm (failing) vs "
          f"{mean([r['rise3'] - r['rise2'] for r in ok]):.1f} µm (completing).")
    print("2D rise of the failing designs, sorted:", sorted(round(r["rise2"], 1) for r in fail))
    print("2D rise of the completing designs, sorted:", sorted(round(r["rise2"], 1) for r in ok))


def pair_table(t2, t3):
    """One design's rise in two trajectories, each as (label, rise um, its time s, end time s),
    and the central segment's height above its start (um) every 10 ms from landing to 0.2 s, as
    {step in units of 10 ms: {label: height}}, a model missing where its run had stopped."""
    summaries, rows = [], {}
    for label, path in (("2D", t2), ("3D", t3)):
        header, data = read_trajectory(path)
        r, at = central_rise(header, data)
        summaries.append((label, r, at, data[-1][0]))
        zc = header.index("seg4_z_mm")
        for k in range(5, 21):
            t = k / 100
            near = min(data, key=lambda row: abs(row[0] - t))
            if abs(near[0] - t) < 1e-3:
                rows.setdefault(k, {})[label] = 1e3 * (near[zc] - data[0][zc])
    return summaries, rows


def pair(t2, t3):
    """Prints pair_table: the two rises, then the heights side by side."""
    summaries, rows = pair_table(t2, t3)
    for (label, r, at, end), path in zip(summaries, (t2, t3)):
        print(f"{label}: rise {r:.1f} µm at {at:.4f} s, run ends at {end:.4f} s ({path})")
    print("| t (s) | 2D, central segment above its start (µm) | 3D (µm) |")
    print("|---|---|---|")
    fmt = lambda v: "" if v is None else f"{v:.1f}"
    for k in sorted(rows):
        print(f"| {k / 100:.2f} | {fmt(rows[k].get('2D'))} | {fmt(rows[k].get('3D'))} |")


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] == "--pair":
        pair(sys.argv[2], sys.argv[3])
    else:
        main()
