#!/usr/bin/env python3
"""Checks the fronts of a multi-objective walker study in the slower models.

For each study folder given (results/nsga2-directions, say), the fronts of all its seeds
(seed*/front.csv) are pooled, the members that broke a rule in the search (reason other than
"completed" in evaluations.jsonl) left out, and reduced to their non-dominated members
(distance walked, maximised, against distinct directions, minimised); each pooled member and
the human design are then simulated

  - in 3D, in the run's own scenario (`simulate --run SEED_DIR --dim 3`), half of the strip
    against the mirror plane (`domain.mirror_x=on`, which moves the distance by 2e-6
    relative on the human design, docs/keys.md), and
  - in 2D at the `accurate` preset as it was when the check ran (`simulate --dim 2` with the
    friction floor, [2, 2, 8] per cell and the final-step check spelled out: the preset has since
    gained `physics.strain_update = "shape-gradient"` and `physics.particle_floor_mm = 0.3`,
    which the recorded column predates).

Each simulation goes to STUDY/front-check/<name>/<model>/ and is skipped when its summary.json
exists, so an interrupted check continues where it stopped. The table STUDY/front-check.csv
is written (atomically) at the end: one row per pooled member, then the human design.

  python3 scripts/mo-front-3d.py results/nsga2-directions results/nsga2-directions-human \
      [--jobs 2] [--threads 1] [--magevo target/release/magevo] [--duration S]
"""

import argparse
import csv
import json
import os
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from walker_study import simulate_once

MODELS = {
    # name: (extra arguments, whether the run's own scenario is used)
    "3d-thesis": (["--dim", "3", "--set", "domain.mirror_x=on"], True),
    "2d-accurate": (["--dim", "2", "--set", 'boundary.floor={ rule = "friction", mu = 1.0 }',
                     "--set", "sampling.per_cell_per_axis=[2, 2, 8]",
                     "--set", "fitness.check_final_step=true"], False),
}


def reasons(seed_dir: Path):
    """Each evaluated design's termination reason, by its genes."""
    out = {}
    with open(seed_dir / "evaluations.jsonl") as f:
        for line in f:
            e = json.loads(line)
            out[tuple(e["design"])] = e["reason"]
    return out


def pooled_front(study: Path):
    """The non-dominated members of all seeds' fronts that completed their simulation, most
    directions first. A front keeps a design that broke a rule (a flip, scored by the penalty)
    where no design with as few directions does better; such members are left out here."""
    members = []
    for seed_dir in sorted(d for d in study.glob("seed*") if d.is_dir()):
        front = seed_dir / "front.csv"
        if not front.is_file():
            continue
        reason = reasons(seed_dir)
        with open(front, newline="") as f:
            for k, row in enumerate(csv.DictReader(f)):
                genes = tuple(float(v) for key, v in row.items() if key.startswith("x"))
                if reason.get(genes) != "completed":
                    continue
                members.append(
                    {
                        "seed_dir": seed_dir,
                        "member": k,
                        "distance_mm": float(row["distance_mm"]),
                        "directions": int(float(row["directions"])),
                    }
                )

    def dominated(a):
        return any(
            b["distance_mm"] >= a["distance_mm"]
            and b["directions"] <= a["directions"]
            and (b["distance_mm"] > a["distance_mm"] or b["directions"] < a["directions"])
            for b in members
        )

    front = [m for m in members if not dominated(m)]
    # Equal members (the same objectives from two seeds): the first seed's.
    seen, unique = set(), []
    for m in front:
        key = (m["distance_mm"], m["directions"])
        if key not in seen:
            seen.add(key)
            unique.append(m)
    return sorted(unique, key=lambda m: -m["directions"])


def simulate(magevo, threads, duration, seed_dir, design, model, out):
    extra, in_run = MODELS[model]
    args = [magevo, "simulate", "-q", "--design", str(design), "--threads", str(threads)] + extra
    if duration is not None:
        args += ["--duration", str(duration)]
    if in_run:
        args += ["--run", str(seed_dir)]
    else:
        # The run's window and rules, the preset's physics.
        args += ["--set", "fitness.check_final_step=true"]
    return simulate_once(args, out)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("studies", nargs="+", type=Path)
    p.add_argument("--jobs", type=int, default=1, help="simulations at once (default 1)")
    p.add_argument("--threads", type=int, default=1, help="threads per simulation (default 1)")
    p.add_argument("--magevo", default="target/release/magevo")
    p.add_argument("--duration", type=float, help="simulated time, s (default: the run's; for a quick try)")
    a = p.parse_args()
    for study in a.studies:
        if not any(study.glob("seed*/front.csv")):
            sys.exit(f"{study}: no seed*/front.csv (is it a multi-objective study's folder?)")
    jobs = []
    tables = {}
    for study in a.studies:
        front = pooled_front(study)
        first_seed = front[0]["seed_dir"]
        rows = [
            (f"{m['seed_dir'].name}-{m['member']:03d}", m, m["seed_dir"] / "front" / f"{m['member']:03d}.toml")
            for m in front
        ]
        info = json.loads((first_seed / "run.json").read_text())
        human = {"seed_dir": first_seed, "member": "", "distance_mm": info["human_objectives"][0], "directions": 8}
        rows.append(("human", human, "human"))
        tables[study] = rows
        for name, m, design in rows:
            for model in MODELS:
                out = study / "front-check" / name / model
                jobs.append((study, name, model, m["seed_dir"], design, out))
    print(f"{len(jobs)} simulations, {a.jobs} at once")
    results = {}
    with ThreadPoolExecutor(max_workers=a.jobs) as pool:
        futures = {
            (study, name, model): pool.submit(simulate, a.magevo, a.threads, a.duration, seed_dir, design, model, out)
            for study, name, model, seed_dir, design, out in jobs
        }
        for key, fut in futures.items():
            try:
                results[key] = fut.result()
            except RuntimeError as e:
                sys.exit(str(e))
            s = results[key]
            print(f"{key[0]} {key[1]} {key[2]}: {s['fitness_mm']:.4f} mm ({s['termination_reason']}, {s['wall_s']:.0f} s)")
    for study, rows in tables.items():
        path = study / "front-check.csv"
        tmp = path.with_suffix(".csv.tmp")
        with open(tmp, "w", newline="") as f:
            w = csv.writer(f)
            header = ["design", "directions", "search_distance_mm"]
            for model in MODELS:
                header += [f"{model}_fitness_mm", f"{model}_reason"]
            w.writerow(header)
            for name, m, _ in rows:
                line = [name, m["directions"], m["distance_mm"]]
                for model in MODELS:
                    s = results[(study, name, model)]
                    line += [s["fitness_mm"], s["termination_reason"]]
                w.writerow(line)
        os.replace(tmp, path)
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
