#!/usr/bin/env python3
"""Convergence study of the walker: distance and central-segment rise against dx, particle rows
across the thickness and dt, for the human design and designs from results/.

Usage:
    scripts/convergence.py run [--phase N ...] [--jobs J] [--max-wall S]   # resumable
    scripts/convergence.py report                                         # tables + figure
    scripts/convergence.py --floor friction:1 run --phase 9               # the per-time floor
    scripts/convergence.py --floor friction:1 run --phase 10 --phase 11   # its 1.2 s and 3D points

Every simulation is one `magevo simulate` (2D unless the point says 3D, without the height rule so
that the whole gait is measured; the rule's verdict is computed from the recorded rise). Each
finished point appends one row to results/convergence/points.csv, which is the checkpoint: a
later call skips every point already there, so the study can be stopped at any moment
(Ctrl-C, --max-wall) and continued by another session. The simulations' own directories go to
$CONVERGENCE_SCRATCH (default target/convergence-scratch) and are not kept, except the human
design's 1.2 s trajectories, subsampled, for the figure.

Cost is counted in particle-steps (particles x steps), which does not depend on the machine's
load; the wall time is recorded too but only as an indication.
"""

import argparse
import csv
import os
import shlex
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor, as_completed

from walker_study import central_rise, read_trajectory, simulate_once, spearman

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OUT = os.path.join(ROOT, "results", "convergence")
POINTS = os.path.join(OUT, "points.csv")
BIN = os.environ.get("MAGEVO_BIN", os.path.join(ROOT, "target", "release", "magevo"))
SCRATCH = os.environ.get("CONVERGENCE_SCRATCH", os.path.join(ROOT, "target", "convergence-scratch"))

# The thesis's step at dx = 0.1 mm (CFL 0.126 with the walker's p-wave speed); the dx family keeps
# this CFL number, so dt scales with dx.
THESIS_DT = 7e-7
THESIS_DX = 0.1
# The central-relative height rule of the thesis preset: 6.6 um above the initial centre height.
MAX_RISE_UM = 6.6

# The designs: the human one and seven bests from results/, picked for their behaviour (see
# results/README.md, results/long-1.2s/studies.csv and each run's verify/verify.csv):
DESIGNS = [
    ("human", "human"),
    # walks on past the 0.2 s window (1.2 s distance far above the 0.2 s one)
    ("cmaes-thesis-seed4", "results/cmaes-thesis/seed4/best.toml"),
    ("cmaes-restart-thesis-seed2", "results/cmaes-restart-thesis/seed2/best.toml"),
    ("cmaes-levels-seed2", "results/cmaes-levels/seed2/best.toml"),
    # stalls or slides back past the window
    ("ga-thesis-seed5", "results/ga-thesis/seed5/best.toml"),
    ("cmaes-direction-seed2", "results/cmaes-direction/seed2/best.toml"),
    # complete in 2D, break the height rule in 3D
    ("ga-thesis-seed1", "results/ga-thesis/seed1/best.toml"),
    ("cmaes-levels-seed1", "results/cmaes-levels/seed1/best.toml"),
]

FIELDS = [
    "design", "family", "dim", "dx_mm", "per_cell", "rows_thickness", "dt", "duration_s",
    "particles", "steps", "particle_steps", "distance_mm", "rise_um", "breaks_height_rule",
    "walks_on", "termination", "cfl", "wall_s", "command",
]


def rows_across(dx, per_cell_thickness):
    return max(1, round(0.185 / dx * per_cell_thickness))


def point(design, family, dx, per_cell, dt, duration, dim=2):
    """per_cell: [along, width, thickness]; dt: 'thesis' (CFL of the thesis) or a CFL number."""
    return dict(design=design, family=family, dim=dim, dx_mm=dx, per_cell=per_cell, dt=dt,
                duration_s=duration)


def key(p):
    pc = "x".join(map(str, p["per_cell"]))
    return f'{p["design"]}|{p["dim"]}|{p["dx_mm"]}|{pc}|{p["dt"]}|{p["duration_s"]}'


def command(p):
    design_path = dict(DESIGNS)[p["design"]]
    pc = p["per_cell"]
    args = [
        "magevo", "simulate", "--dim", str(p["dim"]), "--design", design_path,
        "--duration", str(p["duration_s"]),
        "--set", "fitness.height_rule.rule=none",
        "--set", f"domain.dx_mm={p['dx_mm']}",
        "--set", f"sampling.per_cell_per_axis=[{pc[0]}, {pc[1]}, {pc[2]}]",
    ]
    if p["dt"] == "thesis":
        args += ["--set", f"time.dt_s={THESIS_DT * p['dx_mm'] / THESIS_DX!r}"]
    else:
        args += ["--set", f"time.cfl={p['dt']}"]
    if FLOOR:
        args += ["--set", f"boundary.floor={FLOOR}"]
    if p["dim"] == 3:
        # Half the strip against the mirror plane (moves the human design's distance by 2e-6).
        args += ["--set", "domain.mirror_x=on"]
    return args


# --floor friction:MU runs the study on a Coulomb friction floor instead of the original's stick
# rule (docs/validation.md, "The step"), into results/convergence/friction-muMU/ with its own
# points.csv and scratch directory (the point keys do not name the floor).
FLOOR = None


def use_floor(spec):
    global FLOOR, OUT, POINTS, SCRATCH
    rule, _, mu = spec.partition(":")
    if rule != "friction" or not mu:
        sys.exit(f"--floor {spec}: expected friction:MU, e.g. friction:1")
    FLOOR = f"{{ rule = \"friction\", mu = {float(mu)!r} }}"
    OUT = os.path.join(OUT, f"friction-mu{mu}")
    POINTS = os.path.join(OUT, "points.csv")
    SCRATCH = os.path.join(SCRATCH, f"friction-mu{mu}")


def phases():
    """The study in the order it is worth running: cheap and decisive first."""
    names = [d for d, _ in DESIGNS]
    thesis = [2, 2, 2]
    out = {}
    # 1. The human design's 2D matrix at 0.2 s.
    p1 = [point("human", "thesis", 0.1, thesis, "thesis", 0.2)]
    for t in (3, 4, 6, 8):
        p1.append(point("human", "rows", 0.1, [2, 2, t], "thesis", 0.2))
    p1.append(point("human", "dx", 0.07, [2, 2, 6], "thesis", 0.2))
    # Does the distance level off with more rows? (It still falls by 3% from 11 to 15 rows.)
    for t in (12, 16):
        p1.append(point("human", "rows", 0.1, [2, 2, t], "thesis", 0.2))
    # 2. Every other design at 0.2 s: the thesis resolution and 6 and 8 per cell across the
    #    thickness (the ranking and the qualitative behaviour), then the human design's dt points.
    p2 = []
    for d in names[1:]:
        p2.append(point(d, "thesis", 0.1, thesis, "thesis", 0.2))
        p2.append(point(d, "rows", 0.1, [2, 2, 6], "thesis", 0.2))
        p2.append(point(d, "rows", 0.1, [2, 2, 8], "thesis", 0.2))
    for cfl in (0.25, 0.49):
        p2.append(point("human", "dt", 0.1, [2, 2, 6], cfl, 0.2))
    # 2b. Every other design at 12 per cell across the thickness (22 rows), the finest point the
    #     ranking can afford for all of them.
    for d in names[1:]:
        p2.append(point(d, "rows", 0.1, [2, 2, 12], "thesis", 0.2))
    # 3. The human design over 1.2 s at the thesis resolution and at 6 per cell.
    p3 = [point("human", "thesis", 0.1, thesis, "thesis", 1.2),
          point("human", "rows", 0.1, [2, 2, 6], "thesis", 1.2)]
    # 4. The human design's finest 0.2 s point, the other designs at dx = 0.07 mm, and the rest of
    #    the 0.2 s matrix (rows 3 and 4, dt) for them.
    p4 = [point("human", "dx", 0.05, [2, 2, 6], "thesis", 0.2)]
    for d in names[1:]:
        p4.append(point(d, "dx", 0.07, [2, 2, 6], "thesis", 0.2))
    for d in names[1:]:
        for t in (3, 4):
            p4.append(point(d, "rows", 0.1, [2, 2, t], "thesis", 0.2))
        for cfl in (0.25, 0.49):
            p4.append(point(d, "dt", 0.1, [2, 2, 6], cfl, 0.2))
    # 5. Every other design over 1.2 s at the thesis resolution and at 6 per cell across the
    #    thickness (does the qualitative gait, walks on or stalls, survive the resolution?), and
    #    the human design's remaining 1.2 s points.
    p5 = []
    for d in names[1:]:
        p5.append(point(d, "thesis", 0.1, thesis, "thesis", 1.2))
        p5.append(point(d, "rows", 0.1, [2, 2, 6], "thesis", 1.2))
    for t in (4, 8):
        p5.append(point("human", "rows", 0.1, [2, 2, t], "thesis", 1.2))
    for cfl in (0.25, 0.49):
        p5.append(point("human", "dt", 0.1, [2, 2, 6], cfl, 1.2))
    p5.append(point("human", "dx", 0.07, [2, 2, 6], "thesis", 1.2))
    # 6. The finest points: every design at dx = 0.05 mm (0.2 s), the human design over 1.2 s.
    p6 = [point(d, "dx", 0.05, [2, 2, 6], "thesis", 0.2) for d in names[1:]]
    p6.append(point("human", "dx", 0.05, [2, 2, 6], "thesis", 1.2))
    # 7. A few 3D points (minutes each): the human design and one 3D failure at the thesis
    #    resolution and at 6 per cell across the thickness, 0.2 s.
    p7 = [
        point("human", "rows", 0.1, [2, 2, 6], "thesis", 0.2, dim=3),
        point("ga-thesis-seed1", "rows", 0.1, [2, 2, 6], "thesis", 0.2, dim=3),
        point("human", "thesis", 0.1, thesis, "thesis", 0.2, dim=3),
        point("ga-thesis-seed1", "thesis", 0.1, thesis, "thesis", 0.2, dim=3),
    ]
    # 8. Half the thesis's step at 6 per cell (dt refinement below the thesis's CFL 0.126).
    p8 = [point("human", "dt", 0.1, [2, 2, 6], 0.0629, 0.2),
          point("human", "dt", 0.1, [2, 2, 2], 0.0629, 0.2),
          point("human", "dt", 0.1, [2, 2, 8], 0.0629, 0.2),
          point("human", "dt", 0.1, [2, 2, 6], 0.0315, 0.2)]
    # 9. The per-time floor (--floor friction:1): the step first (does the distance converge in
    #    dt now?), then the rows for every design (the ranking and the candidate resolution of
    #    the `accurate` preset, [2, 2, 8] at the thesis's step), then dx.
    p9 = [point("human", "dt", 0.1, [2, 2, 6], cfl, 0.2) for cfl in (0.25, 0.126, 0.063)]
    p9 += [point("human", "rows", 0.1, [2, 2, t], "thesis", 0.2) for t in (6, 8, 12)]
    p9 += [point("human", "thesis", 0.1, thesis, "thesis", 0.2)]
    for d in names[1:]:
        p9.append(point(d, "rows", 0.1, [2, 2, 8], "thesis", 0.2))
    for d in names[1:]:
        p9.append(point(d, "rows", 0.1, [2, 2, 12], "thesis", 0.2))
    for d in names[1:]:
        p9.append(point(d, "thesis", 0.1, thesis, "thesis", 0.2))
    p9.append(point("human", "dx", 0.07, [2, 2, 6], "thesis", 0.2))
    p9.append(point("human", "dt", 0.1, [2, 2, 6], 0.0315, 0.2))
    p9.append(point("human", "dx", 0.05, [2, 2, 6], "thesis", 0.2))
    # 10. The per-time floor over 1.2 s in 2D (does the qualitative gait, walks on or stalls,
    #     survive the resolution?): every design at the `accurate` preset's lattice and at the
    #     thesis's, then every design at 22 rows (the reference the 0.2 s ranking used).
    p10 = [point(d, "rows", 0.1, [2, 2, 8], "thesis", 1.2) for d in names]
    p10 += [point(d, "thesis", 0.1, thesis, "thesis", 1.2) for d in names]
    p10 += [point(d, "rows", 0.1, [2, 2, 12], "thesis", 1.2) for d in names]
    # 11. The per-time floor in 3D: does 2D at the `accurate` lattice predict 3D at the
    #     same lattice? The human design, the two designs that break the height rule in 3D at
    #     the thesis's lattice, and one that walks on; then the rest of the designs.
    first = ["human", "ga-thesis-seed1", "cmaes-levels-seed1", "cmaes-restart-thesis-seed2"]
    p11 = [point(d, "rows", 0.1, [2, 2, 8], "thesis", 0.2, dim=3) for d in first]
    p11 += [point(d, "thesis", 0.1, thesis, "thesis", 0.2, dim=3) for d in first]
    p11 += [point(d, "rows", 0.1, [2, 2, 8], "thesis", 0.2, dim=3) for d in names if d not in first]
    p11 += [point(d, "thesis", 0.1, thesis, "thesis", 0.2, dim=3) for d in names if d not in first]
    for i, p in enumerate((p1, p2, p3, p4, p5, p6, p7, p8, p9, p10, p11), start=1):
        out[i] = p
    return out


def done_keys():
    if not os.path.exists(POINTS):
        return set()
    with open(POINTS) as f:
        return {key(row_point(r)) for r in csv.DictReader(f)}


def row_point(r):
    dt = r["dt"] if r["dt"] == "thesis" else float(r["dt"])
    return point(r["design"], r["family"], float(r["dx_mm"]),
                 [int(v) for v in r["per_cell"].split("x")], dt, float(r["duration_s"]),
                 int(r["dim"]))


def simulate(p):
    out_dir = os.path.join(SCRATCH, key(p).replace("|", "_"))
    args = command(p)
    args[0] = BIN
    start = time.time()
    # A finished simulation whose row was not written (the study stopped in between) is only
    # read again (`simulate_once`). A simulation of this point still running from an earlier,
    # stopped study: wait for it.
    while subprocess.run(["pgrep", "-f", f"convergence-scratch/{os.path.basename(out_dir)}$"],
                         stdout=subprocess.DEVNULL).returncode == 0:
        time.sleep(10)
    s = simulate_once(args + ["-q", "--threads", "1"], out_dir, nice=True)  # the jobs share the cores
    header, data = read_trajectory(os.path.join(out_dir, "trajectory.csv"))
    rise_um, _ = central_rise(header, data)
    if p["design"] == "human" and p["dim"] == 2 and p["duration_s"] > 1.0:
        yc, zc = header.index("seg4_y_mm"), header.index("seg4_z_mm")
        keep = os.path.join(OUT, "trajectories", key(p).replace("|", "_") + ".csv")
        os.makedirs(os.path.dirname(keep), exist_ok=True)
        with open(keep, "w") as f:
            f.write("t_s,seg4_y_mm,seg4_z_mm\n")
            step = max(1, len(data) // 600)
            for r in data[::step]:
                f.write(f"{r[0]:.6g},{r[yc]:.6f},{r[zc]:.6f}\n")
    return dict(
        design=p["design"], family=p["family"], dim=p["dim"], dx_mm=p["dx_mm"],
        per_cell="x".join(map(str, p["per_cell"])),
        rows_thickness=rows_across(p["dx_mm"], p["per_cell"][2]), dt=p["dt"],
        duration_s=p["duration_s"], particles=s["particles"], steps=s["steps"],
        particle_steps=s["particles"] * s["steps"], distance_mm=f'{s["distance_mm"]:.5f}',
        rise_um=f"{rise_um:.3f}", breaks_height_rule=int(rise_um > MAX_RISE_UM),
        walks_on="", termination=s["termination_reason"], cfl=f'{s["cfl"]["cfl_number"]:.4f}',
        wall_s=f'{s["wall_s"]:.1f}', command=shlex.join(command(p)),
    ), time.time() - start


def run(args):
    os.makedirs(OUT, exist_ok=True)
    os.makedirs(SCRATCH, exist_ok=True)
    if not os.path.exists(BIN):
        sys.exit(f"{BIN} not found: build it with cargo build --release -p magevo")
    done = done_keys()
    ph = phases()
    todo = [p for n in (args.phase or (1, 2, 3, 4, 5, 6, 8)) for p in ph[n] if key(p) not in done]
    print(f"{len(todo)} points to run ({len(done)} already in {POINTS})", flush=True)
    if not os.path.exists(POINTS):
        with open(POINTS, "w", newline="") as f:
            csv.DictWriter(f, FIELDS).writeheader()
    deadline = time.time() + args.max_wall if args.max_wall else None
    with ThreadPoolExecutor(args.jobs) as pool:
        pending = {}
        it = iter(todo)
        def submit():
            if deadline and time.time() > deadline:
                return False
            p = next(it, None)
            if p is None:
                return False
            pending[pool.submit(simulate, p)] = p
            return True
        for _ in range(args.jobs):
            submit()
        while pending:
            fut = next(as_completed(pending))
            p = pending.pop(fut)
            try:
                row, secs = fut.result()
                with open(POINTS, "a", newline="") as f:
                    csv.DictWriter(f, FIELDS).writerow(row)
                print(f"{key(p)}: {row['distance_mm']} mm, rise {row['rise_um']} um "
                      f"({secs:.0f} s)", flush=True)
            except Exception as e:  # one bad point must not stop the study
                print(f"FAILED {key(p)}: {e}", flush=True)
            submit()


# ---- the report ----------------------------------------------------------------------------

def load():
    """The points, each once (two studies that collected the same finished point both wrote it)."""
    with open(POINTS) as f:
        rows, seen = [], set()
        for r in csv.DictReader(f):
            k = key(row_point(r))
            if k not in seen:
                seen.add(k)
                rows.append(r)
        return rows


def pick(rows, **kw):
    out = []
    for r in rows:
        p = row_point(r)
        if all((p[k] == v) for k, v in kw.items()):
            out.append(r)
    return out


def richardson(h, f):
    """Three (h, f) points: f(h) = f0 + C h^p; returns (f0, p) or None when it does not fit
    (non-monotone sequence)."""
    (h1, f1), (h2, f2), (h3, f3) = sorted(zip(h, f), reverse=True)
    d1, d2 = f1 - f2, f2 - f3
    if d1 == 0 or d2 == 0 or d1 * d2 < 0:
        return None
    # Solve (h1^p - h2^p)/(h2^p - h3^p) = d1/d2 for p by bisection.
    g = lambda p: (h1**p - h2**p) / (h2**p - h3**p) - d1 / d2
    lo, hi = 0.05, 8.0
    if g(lo) * g(hi) > 0:
        return None
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if g(lo) * g(mid) <= 0:
            hi = mid
        else:
            lo = mid
    p = 0.5 * (lo + hi)
    c = d2 / (h2**p - h3**p)
    return f3 - c * h3**p, p


def report(args):
    rows = load()
    lines = []
    w = lines.append
    w("<!-- generated by scripts/convergence.py report from results/convergence/points.csv -->")
    thesis_cost = {}
    for r in rows:
        if r["family"] == "thesis":
            thesis_cost[(r["design"], r["dim"], r["duration_s"])] = int(r["particle_steps"])
    # Per design and duration: one row per resolution.
    for dim in sorted({r["dim"] for r in rows}):
        for dur in sorted({r["duration_s"] for r in rows if r["dim"] == dim}, key=float):
            sel = [r for r in rows if r["dim"] == dim and r["duration_s"] == dur]
            if not sel:
                continue
            w("")
            w(f"#### {dim}D, {float(dur):g} s: distance (mm) / central segment's maximum rise (µm)")
            w("")
            configs = []
            for r in sel:
                c = (r["family"], float(r["dx_mm"]), r["per_cell"], r["dt"])
                if c not in configs:
                    configs.append(c)
            order = {"thesis": 0, "rows": 1, "dt": 2, "dx": 3}
            configs.sort(key=lambda c: (order[c[0]], -c[1], [int(v) for v in c[2].split("x")],
                                        -1.0 if c[3] == "thesis" else -float(c[3])))
            designs = [d for d, _ in DESIGNS if any(r["design"] == d for r in sel)]
            w("| resolution | rows | cost | " + " | ".join(designs) + " |")
            w("|---|---|---|" + "---|" * len(designs))
            for c in configs:
                fam, dx, pc, dt = c
                cells = []
                cost = ""
                rr = None
                for d in designs:
                    m = [r for r in sel if r["design"] == d and r["family"] == fam
                         and float(r["dx_mm"]) == dx and r["per_cell"] == pc and r["dt"] == dt]
                    if m:
                        rr = m[0]
                        flag = " ✗" if rr["breaks_height_rule"] == "1" else ""
                        cells.append(f'{float(rr["distance_mm"]):.3f} / {float(rr["rise_um"]):.1f}{flag}')
                        base = thesis_cost.get((d, dim, dur))
                        if base and not cost:
                            cost = f'{int(rr["particle_steps"]) / base:.1f}×'
                    else:
                        cells.append("–")
                label = f'dx {dx:g}, [{pc.replace("x", ", ")}], dt {"thesis" if dt == "thesis" else "CFL " + dt}'
                w(f"| {label} | {rr['rows_thickness']} | {cost} | " + " | ".join(cells) + " |")
    # Richardson extrapolation in dx (the dx family plus its dx = 0.1 member from the rows family).
    w("")
    w("#### Extrapolated reference (Richardson in dx at [2, 2, 6] per cell, CFL 0.126)")
    w("")
    w("| design | duration (s) | d(0.1) | d(0.07) | d(0.05) | observed order p | extrapolated d0 | thesis vs d0 | [2,2,6] dx 0.1 vs d0 |")
    w("|---|---|---|---|---|---|---|---|---|")
    refs = {}
    for d, _ in DESIGNS:
        for dur in ("0.2", "1.2"):
            pts = {}
            for dx in (0.1, 0.07, 0.05):
                m = pick(rows, design=d, dim=2, dx_mm=dx, per_cell=[2, 2, 6], dt="thesis",
                         duration_s=float(dur))
                if m:
                    pts[dx] = float(m[0]["distance_mm"])
            if len(pts) < 3:
                continue
            fit = richardson(list(pts), list(pts.values()))
            th = pick(rows, design=d, dim=2, family="thesis", duration_s=float(dur))
            if fit:
                d0, p = fit
                refs[(d, dur)] = d0
                tv = f"{100 * (float(th[0]['distance_mm']) / d0 - 1):+.1f}%" if th else "–"
                w(f"| {d} | {dur} | {pts[0.1]:.3f} | {pts[0.07]:.3f} | {pts[0.05]:.3f} | {p:.2f} | {d0:.3f} | {tv} | {100 * (pts[0.1] / d0 - 1):+.1f}% |")
            else:
                # No monotone convergence: the finest point is the reference, the spread its
                # uncertainty.
                refs[(d, dur)] = pts[0.05]
                spread = max(pts.values()) - min(pts.values())
                tv = f"{100 * (float(th[0]['distance_mm']) / pts[0.05] - 1):+.1f}%" if th else "–"
                w(f"| {d} | {dur} | {pts[0.1]:.3f} | {pts[0.07]:.3f} | {pts[0.05]:.3f} | not monotone | (finest) {pts[0.05]:.3f} ± {spread:.3f} | {tv} | {100 * (pts[0.1] / pts[0.05] - 1):+.1f}% |")
    # The step: the human design at dx 0.1 mm, per lattice, against the CFL number.
    w("")
    w("#### The step (human design, dx 0.1 mm, 0.2 s): distance (mm) against the CFL number")
    w("")
    w("| per cell | CFL 0.25 | 0.126 (thesis dt) | 0.063 | 0.0315 | Richardson over the three finest (order p, d0) |")
    w("|---|---|---|---|---|---|")
    for pc in ("2x2x2", "2x2x6", "2x2x8"):
        vals = {}
        for r in rows:
            if (r["design"] == "human" and r["dim"] == "2" and r["duration_s"] == "0.2"
                    and float(r["dx_mm"]) == 0.1 and r["per_cell"] == pc):
                cfl = 0.1258 if r["dt"] == "thesis" else float(r["dt"])
                vals[cfl] = float(r["distance_mm"])
        if len(vals) < 2:
            continue
        cells = [f"{vals[c]:.3f}" if c in vals else "–" for c in (0.25, 0.1258, 0.0629, 0.0315)]
        fine3 = sorted(vals)[:3]
        fit = richardson(fine3, [vals[c] for c in fine3]) if len(fine3) == 3 else None
        fit_s = f"p = {fit[1]:.2f}, d0 = {fit[0]:.3f}" if fit else ("no fit: the differences do not shrink" if len(fine3) == 3 else "–")
        w(f'| [{pc.replace("x", ", ")}] | ' + " | ".join(cells) + f" | {fit_s} |")
    # Spearman between each resolution and a reference over the designs at 0.2 s: the costliest
    # resolution that every design studied so far has been run at.
    by_config = {}
    for r in rows:
        if r["dim"] != "2" or r["duration_s"] != "0.2":
            continue
        c = (float(r["dx_mm"]), r["per_cell"], r["dt"])
        by_config.setdefault(c, {})[r["design"]] = (float(r["distance_mm"]), int(r["particle_steps"]))
    # The reference: the most rows at dx 0.1 mm and the thesis's dt that at least six designs have.
    prefer = [(0.1, pc, "thesis") for pc in ("2x2x16", "2x2x12", "2x2x8", "2x2x6")]
    ref_c = next((c for c in prefer if len(by_config.get(c, {})) >= 6), None)
    if ref_c:
        ref = {d: v[0] for d, v in by_config[ref_c].items()}
        w("")
        w(f"#### Ranking of the designs at 0.2 s against dx {ref_c[0]:g}, "
          f"[{ref_c[1].replace('x', ', ')}], dt {ref_c[2]} ({len(ref)} designs)")
        w("")
        w("| resolution | designs | Spearman vs reference | max relative difference |")
        w("|---|---|---|---|")
        for c in sorted(by_config, key=lambda c: (-c[0], [int(v) for v in c[1].split("x")], str(c[2]))):
            sel = {d: v[0] for d, v in by_config[c].items()}
            common = [d for d in sel if d in ref]
            if len(common) < 3:
                continue
            rho = spearman([sel[d] for d in common], [ref[d] for d in common])
            err = max(abs(sel[d] / ref[d] - 1) for d in common)
            w(f'| dx {c[0]:g}, [{c[1].replace("x", ", ")}], dt {c[2]} | {len(common)} | {rho:.3f} | {100 * err:.1f}% |')
    two_against_three(rows, w)
    text = "\n".join(lines) + "\n"
    with open(os.path.join(OUT, "tables.md"), "w") as f:
        f.write(text)
    print(text)
    if not FLOOR:  # the figure is the stick floor's study
        figure()


def two_against_three(rows, w):
    """Per lattice with 3D points at 0.2 s: do 2D and 3D agree on the height rule's verdict, and
    how do they rank the designs that complete in both?"""
    points = {}
    for r in rows:
        if r["duration_s"] == "0.2" and float(r["dx_mm"]) == 0.1 and r["dt"] == "thesis":
            points.setdefault(r["per_cell"], {}).setdefault(r["dim"], {})[r["design"]] = r
    lattices = [pc for pc in sorted(points, key=lambda pc: [int(v) for v in pc.split("x")])
                if "3" in points[pc] and "2" in points[pc]]
    if not lattices:
        return
    w("")
    w("#### 2D against 3D at 0.2 s (dx 0.1 mm, thesis dt)")
    w("")
    w("| lattice | designs in both | same height verdict | complete in both | Spearman of their distances | 3D / 2D − 1 |")
    w("|---|---|---|---|---|---|")
    for pc in lattices:
        two, three = points[pc]["2"], points[pc]["3"]
        common = [d for d, _ in DESIGNS if d in two and d in three]
        same = sum(two[d]["breaks_height_rule"] == three[d]["breaks_height_rule"] for d in common)
        ok = [d for d in common if two[d]["breaks_height_rule"] == three[d]["breaks_height_rule"] == "0"]
        d2 = [float(two[d]["distance_mm"]) for d in ok]
        d3 = [float(three[d]["distance_mm"]) for d in ok]
        rho = f"{spearman(d2, d3):.2f}" if len(ok) >= 3 else "–"
        rel = [100 * (y / x - 1) for x, y in zip(d2, d3)]
        spread = f"{min(rel):+.1f}% to {max(rel):+.1f}%" if rel else "–"
        w(f"| [{pc.replace('x', ', ')}] | {len(common)} | {same} | {len(ok)} | {rho} | {spread} |")


def figure():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = load()
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    # (a) human distance at 0.2 s vs rows across the thickness (dx 0.1) and vs dx.
    ax = axes[0]
    for dur, style in (("0.2", "o-"),):
        pts = sorted((int(r["rows_thickness"]), float(r["distance_mm"])) for r in rows
                     if r["design"] == "human" and r["dim"] == "2" and r["duration_s"] == dur
                     and float(r["dx_mm"]) == 0.1 and r["dt"] == "thesis")
        if pts:
            ax.plot(*zip(*pts), style, label=f"dx 0.1 mm, {dur} s")
        pts = sorted((int(r["rows_thickness"]), float(r["distance_mm"])) for r in rows
                     if r["design"] == "human" and r["dim"] == "2" and r["duration_s"] == dur
                     and r["family"] == "dx")
        if pts:
            ax.plot(*zip(*pts), "^:", label=f"dx 0.07, 0.05 mm at 6 per cell, {dur} s")
    for pc, mk in (("2x2x2", "v"), ("2x2x6", "D"), ("2x2x8", "P")):
        pts = [(int(r["rows_thickness"]), float(r["distance_mm"]), r["dt"]) for r in rows
               if r["design"] == "human" and r["dim"] == "2" and r["duration_s"] == "0.2"
               and r["family"] == "dt" and r["per_cell"] == pc]
        for n, d, cfl in pts:
            ax.plot([n], [d], mk, color="C3", ms=6)
            ax.annotate(f"CFL {cfl}", (n, d), fontsize=6, xytext=(3, -8), textcoords="offset points")
    ax.set_xlabel("particle rows across the thickness (red: other steps than the thesis's)")
    ax.set_ylabel("human design's distance at 0.2 s (mm)")
    ax.legend(fontsize=8)
    ax.set_title("(a) human design, 2D")
    # (b) every design at 0.2 s: thesis vs [2,2,6] vs finest.
    ax = axes[1]
    names = [d for d, _ in DESIGNS]
    for label, sel, mk in (("thesis (dx 0.1, 2 per axis)", dict(family="thesis"), "o"),
                           ("dx 0.1, [2, 2, 6]", dict(dx_mm=0.1, per_cell=[2, 2, 6], dt="thesis"), "s"),
                           ("dx 0.1, [2, 2, 8]", dict(dx_mm=0.1, per_cell=[2, 2, 8], dt="thesis"), "D"),
                           ("dx 0.05, [2, 2, 6]", dict(dx_mm=0.05, per_cell=[2, 2, 6]), "^")):
        xs, ys = [], []
        for i, d in enumerate(names):
            m = pick(rows, design=d, dim=2, duration_s=0.2, **sel)
            if m:
                xs.append(i)
                ys.append(float(m[0]["distance_mm"]))
        ax.plot(xs, ys, mk, label=label)
    ax.set_xticks(range(len(names)))
    ax.set_xticklabels(names, rotation=60, ha="right", fontsize=7)
    ax.set_ylabel("distance at 0.2 s (mm)")
    ax.legend(fontsize=8)
    ax.set_title("(b) designs, 2D, 0.2 s")
    # (c) human trajectories over 1.2 s.
    ax = axes[2]
    tdir = os.path.join(OUT, "trajectories")
    if os.path.isdir(tdir):
        for name in sorted(os.listdir(tdir)):
            with open(os.path.join(tdir, name)) as f:
                data = [list(map(float, l.split(","))) for l in f.readlines()[1:]]
            parts = name[:-4].split("_")
            ax.plot([r[0] for r in data], [r[1] - data[0][1] for r in data], lw=1,
                    label=f"dx {parts[2]}, {parts[3].replace('x', ',')}, dt {parts[4]}")
    # The thesis resolution's 1.2 s run is committed with the long-run study.
    thesis_long = os.path.join(ROOT, "results", "long-1.2s", "human-thesis", "trajectory.csv")
    if os.path.exists(thesis_long):
        header, data = read_trajectory(thesis_long)
        yc = header.index("seg4_y_mm")
        ax.plot([r[0] for r in data], [r[yc] - data[0][yc] for r in data], lw=1, color="k",
                label="thesis resolution (results/long-1.2s/human-thesis)")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("central segment's y − y(0) (mm)")
    ax.legend(fontsize=7)
    ax.set_title("(c) human design over 1.2 s, 2D")
    fig.tight_layout()
    path = os.path.join(ROOT, "docs", "img", "convergence.png")
    os.makedirs(os.path.dirname(path), exist_ok=True)
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--floor", help="friction:MU: the study on a Coulomb friction floor (phase 9), "
                    "in results/convergence/friction-muMU/")
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("--phase", type=int, action="append", help="1-11, repeatable (default: all but 7, the 3D points, and 9-11, the friction floor's)")
    r.add_argument("--jobs", type=int, default=2)
    r.add_argument("--max-wall", type=float, default=0, help="start no new point after S seconds")
    sub.add_parser("report")
    args = ap.parse_args()
    if args.floor:
        use_floor(args.floor)
    run(args) if args.cmd == "run" else report(args)


if __name__ == "__main__":
    main()
