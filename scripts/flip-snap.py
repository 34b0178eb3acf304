#!/usr/bin/env python3
"""Where the walker's distance depends on the step at `accurate`: the strip's flip at the snap.

Runs (skipping any that finished, `walker_study.simulate_once`) into results/flip-snap/:

  walker-apic-<dt>   the human design at `accurate`, 0.2 s, height rule off, dt 7e-7 and 1.75e-7 s
  free-apic-<dt>     the same without gravity (so without the floor), 0.11 s
  free-flip-<dt>     that with FLIP, physics.flip_time_s = 1/180 s

and draws docs/img/flip-snap.png (needs matplotlib): (a) the walker's mean position along the
floor around the snap at 0.1 s, (b) the free strip's flip, the end segments' height above the
centre segment. docs/validation.md ("The floor's reach", the slide back) quotes the numbers this
prints.

  python3 scripts/flip-snap.py [--magevo target/release/magevo]
"""

import argparse
import os
import sys
from pathlib import Path

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from walker_study import read_trajectory, simulate_once  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "results" / "flip-snap"
STEPS = ["7e-7", "1.75e-7"]
COMMON = ["--dim", "2", "--preset", "accurate", "--threads", "1", "-q",
          "--set", "fitness.height_rule.rule=none"]
RUNS = {
    "walker-apic": [],
    "free-apic": ["--duration", "0.11", "--set", "physics.gravity=[0, 0, 0]"],
    "free-flip": ["--duration", "0.11", "--set", "physics.gravity=[0, 0, 0]",
                  "--set", "physics.flip_time_s=0.005555555555555556"],
}


def run_all(magevo):
    for name, extra in RUNS.items():
        for dt in STEPS:
            cmd = [magevo, "simulate", *COMMON, "--set", f"time.dt_s={dt}", *extra]
            simulate_once(cmd, OUT / f"{name}-{dt}")


def trajectory(name, dt):
    head, data = read_trajectory(OUT / f"{name}-{dt}" / "trajectory.csv")
    ys = [i for i, h in enumerate(head) if h.endswith("_y_mm")]
    zs = [i for i, h in enumerate(head) if h.endswith("_z_mm")]
    t = [r[0] for r in data]
    mean_y = [sum(r[i] for i in ys) / len(ys) for r in data]
    # The end segments' mean height above the centre segment's.
    arch = [(r[zs[0]] + r[zs[-1]]) / 2 - r[zs[len(zs) // 2]] for r in data]
    return t, mean_y, arch


def at(t, v, when):
    return v[min(range(len(t)), key=lambda i: abs(t[i] - when))]


def report():
    for dt in STEPS:
        t, y, _ = trajectory("walker-apic", dt)
        phases = [0.100, 0.105, 0.1183, 0.150]
        moves = [at(t, y, b) - at(t, y, a) for a, b in zip(phases, phases[1:])]
        print(f"walker, APIC, dt {dt}: the flip (0.100-0.105 s) {moves[0]:+.3f} mm, in the air "
              f"(to 0.118 s) {moves[1]:+.3f} mm, after landing (to 0.150 s) {moves[2]:+.3f} mm")
    for name in ("free-apic", "free-flip"):
        for dt in STEPS:
            t, _, arch = trajectory(name, dt)
            print(f"{name}, dt {dt}: ends above the centre at 0.105 s {at(t, arch, 0.105):.3f} mm")


def figure():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.2))
    styles = {"7e-7": "-", "1.75e-7": "--"}
    window = []
    for dt in STEPS:
        t, y, _ = trajectory("walker-apic", dt)
        a.plot(t, y, styles[dt], color="C0", label=f"APIC, dt {dt} s")
        window += [v for s, v in zip(t, y) if 0.09 <= s <= 0.16]
    a.axvspan(0.100, 0.105, color="0.9")
    a.set_xlim(0.09, 0.16)
    a.set_ylim(min(window) - 0.02, max(window) + 0.02)
    a.set_xlabel("t (s)")
    a.set_ylabel("mean y of the segments (mm)")
    a.set_title("(a) the walker slides back after the snap (grey: the flip)")
    a.legend()
    for name, colour, label in (("free-apic", "C0", "APIC"), ("free-flip", "C3", "FLIP, τ = 1/γ")):
        for dt in STEPS:
            t, _, arch = trajectory(name, dt)
            b.plot(t, arch, styles[dt], color=colour, label=f"{label}, dt {dt} s")
    b.set_xlim(0.095, 0.11)
    b.set_xlabel("t (s)")
    b.set_ylabel("end segments above the centre one (mm)")
    b.set_title("(b) the free strip's flip, no floor")
    b.legend()
    fig.tight_layout()
    out = ROOT / "docs" / "img" / "flip-snap.png"
    fig.savefig(out, dpi=110)
    print(f"wrote {os.path.relpath(out, ROOT)}")


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--magevo", default=str(ROOT / "target" / "release" / "magevo"))
    a = p.parse_args()
    run_all(a.magevo)
    report()
    figure()


if __name__ == "__main__":
    main()
