#!/usr/bin/env python3
"""Does the fast model predict the slow one? Random designs of the walker in 2D and in 3D.

N designs are drawn uniformly in the components encoding's box ([-1, 1] per component, 9
segments) from a seeded generator, and each is simulated by `magevo simulate` in 2D and in 3D at
one preset (default `thesis`, the default of simulate and verify), the 3D runs on half of the
strip against the mirror plane (`domain.mirror_x=on`, which moves the distance by 2e-6 relative
on the human design, docs/keys.md). The table OUT/points.csv has one row per design (its values,
each model's fitness, distance, reason and the central segment's rise after landing);
OUT/summary.txt gives how many designs end each way in each model, and over the designs that
complete in both the Spearman and Pearson correlations of the distances, their differences, and
the range of the central segment's rise (how far below the height rule's limit they stay).

Every simulation goes to OUT/<design>/<model>/ and is skipped when its summary.json exists, so an
interrupted study continues where it stopped.

  python3 scripts/random-2d-3d.py --out results/random-2d-3d [--designs 20] [--seed 1]
      [--preset thesis] [--jobs 2] [--magevo target/release/magevo] [--duration S]
"""

import argparse
import csv
import os
import random
import sys
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from walker_study import central_rise, pearson, read_trajectory, simulate_once, spearman

MODELS = {"2d": ["--dim", "2"], "3d": ["--dim", "3", "--set", "domain.mirror_x=on"]}


def simulate(a, design, model, out):
    # One thread each: --jobs simulations share the cores.
    args = [a.magevo, "simulate", "-q", "--threads", "1", "--preset", a.preset, "--design", ",".join(repr(v) for v in design)]
    args += MODELS[model]
    if a.duration is not None:
        args += ["--duration", str(a.duration)]
    s = simulate_once(args, out)
    s["rise_um"], _ = central_rise(*read_trajectory(out / "trajectory.csv"))
    return s


def summary_lines(a, names, results):
    """The summary of the study: outcomes per model, then the designs completing in both."""
    reason = {(n, m): results[(n, m)]["termination_reason"] for n in names for m in MODELS}
    pairs = Counter((reason[(n, "2d")], reason[(n, "3d")]) for n in names)
    lines = [
        f"{a.designs} random designs (seed {a.seed}, components uniform in [-1, 1]), preset {a.preset}",
        "outcomes (2D, 3D): " + ", ".join(f"{x} / {y}: {c}" for (x, y), c in sorted(pairs.items())),
    ]
    both = [n for n in names if all(reason[(n, m)] == "completed" for m in MODELS)]
    only = {m: [n for n in names if reason[(n, m)] == "completed" and n not in both] for m in MODELS}
    lines.append(f"complete in both models: {len(both)}; in 2D only: {len(only['2d'])}; in 3D only: {len(only['3d'])}")
    if len(both) < 3:
        return lines
    d2 = [results[(n, "2d")]["distance_mm"] for n in both]
    d3 = [results[(n, "3d")]["distance_mm"] for n in both]
    diff = [y - x for x, y in zip(d2, d3)]
    absd = sorted(abs(x) for x in diff)
    median = (absd[(len(absd) - 1) // 2] + absd[len(absd) // 2]) / 2
    r2 = [results[(n, "2d")]["rise_um"] for n in both]
    r3 = [results[(n, "3d")]["rise_um"] for n in both]
    lines += [
        f"Spearman correlation of the 2D and 3D distances over those {len(both)}: {spearman(d2, d3):.3f} (Pearson {pearson(d2, d3):.3f})",
        f"their 2D distances: {min(d2):+.4f} to {max(d2):+.4f} mm",
        f"3D - 2D distance: mean {sum(diff) / len(diff):+.4f} mm, median |3D - 2D| {median:.4f} mm, range {min(diff):+.4f} to {max(diff):+.4f} mm",
        f"central segment's rise after landing: 2D {min(r2):.1f} to {max(r2):.1f} um, 3D {min(r3):.1f} to {max(r3):.1f} um, mean 3D - 2D {sum(y - x for x, y in zip(r2, r3)) / len(r2):+.1f} um",
    ]
    return lines


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--designs", type=int, default=20)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--preset", default="thesis")
    p.add_argument("--jobs", type=int, default=1)
    p.add_argument("--magevo", default="target/release/magevo")
    p.add_argument("--duration", type=float, help="simulated time, s (default: the preset's; for a quick try)")
    a = p.parse_args()
    rng = random.Random(a.seed)
    # Six decimals: the values given to `simulate --design` and written to points.csv alike.
    designs = [[round(rng.uniform(-1.0, 1.0), 6) for _ in range(18)] for _ in range(a.designs)]
    names = [f"design{k:02d}" for k in range(a.designs)]
    with ThreadPoolExecutor(max_workers=a.jobs) as pool:
        futures = {
            (name, model): pool.submit(simulate, a, design, model, a.out / name / model)
            for name, design in zip(names, designs)
            for model in MODELS
        }
        results = {}
        for key, fut in futures.items():
            try:
                s = fut.result()
            except RuntimeError as e:
                sys.exit(str(e))
            results[key] = s
            print(f"{key[0]} {key[1]}: {s['fitness_mm']:.4f} mm ({s['termination_reason']}, {s['wall_s']:.0f} s)")
    path = a.out / "points.csv"
    tmp = path.with_suffix(".csv.tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        header = ["design"] + [f"x{i + 1}" for i in range(18)]
        for model in MODELS:
            header += [f"{model}_fitness_mm", f"{model}_distance_mm", f"{model}_reason", f"{model}_rise_um"]
        w.writerow(header)
        for name, design in zip(names, designs):
            row = [name] + design
            for model in MODELS:
                s = results[(name, model)]
                row += [s["fitness_mm"], s["distance_mm"], s["termination_reason"], f"{s['rise_um']:.3f}"]
            w.writerow(row)
    os.replace(tmp, path)
    text = "\n".join(summary_lines(a, names, results)) + "\n"
    tmp = a.out / "summary.txt.tmp"
    tmp.write_text(text)
    os.replace(tmp, a.out / "summary.txt")
    print(text, end="")


if __name__ == "__main__":
    main()
