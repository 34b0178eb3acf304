#!/usr/bin/env python3
"""Does the fast model predict the slow one? Random designs of the walker in 2D and in 3D.

N designs are drawn uniformly in the components encoding's box ([-1, 1] per component, 9
segments) from a seeded generator, and each is simulated by `magevo simulate` in 2D and in 3D at
one preset (default `thesis`, the default of simulate and verify), the 3D runs on half of the
strip against the mirror plane (`domain.mirror_x=on`, which moves the distance by 2e-6 relative
on the human design, docs/keys.md). The table OUT/points.csv has one row per design (its values,
each model's fitness, distance and reason); OUT/summary.txt gives, over the designs that
complete in both models, the Spearman rank correlation of the distances, and how many designs
fail a rule in one model and not the other.

Every simulation goes to OUT/<design>/<model>/ and is skipped when its summary.json exists, so an
interrupted study continues where it stopped.

  python3 scripts/random-2d-3d.py --out results/random-2d-3d [--designs 20] [--seed 1]
      [--preset thesis] [--jobs 2] [--magevo target/release/magevo] [--duration S]
"""

import argparse
import csv
import json
import os
import random
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

MODELS = {"2d": ["--dim", "2"], "3d": ["--dim", "3", "--set", "domain.mirror_x=on"]}


def ranks(values):
    """Ranks from 1, ties given their mean rank."""
    order = sorted(range(len(values)), key=lambda i: values[i])
    r = [0.0] * len(values)
    i = 0
    while i < len(order):
        j = i
        while j + 1 < len(order) and values[order[j + 1]] == values[order[i]]:
            j += 1
        for k in range(i, j + 1):
            r[order[k]] = (i + j) / 2 + 1
        i = j + 1
    return r


def spearman(a, b):
    ra, rb = ranks(a), ranks(b)
    n = len(a)
    ma, mb = sum(ra) / n, sum(rb) / n
    cov = sum((x - ma) * (y - mb) for x, y in zip(ra, rb))
    va = sum((x - ma) ** 2 for x in ra)
    vb = sum((y - mb) ** 2 for y in rb)
    return cov / (va * vb) ** 0.5


def simulate(a, design, model, out):
    summary = out / "summary.json"
    if summary.is_file():
        return json.loads(summary.read_text())
    args = [a.magevo, "simulate", "-q", "--preset", a.preset, "--design", ",".join(repr(v) for v in design)]
    args += ["--out", str(out)] + MODELS[model]
    if a.duration is not None:
        args += ["--duration", str(a.duration)]
    done = subprocess.run(args, capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"{' '.join(args)} failed:\n{done.stderr}")
    return json.loads(summary.read_text())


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
            s = fut.result()
            results[key] = s
            print(f"{key[0]} {key[1]}: {s['fitness_mm']:.4f} mm ({s['termination_reason']}, {s['wall_s']:.0f} s)")
    path = a.out / "points.csv"
    tmp = path.with_suffix(".csv.tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        header = ["design"] + [f"x{i + 1}" for i in range(18)]
        for model in MODELS:
            header += [f"{model}_fitness_mm", f"{model}_distance_mm", f"{model}_reason"]
        w.writerow(header)
        for name, design in zip(names, designs):
            row = [name] + design
            for model in MODELS:
                s = results[(name, model)]
                row += [s["fitness_mm"], s["distance_mm"], s["termination_reason"]]
            w.writerow(row)
    os.replace(tmp, path)
    both = [n for n in names if all(results[(n, m)]["termination_reason"] == "completed" for m in MODELS)]
    only = {
        m: [n for n in names if results[(n, m)]["termination_reason"] == "completed" and n not in both]
        for m in MODELS
    }
    lines = [
        f"{a.designs} random designs (seed {a.seed}, components uniform in [-1, 1]), preset {a.preset}",
        f"complete in both models: {len(both)}; in 2D only: {len(only['2d'])}; in 3D only: {len(only['3d'])}",
    ]
    if len(both) >= 3:
        d2 = [results[(n, "2d")]["distance_mm"] for n in both]
        d3 = [results[(n, "3d")]["distance_mm"] for n in both]
        lines.append(f"Spearman correlation of the 2D and 3D distances over those {len(both)}: {spearman(d2, d3):.3f}")
        diff = [y - x for x, y in zip(d2, d3)]
        lines.append(f"3D - 2D distance: mean {sum(diff) / len(diff):+.4f} mm, range {min(diff):+.4f} to {max(diff):+.4f} mm")
    text = "\n".join(lines) + "\n"
    tmp = a.out / "summary.txt.tmp"
    tmp.write_text(text)
    os.replace(tmp, a.out / "summary.txt")
    print(text, end="")


if __name__ == "__main__":
    main()
