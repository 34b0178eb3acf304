#!/usr/bin/env python3
"""The walker against the velocity transfer's filter time (`physics.flip_time_s`): 2D, the
friction floor of `accurate` (mu = 1), 6 particles per cell across the thickness, 0.2 s, the
height rule off (its verdict is read from the rise instead).

Three families (docs/validation.md, "FLIP"):
  tau  the human design at dx 0.1 mm and the thesis's step, against tau (0 = APIC, the original's)
  dt   the human design at dx 0.1 mm, the step halved three times, for four values of tau
  dx   the human design at dx 0.1, 0.07, 0.05 (and 0.035) mm at the thesis's CFL number
  placement  the dx family with the robot moved along y by a quarter, a half and three quarters
       of a cell: how much of a distance is where the lattice sits on the grid
  stride  0.5 s (five field cycles) at one step for every dx: the central segment's advance in
       each 0.1 s cycle, to see whether the landing or the gait itself moves with dx
  shape-gradient  the dx and stride families with F updated from the shape functions' velocity
       gradient (`physics.strain_update = "shape-gradient"`)
  (and, with --designs, the eight designs of scripts/convergence.py at dx 0.1 mm, three values of tau)

    MAGEVO_BIN=target/release/magevo python3 scripts/flip-study.py run [--jobs 2] [--designs]
    python3 scripts/flip-study.py report          # results/flip/tables.md from points.csv

Resumable: each point's output folder is kept under target/flip-scratch, a finished one is only
read again, and points.csv gets a row per finished point with its command.
"""

import argparse
import csv
import os
import shlex
import sys
from concurrent.futures import ThreadPoolExecutor

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from walker_study import central_rise, read_trajectory, simulate_once, spearman  # noqa: E402
from convergence import DESIGNS, richardson  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OUT = os.path.join(ROOT, "results", "flip")
POINTS = os.path.join(OUT, "points.csv")
BIN = os.environ.get("MAGEVO_BIN", os.path.join(ROOT, "target", "release", "magevo"))
SCRATCH = os.path.join(ROOT, "target", "flip-scratch")

THESIS_DT = 7e-7  # s, at dx = 0.1 mm: CFL 0.126
# The step `time.cfl = C` gives the walker at dx = 0.1 mm (`magevo simulate` reports it as dt_s).
CFL_DT = {0.25: 1.3909276282302997e-06, 0.4: 2.22548420516848e-06}
# tau = 1/gamma: the unresolved velocity damped at the model's own grid damping rate (180 /s).
TAU_DAMPING = 1 / 180
TAUS = ["0", "7e-06", "7e-05", "0.0007", repr(TAU_DAMPING), "0.007", "inf"]
DT_TAUS = ["0", "7e-05", repr(TAU_DAMPING), "inf"]
FIELDS = ["design", "family", "dx_mm", "dt_s", "flip_time_s", "low_layers", "dim", "rows_per_cell",
          "duration_s", "y_shift_cells", "strain_update", "plane", "particle_floor_mm", "particles",
          "steps",
          "distance_mm", "rise_um", "strides_mm", "wall_s", "command"]
# The field program's cycle (10 Hz): the strides are the central segment's advance over each.
CYCLE_S = 0.1
# The `thesis` height rule: the central segment's rise above its start, um.
MAX_RISE_UM = 6.6


# The robot's default lower corner (mm), which the placement family moves along y.
ORIGIN_MM = (3.0027, 3.8552, 1.7409)
SHIFTS = (0.25, 0.5, 0.75)


def command(design, dx, dt, tau, layers=2, dim=2, rows=6, duration=0.2, shift=0, strain="affine",
            plane="strain", floor=""):
    extra = ["--set", f"boundary.low_layers={layers}"] if layers != 2 else []
    if strain != "affine":
        extra += ["--set", f'physics.strain_update="{strain}"']
    if plane != "strain":
        extra += ["--set", f'physics.plane="{plane}"']
    if floor:
        extra += ["--set", f"physics.particle_floor_mm={floor}"]
    if shift:
        x, y, z = ORIGIN_MM
        extra += ["--set", f"robot.origin_mm=[{x}, {y + shift * dx:.6g}, {z}]"]
    if dim == 3:
        # Half the strip against the mirror plane, as scripts/convergence.py's 3D points.
        extra += ["--set", "domain.mirror_x=on"]
    return ["magevo", "simulate", "--dim", str(dim), "--design", dict(DESIGNS)[design],
            "--duration", str(duration), "--set", "fitness.height_rule.rule=none",
            "--set", f"domain.dx_mm={dx}", "--set", f"sampling.per_cell_per_axis=[2, 2, {rows}]",
            "--set", f"time.dt_s={dt!r}", "--set", f"physics.flip_time_s={tau}",
            "--set", 'boundary.floor={ rule = "friction", mu = 1.0 }'] + extra


def step(dx=0.1, k=1):
    """The thesis's CFL number at grid spacing dx (mm), divided by k."""
    return THESIS_DT * dx / 0.1 / k


def points(designs):
    pts = [("human", "tau", 0.1, step(), t) for t in TAUS]
    for t in DT_TAUS:
        pts += [("human", "dt", 0.1, step(k=k), t) for k in (2, 4, 8)]
    for t in DT_TAUS:
        pts += [("human", "dx", dx, step(dx), t) for dx in (0.07, 0.05)]
    pts.append(("human", "dx", 0.035, step(0.035), "7e-05"))
    # tau = 1/gamma converges in the step at dx 0.1 by a quarter of the thesis's: the dx family
    # again at that step, so that the step's error does not travel with dx.
    pts += [("human", "dx-quarter-step", dx, step(dx, 4), repr(TAU_DAMPING))
            for dx in (0.07, 0.05)]
    # The floor is the lowest boundary.low_layers node layers: a contact band 2 dx thick by
    # default. The dx family again with the band kept about 0.2 mm thick (3 layers at 0.07 mm,
    # 4 at 0.05 mm), for APIC at the thesis's CFL number and tau = 1/gamma at a quarter of it.
    for dx, layers in ((0.07, 3), (0.05, 4)):
        pts.append(("human", "floor-band", dx, step(dx), "0", layers))
        pts.append(("human", "floor-band", dx, step(dx, 4), repr(TAU_DAMPING), layers))
    # Where the lattice sits on the grid: the robot moved by a fraction of a cell along y, at each
    # dx, for APIC at the thesis's CFL number and tau = 1/gamma at a quarter of it.
    for dx in (0.1, 0.07, 0.05):
        for shift in SHIFTS:
            pts.append(("human", "placement", dx, step(dx), "0", 2, 2, 6, 0.2, shift))
            pts.append(("human", "placement", dx, step(dx, 4), repr(TAU_DAMPING), 2, 2, 6, 0.2, shift))
    # Five cycles at one step for every dx (so that APIC's per-step loss does not travel with dx):
    # the thesis's step for APIC, a quarter of it for tau = 1/gamma.
    for dx in (0.1, 0.07, 0.05, 0.035):
        pts.append(("human", "stride", dx, step(), "0", 2, 2, 6, 0.5))
    for dx in (0.1, 0.07, 0.05):
        pts.append(("human", "stride", dx, step(k=4), repr(TAU_DAMPING), 2, 2, 6, 0.5))
    # F from the shape functions' gradient: the dx family (APIC at the thesis's CFL number, tau =
    # 1/gamma at a quarter of it) and the APIC stride family.
    sg = "shape-gradient"
    for dx in (0.1, 0.07, 0.05):
        pts.append(("human", sg, dx, step(dx), "0", 2, 2, 6, 0.2, 0, sg))
        pts.append(("human", sg, dx, step(dx, 4), repr(TAU_DAMPING), 2, 2, 6, 0.2, 0, sg))
        pts.append(("human", sg, dx, step(), "0", 2, 2, 6, 0.5, 0, sg))
    # Does the walker converge with it? The step at dx 0.1 mm (APIC, tau = 1/gamma), then the dx
    # family over the four placements for APIC at the thesis's CFL number, APIC at the thesis's
    # step at every dx, and tau = 1/gamma at a quarter of the CFL number; cheapest first.
    tau = repr(TAU_DAMPING)
    pts += [("human", "sg-dt", 0.1, step(k=k), "0", 2, 2, 6, 0.2, 0, sg) for k in (2, 4, 8)]
    pts += [("human", "sg-dt", 0.1, step(k=k), tau, 2, 2, 6, 0.2, 0, sg) for k in (1, 2, 8)]
    for dx in (0.1, 0.07, 0.05):
        for dt, t in ((step(dx), "0"), (step(), "0"), (step(dx, 4), tau)):
            pts += [("human", "sg-placement", dx, dt, t, 2, 2, 6, 0.2, shift, sg)
                    for shift in (0,) + SHIFTS]
    # The fixed step's dx family one refinement further (CFL 0.36 at dx 0.035 mm).
    pts += [("human", "sg-fine", 0.035, step(), "0", 2, 2, 6, 0.2, shift, sg)
            for shift in (0,) + SHIFTS]
    # Does a finer grid reorder the designs? The eight at dx 0.05 mm (thesis CFL number, 22 rows).
    pts += [(d, "sg-fine", 0.05, step(0.05), "0", 2, 2, 6, 0.2, 0, sg) for d, _ in DESIGNS]
    # A candidate `accurate` with the shape gradient (APIC, the thesis's step, [2, 2, 8]): the
    # human design's rows and step, the eight designs' ranking against 22 rows and against
    # dx 0.07 mm, their gait over 1.2 s, and 2D against 3D (3D last: minutes a point).
    names = [d for d, _ in DESIGNS]
    acc = "sg-accurate"
    pts += [("human", acc, 0.1, step(), "0", 2, 2, rows, 0.2, 0, sg) for rows in (8, 12, 16)]
    pts += [("human", acc, 0.1, step(k=k), "0", 2, 2, 8, 0.2, 0, sg) for k in (0.5, 2)]
    pts += [(d, acc, 0.1, step(), "0", 2, 2, 8, 0.2, 0, sg) for d in names]
    pts += [(d, acc, 0.1, step(), "0", 2, 2, 12, 0.2, 0, sg) for d in names]
    pts += [(d, acc, 0.07, step(0.07), "0", 2, 2, 8, 0.2, 0, sg) for d in names]
    pts += [(d, acc, 0.1, step(), "0", 2, 2, 8, 1.2, 0, sg) for d in names]
    first = ["human", "ga-thesis-seed1", "cmaes-levels-seed1", "cmaes-restart-thesis-seed2"]
    pts += [(d, acc, 0.1, step(), "0", 2, 3, 8, 0.2, 0, sg)
            for d in first + [d for d in names if d not in first]]
    # A larger step for `accurate`: the step that `time.cfl = 0.25` (and 0.4) gives at dx 0.1 mm,
    # as `magevo simulate` reports it (so that these points are the preset's runs, bit for bit):
    # the human design's distance, the eight designs' ranking at 0.2 and 1.2 s, and 3D.
    cfl = "sg-cfl"
    pts += [("human", cfl, 0.1, CFL_DT[c], "0", 2, 2, 8, 0.2, 0, sg) for c in (0.25, 0.4)]
    pts += [(d, cfl, 0.1, CFL_DT[0.25], "0", 2, 2, 8, 0.2, 0, sg) for d in names]
    pts += [(d, cfl, 0.1, CFL_DT[0.25], "0", 2, 3, 8, 0.2, 0, sg) for d in first]
    pts += [(d, cfl, 0.1, CFL_DT[0.25], "0", 2, 2, 8, 1.2, 0, sg) for d in names]
    pts += [(d, cfl, 0.1, CFL_DT[0.25], "0", 2, 3, 8, 0.2, 0, sg) for d in names if d not in first]
    # The 2D model in plane stress (`physics.plane = "stress"`): a narrow strip's bending
    # stiffness, against plane strain's infinitely wide one, to set beside 3D.
    pts += [(d, "plane-stress", 0.1, step(), "0", 2, 2, 8, 0.2, 0, sg, "stress") for d in names]
    # Is the grid floor's reach (1.5 cells above its top node layer, a depth of the body that
    # shrinks with dx) what makes the distance fall with dx? The fixed step's dx family over the
    # four placements again, with a floor on the particles at 0.3 mm (`physics.particle_floor_mm`),
    # whose reach does not depend on dx.
    pf = "particle-floor"
    pts += [("human", pf, dx, step(), "0", 2, 2, 6, 0.2, shift, sg, "strain", "0.3")
            for dx in (0.1, 0.07, 0.05, 0.035) for shift in (0,) + SHIFTS]
    # Its strides over five cycles, and the eight designs at `accurate`'s lattice on it: their
    # ranking at dx 0.1 against dx 0.05 mm, and 2D against 3D.
    floor = ("strain", "0.3")
    pts += [("human", pf, dx, step(), "0", 2, 2, 6, 0.5, 0, sg) + floor for dx in (0.1, 0.07, 0.05)]
    pts += [(d, pf, dx, step(), "0", 2, 2, 8, 0.2, 0, sg) + floor
            for dx in (0.1, 0.05) for d, _ in DESIGNS]
    pts += [(d, pf, 0.1, step(), "0", 2, 3, 8, 0.2, 0, sg) + floor for d, _ in DESIGNS]
    # One refinement further (dx 0.025 mm, at half the step: 7e-7 s would be CFL 0.5 there), and
    # dx 0.035 at that step too, to see what the step alone does at the finest grids.
    pts += [("human", pf, 0.025, step(k=2), "0", 2, 2, 6, 0.2, shift, sg) + floor
            for shift in (0,) + SHIFTS]
    pts += [("human", pf, 0.035, step(k=2), "0", 2, 2, 6, 0.2, 0, sg) + floor]
    # The step and the window at `accurate`'s lattice on it: CFL 0.25 and half and a quarter of
    # the thesis's step; the eight designs over 1.2 s.
    pts += [("human", pf, 0.1, dt, "0", 2, 2, 8, 0.2, 0, sg) + floor
            for dt in (CFL_DT[0.25], step(k=2), step(k=4), 6.5e-7, 6e-7, 5e-7, 4e-7, 3e-7, 2.5e-7)]
    pts += [(d, pf, 0.1, step(), "0", 2, 2, 8, 1.2, 0, sg) + floor for d, _ in DESIGNS]
    # A candidate `accurate` within 2% of the reference: dx 0.05 mm at [2, 2, 4] (the same 15
    # rows as [2, 2, 8] at 0.1 mm, 2x its particles in 2D, 4x in 3D). The eight designs at 0.2 and
    # 1.2 s; the human design over 1.2 s at the finer grids for that window's reference; then the
    # eight in 3D (about 35 minutes a point here).
    fine = "pf-dx05"
    pts += [(d, fine, 0.05, step(), "0", 2, 2, 4, t, 0, sg) + floor
            for t in (0.2, 1.2) for d, _ in DESIGNS]
    pts += [("human", fine, dx, step(), "0", 2, 2, 6, 1.2, 0, sg) + floor for dx in (0.05, 0.035)]
    pts += [("human", fine, 0.1, step(), "0", 2, 2, 12, 0.2, 0, sg) + floor]
    # Its step: half and a quarter of the thesis's at dx 0.05 mm, [2, 2, 4].
    pts += [("human", fine, 0.05, step(k=k), "0", 2, 2, 4, 0.2, 0, sg) + floor for k in (2, 4)]
    pts += [(d, fine, 0.05, step(), "0", 2, 3, 4, 0.2, 0, sg) + floor for d, _ in DESIGNS]
    if designs:
        for d, _ in DESIGNS[1:]:
            for t in ("0", "7e-05", repr(TAU_DAMPING)):
                pts.append((d, "designs", 0.1, step(), t))
        # 2D against 3D at `accurate`'s lattice ([2, 2, 8]) with tau = 1/gamma; APIC's points
        # are scripts/convergence.py's (results/convergence/friction-mu1, phase 11).
        for d, _ in DESIGNS:
            pts.append((d, "2d-3d", 0.1, step(), repr(TAU_DAMPING), 2, 2, 8))
        for d, _ in DESIGNS:
            pts.append((d, "2d-3d", 0.1, step(), repr(TAU_DAMPING), 2, 3, 8))
        # Past the window: 1.2 s in 2D at [2, 2, 8], to compare with the convergence study's
        # APIC points (phase 10): does the gait's verdict (walks on, flips) hold?
        for d in ("human", "cmaes-direction-seed2", "ga-thesis-seed1"):
            pts.append((d, "1.2s", 0.1, step(), repr(TAU_DAMPING), 2, 2, 8, 1.2))
    return pts


DEFAULT_EXTRAS = (2, 2, 6, 0.2, 0, "affine", "strain", "")


def extras(p):
    """A point's (low_layers, dim, rows per cell across the thickness, duration in s, y shift in
    cells, strain update, 2D plane condition, particle floor's height in mm or "" for the grid
    floor), defaults (2, 2, 6, 0.2, 0, "affine", "strain", "")."""
    return tuple(p[5:13]) + DEFAULT_EXTRAS[len(p[5:13]):]


def key(p):
    d, _, dx, dt, tau = p[:5]
    layers, dim, rows, duration, shift, strain, plane, floor = extras(p)
    return (f"{d}_{dx}_{dt!r}_{tau}" + (f"_layers{layers}" if layers != 2 else "")
            + (f"_{dim}d" if dim != 2 else "") + (f"_rows{rows}" if rows != 6 else "")
            + (f"_{duration}s" if duration != 0.2 else "") + (f"_y{shift}" if shift else "")
            + ("_sg" if strain != "affine" else "") + (f"_plane-{plane}" if plane != "strain" else "")
            + (f"_pfloor{floor}" if floor else ""))


def ident(p):
    """What makes two points the same simulation (the step to 7 digits: computed two ways, it is
    one point)."""
    return (p[0], p[2], f"{p[3]:.6e}", p[4]) + extras(p)


def simulate(p):
    d, family, dx, dt, tau = p[:5]
    layers, dim, rows, duration, shift, strain, plane, floor = extras(p)
    args = command(d, dx, dt, tau, layers, dim, rows, duration, shift, strain, plane, floor)
    out = os.path.join(SCRATCH, key(p))
    s = simulate_once([BIN] + args[1:] + ["-q", "--threads", "1"], out, nice=True)  # the jobs share the cores
    header, data = read_trajectory(os.path.join(out, "trajectory.csv"))
    rise, _ = central_rise(header, data)
    strides = cycle_strides(header, data, duration)
    return dict(design=d, family=family, dx_mm=dx, dt_s=repr(dt), flip_time_s=tau,
                low_layers=layers, dim=dim, rows_per_cell=rows, duration_s=duration,
                y_shift_cells=shift, strain_update=strain, plane=plane, particle_floor_mm=floor,
                particles=s["particles"],
                steps=s["steps"],
                distance_mm=f'{s["distance_mm"]:.5f}', rise_um=f"{rise:.3f}",
                strides_mm=";".join(f"{v:.5f}" for v in strides),
                wall_s=f'{s["wall_s"]:.1f}', command=shlex.join(args))


def cycle_strides(header, data, duration):
    """The central segment's advance along y (mm) over each whole field cycle of the run."""
    yc = header.index("seg4_y_mm")

    def y_at(t):
        return min(data, key=lambda r: abs(r[0] - t))[yc]

    cycles = int(round(duration / CYCLE_S))
    return [y_at((k + 1) * CYCLE_S) - y_at(k * CYCLE_S) for k in range(cycles)]


def row_ident(r):
    return (r["design"], float(r["dx_mm"]), f'{float(r["dt_s"]):.6e}', r["flip_time_s"],
            int(r.get("low_layers") or 2), int(r.get("dim") or 2), int(r.get("rows_per_cell") or 6),
            float(r.get("duration_s") or 0.2), float(r.get("y_shift_cells") or 0),
            r.get("strain_update") or "affine", r.get("plane") or "strain",
            r.get("particle_floor_mm") or "")


def load():
    if not os.path.exists(POINTS):
        return []
    with open(POINTS) as f:
        return list(csv.DictReader(f))


def run(args):
    os.makedirs(OUT, exist_ok=True)
    done = {row_ident(r) for r in load()}
    # A simulation is one point however many families name it: run each once.
    seen, unique = set(done), []
    for p in points(args.designs):
        if args.family and p[1] not in args.family:
            continue
        k = ident(p)
        if k not in seen:
            seen.add(k)
            unique.append(p)
    new = not os.path.exists(POINTS)
    if not new:
        with open(POINTS) as f:
            header = next(csv.reader(f))
        if header != FIELDS:
            # A column was added since the table was written: rewrite it with the new header
            # (the old rows leave it empty) before appending, atomically.
            old = load()
            with open(POINTS + ".tmp", "w", newline="") as f:
                w = csv.DictWriter(f, FIELDS, restval="")
                w.writeheader()
                w.writerows(old)
            os.replace(POINTS + ".tmp", POINTS)
    with open(POINTS, "a", newline="") as f, ThreadPoolExecutor(args.jobs) as pool:
        w = csv.DictWriter(f, FIELDS)
        if new:
            w.writeheader()
        for row in pool.map(simulate, unique):
            w.writerow(row)
            f.flush()
            print(f'{row["design"]} dx {row["dx_mm"]} dt {row["dt_s"]} tau {row["flip_time_s"]}: '
                  f'{row["distance_mm"]} mm ({row["wall_s"]} s)', flush=True)


def table(w, title, header):
    """A table's heading line (`title` begins with "\\n## " and ends with "\\n"), `header` row and
    the separator row under it."""
    w(title)
    w(header)
    w("|" + "---|" * (header.count("|") - 1))


def report(_args):
    rows = load()
    by_ident = {row_ident(r): r for r in rows}

    def find(design, dx, dt, tau, *rest):
        """The row of a point given as in `points` (design, dx, dt, tau[, layers, dim, rows, duration])."""
        return by_ident.get(ident((design, None, dx, dt, tau) + rest))

    lines = []
    w = lines.append
    w("# The walker against the transfer's filter time (scripts/flip-study.py)\n")
    w("2D, friction floor mu = 1, [2, 2, 6] per cell, 0.2 s; distance (mm) / central segment's "
      "highest rise after landing (um). Each row's command is in points.csv.\n")
    name = {"0": "0 (APIC)", "inf": "inf (pure FLIP)", repr(TAU_DAMPING): "1/gamma = 5.6 ms"}
    w("## Against tau (human design, dx 0.1 mm, thesis step)\n")
    w("| flip_time_s | distance / rise |")
    w("|---|---|")
    for t in TAUS:
        r = find("human", 0.1, step(), t)
        if r:
            w(f'| {name.get(t, t)} | {float(r["distance_mm"]):.4f} / {float(r["rise_um"]):.1f} |')
    table(w, "\n## Against the step (human design, dx 0.1 mm)\n",
              "| flip_time_s | CFL 0.126 (7e-7 s) | 0.063 | 0.0315 | 0.0158 |")
    for t in DT_TAUS:
        w(distances_row(name.get(t, t), [find("human", 0.1, step(k=k), t) for k in (1, 2, 4, 8)]))
    table(w, "\n## Against dx at the thesis's CFL number (human design)\n",
              "| flip_time_s | 0.1 mm | 0.07 | 0.05 | 0.035 |")
    for t in DT_TAUS:
        w(distances_row(name.get(t, t), [find("human", dx, step(dx), t) for dx in (0.1, 0.07, 0.05, 0.035)]))
    table(w, "\n## Against dx at a quarter of the thesis's CFL number (human design)\n",
              "| flip_time_s | 0.1 mm | 0.07 | 0.05 |")
    t = repr(TAU_DAMPING)
    w(distances_row(name[t], [find("human", dx, step(dx, 4), t) for dx in (0.1, 0.07, 0.05)]))
    table(w, "\n## The floor's contact band about 0.2 mm thick at every dx (human design)\n",
              "| | dx 0.1 mm, 2 layers | 0.07, 3 layers | 0.05, 4 layers |")
    for t, k, label in (("0", 1, "APIC, thesis CFL number"),
                        (repr(TAU_DAMPING), 4, "tau = 1/gamma, a quarter of it")):
        w(distances_row(label, [find("human", dx, step(dx, k), t, layers)
                            for dx, layers in ((0.1, 2), (0.07, 3), (0.05, 4))]))
    placement(find, w)
    strides(find, w)
    shape_gradient(find, w)
    sg_convergence(find, w)
    sg_accurate(find, w)
    sg_cfl(find, w)
    particle_floor(find, w)
    designs = [d for d, _ in DESIGNS]
    if any(r["family"] == "designs" for r in rows):
        w("\n## The eight designs at dx 0.1 mm, thesis step: distance (mm) / rise (um)\n")
        taus = ("0", "7e-05", repr(TAU_DAMPING))
        w("| design | " + " | ".join(name.get(t, t) for t in taus) + " |")
        w("|---|---|---|---|")
        dist = {t: [] for t in taus}
        for d in designs:
            got = [find(d, 0.1, step(), t) for t in taus]
            if all(got):
                for t, r in zip(taus, got):
                    dist[t].append(float(r["distance_mm"]))
                w(f"| {d} | " + " | ".join(f'{float(r["distance_mm"]):.3f} / '
                                           f'{float(r["rise_um"]):.1f}' for r in got) + " |")
        if len(dist["0"]) >= 3:
            for t in taus[1:]:
                w(f"\nSpearman against APIC over {len(dist['0'])} designs, tau {name.get(t, t)}: "
                  f"{spearman(dist['0'], dist[t]):.3f}")
    two_against_three(find, designs, w)
    past_the_window(find, w)
    with open(os.path.join(OUT, "tables.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    print("\n".join(lines))


def placement(find, w):
    """The dx family over four placements of the robot on the grid (0, 1/4, 1/2, 3/4 of a cell
    along y): each placement's distance, their mean and their spread (max - min) in % of it."""
    variants = (("0", 1, "APIC, thesis CFL number"),
                (repr(TAU_DAMPING), 4, "tau = 1/gamma, a quarter of it"))
    if not any(find("human", 0.1, step(0.1, k), t, 2, 2, 6, 0.2, SHIFTS[0]) for t, k, _ in variants):
        return
    table(w, "\n## Where the lattice sits on the grid (human design, the robot moved along y by 0, 1/4, "
      "1/2, 3/4 of a cell): distance (mm) per placement; mean, spread (max - min) in % of the mean\n",
          "| | dx (mm) | 0 | 1/4 | 1/2 | 3/4 | mean | spread |")
    for t, k, label in variants:
        for dx in (0.1, 0.07, 0.05):
            placement_row(w, label, dx, [find("human", dx, step(dx, k), t, 2, 2, 6, 0.2, sh)
                                         for sh in (0,) + SHIFTS])


def placement_row(w, label, dx, got):
    """One row of a placement table: each placement's distance (`got`, None where missing), their
    mean and spread; returns the mean, or None unless every placement is there."""
    d = [float(r["distance_mm"]) for r in got if r]
    cells = " | ".join(f'{float(r["distance_mm"]):.4f}' if r else "–" for r in got)
    mean = sum(d) / len(d) if len(d) == len(got) else None
    tail = f"{mean:.4f} | {100 * (max(d) - min(d)) / mean:.1f}%" if mean else "– | –"
    w(f"| {label} | {dx} | {cells} | {tail} |")
    return mean


def strides(find, w):
    """The central segment's advance per field cycle over 0.5 s, against dx at one step."""
    variants = (("0", 1, "APIC, thesis step"), (repr(TAU_DAMPING), 4, "tau = 1/gamma, a quarter of it"))
    got = [(label, dx, find("human", dx, step(k=k), t, 2, 2, 6, 0.5))
           for t, k, label in variants for dx in (0.1, 0.07, 0.05, 0.035)]
    if not any(r for _, _, r in got):
        return
    table(w, "\n## The advance per field cycle over 0.5 s, one step for every dx (human design): "
      "central segment's advance (mm) in each 0.1 s cycle\n",
          "| | dx (mm) | CFL number | cycle 1 | 2 | 3 | 4 | 5 | distance |")
    for label, dx, r in got:
        if r:
            cfl = 0.126 * float(r["dt_s"]) / THESIS_DT * 0.1 / dx
            cells = " | ".join(f"{float(v):.4f}" for v in r["strides_mm"].split(";"))
            w(f'| {label} | {dx} | {cfl:.3f} | {cells} | {float(r["distance_mm"]):.4f} |')


def shape_gradient(find, w):
    """The dx and stride families with F from the shape functions' gradient beside the affine
    update: distance (mm) affine / shape gradient, and the shape gradient's strides."""
    sg = "shape-gradient"
    variants = (("APIC, thesis CFL number, 0.2 s", "0", lambda dx: step(dx), 0.2),
                ("tau = 1/gamma, a quarter of it, 0.2 s", repr(TAU_DAMPING), lambda dx: step(dx, 4), 0.2),
                ("APIC, 7e-7 s at every dx, 0.5 s", "0", lambda dx: step(), 0.5))
    dxs = (0.1, 0.07, 0.05)
    if not any(find("human", dx, f(dx), t, 2, 2, 6, d, 0, sg) for _, t, f, d in variants for dx in dxs):
        return
    table(w, "\n## F from the shape functions' gradient (human design): distance (mm), affine / shape "
      "gradient\n",
          "| | dx 0.1 mm | 0.07 | 0.05 |")
    cell = lambda r: f'{float(r["distance_mm"]):.4f}' if r else "–"
    for label, t, f, d in variants:
        w(f"| {label} | " + " | ".join(
            f'{cell(find("human", dx, f(dx), t, 2, 2, 6, d))} / {cell(find("human", dx, f(dx), t, 2, 2, 6, d, 0, sg))}'
            for dx in dxs) + " |")
    rows = [find("human", dx, step(), "0", 2, 2, 6, 0.5, 0, sg) for dx in dxs]
    w("| its strides per cycle (0.5 s, shape gradient) | " + " | ".join(
        ", ".join(f"{float(v):.3f}" for v in r["strides_mm"].split(";")) if r else "–"
        for r in rows) + " |")


def sg_convergence(find, w):
    """With F from the shape gradient: the step at dx 0.1 mm, and the dx family's distance over
    four placements with the Richardson extrapolation of their means."""
    sg, tau = "shape-gradient", repr(TAU_DAMPING)
    if not find("human", 0.1, step(k=2), "0", 2, 2, 6, 0.2, 0, sg):
        return
    table(w, "\n## F from the shape gradient, against the step (human design, dx 0.1 mm, [2, 2, 6], "
          "0.2 s): distance (mm)\n", "| | CFL 0.126 (7e-7 s) | 0.063 | 0.0315 | 0.0158 |")
    for t, label in (("0", "APIC"), (tau, "tau = 1/gamma")):
        w(distances_row(label, [find("human", 0.1, step(k=k), t, 2, 2, 6, 0.2, 0, sg)
                                for k in (1, 2, 4, 8)]))
    table(w, "\n## F from the shape gradient, against dx over four placements (human design, [2, 2, 6], "
          "0.2 s): distance (mm) per placement (0, 1/4, 1/2, 3/4 of a cell along y); mean, spread "
          "(max - min) in % of the mean\n",
          "| | dx (mm) | 0 | 1/4 | 1/2 | 3/4 | mean | spread |")
    every = (0.1, 0.07, 0.05, 0.035)
    variants = (("APIC, thesis CFL number", "0", lambda dx: step(dx), (0.1, 0.07, 0.05), ()),
                ("APIC, 7e-7 s at every dx", "0", lambda dx: step(), every, ()),
                ("tau = 1/gamma, a quarter of the CFL number", tau, lambda dx: step(dx, 4),
                 (0.1, 0.07, 0.05), ()),
                ("APIC, 7e-7 s (3.5e-7 s at dx 0.025), floor on the particles at 0.3 mm", "0",
                 lambda dx: step() if dx > 0.03 else step(k=2), every + (0.025,), ("strain", "0.3")))
    fits = []
    for label, t, f, dxs, more in variants:
        means = []
        for dx in dxs:
            m = placement_row(w, label, dx, [find("human", dx, f(dx), t, 2, 2, 6, 0.2, sh, sg, *more)
                                             for sh in (0,) + SHIFTS])
            if m is not None:
                means.append(m)
        # Richardson over the three finest dx with all four placements.
        if len(means) >= 3:
            hs = dxs[len(means) - 3:len(means)]
            fit = richardson(hs, means[-3:])
            fits.append(f"- {label}: means {', '.join(f'{m:.4f}' for m in means)}; " + (
                f"over dx {', '.join(map(str, hs))}: observed order {fit[1]:.2f}, extrapolated "
                f"{fit[0]:.4f} mm (" + ", ".join(f"dx {h} {100 * (m / fit[0] - 1):+.1f}%"
                                                 for h, m in zip(dxs, means)) + ")"
                if fit else "no Richardson fit (the differences change sign or do not shrink)"))
    if fits:
        w("\nRichardson in dx on the placement means:\n")
        for line in fits:
            w(line)


def distances_row(label, found):
    return f"| {label} | " + " | ".join(
        f'{float(r["distance_mm"]):.4f}' if r else "–" for r in found) + " |"


def rule_cell(r):
    """A point's "distance / rise" cell, * where the rise is above the height rule's 6.6 um."""
    if not r:
        return "–"
    rise = float(r["rise_um"])
    return f'{float(r["distance_mm"]):.3f} / {rise:.1f}{" *" if rise > MAX_RISE_UM else ""}'


def sg_accurate(find, w):
    """The candidate `accurate` with the shape gradient (APIC, thesis step, [2, 2, 8]): the human
    design's rows and step, and the eight designs against 22 rows, dx 0.07 mm, 1.2 s and 3D."""
    sg = "shape-gradient"
    if not find("human", 0.1, step(), "0", 2, 2, 8, 0.2, 0, sg):
        return
    table(w, "\n## F from the shape gradient at the thesis's step (human design, dx 0.1 mm, 0.2 s): "
          "distance (mm) against the rows and the step\n",
          "| | [2, 2, 6] | [2, 2, 8] | [2, 2, 12] | [2, 2, 16] | [2, 2, 8] at CFL 0.25 | [2, 2, 8] at CFL 0.063 |")
    w(distances_row("APIC", [find("human", 0.1, step(), "0", 2, 2, r, 0.2, 0, sg) for r in (6, 8, 12, 16)]
                    + [find("human", 0.1, step(k=k), "0", 2, 2, 8, 0.2, 0, sg) for k in (0.5, 2)]))
    cols = (("[2, 2, 8]", 0.1, 2, 8, 0.2), ("[2, 2, 12]", 0.1, 2, 12, 0.2),
            ("dx 0.07, [2, 2, 8]", 0.07, 2, 8, 0.2), ("dx 0.05, [2, 2, 6]", 0.05, 2, 6, 0.2),
            ("1.2 s, [2, 2, 8]", 0.1, 2, 8, 1.2),
            ("3D, [2, 2, 8]", 0.1, 3, 8, 0.2), ("2D plane stress, [2, 2, 8]", 0.1, 2, 8, 0.2, "stress"))
    designs = [d for d, _ in DESIGNS]
    got = {(d, c[0]): find(d, c[1], step(c[1]), "0", 2, c[2], c[3], c[4], 0, sg, *c[5:])
           for d in designs for c in cols}
    table(w, "\n## F from the shape gradient, APIC, thesis CFL number: the eight designs, distance (mm) / "
          "rise (um), * above 6.6 um\n", "| design | " + " | ".join(c[0] for c in cols) + " |")
    for d in designs:
        w(f"| {d} | " + " | ".join(rule_cell(got[(d, c[0])]) for c in cols) + " |")
    base = cols[0][0]
    w("")
    for c in cols[1:]:
        against(w, got, designs, base, c[0], c[4] == 0.2)
    # Against the affine update at the same lattice (the convergence study's APIC points).
    affine = convergence_points("0.2")
    for dim, col in ((2, base), (3, "3D, [2, 2, 8]")):
        both = [d for d in designs if (d, dim) in affine and got[(d, col)]]
        if len(both) >= 3:
            a = [float(affine[(d, dim)]["distance_mm"]) for d in both]
            b = [float(got[(d, col)]["distance_mm"]) for d in both]
            change = [100 * (y / x - 1) for x, y in zip(a, b)]
            w(f"- {col} against the affine update's (results/convergence/friction-mu1): Spearman "
              f"{spearman(a, b):.3f} over {len(both)}, distances {min(change):+.1f}% to {max(change):+.1f}%")
    # 2D (plane strain, plane stress) against 3D, all with the shape gradient.
    for two in (base, "2D plane stress, [2, 2, 8]"):
        within_the_rule(w, got, designs, two, "3D, [2, 2, 8]")


def against(w, got, designs, base, col, distances=True):
    """One line: column `col` of the designs' table `got` against column `base`, the Spearman
    correlation of their distances, the range of the change (where `distances`) and how many
    height verdicts agree."""
    both = [d for d in designs if got[(d, base)] and got[(d, col)]]
    if len(both) < 3:
        return
    a = [float(got[(d, base)]["distance_mm"]) for d in both]
    b = [float(got[(d, col)]["distance_mm"]) for d in both]
    agree = sum((float(got[(d, base)]["rise_um"]) > MAX_RISE_UM) == (float(got[(d, col)]["rise_um"]) > MAX_RISE_UM)
                for d in both)
    line = f"- {base} against {col}: Spearman {spearman(a, b):.3f} over {len(both)}"
    if distances:
        change = [100 * (y / x - 1) for x, y in zip(a, b)]
        line += f", distances {min(change):+.1f}% to {max(change):+.1f}%"
    w(line + f", height verdicts agree on {agree} of {len(both)}")


def within_the_rule(w, got, designs, two, three, gap=True):
    """One line: the 2D column `two` against the 3D column `three` over the designs within the
    height rule in both (where not `gap`, any two columns, without 3D's difference from 2D)."""
    ok = [d for d in designs if got[(d, two)] and got[(d, three)]
          and all(float(got[(d, c)]["rise_um"]) <= MAX_RISE_UM for c in (two, three))]
    if len(ok) < 3:
        return
    a = [float(got[(d, two)]["distance_mm"]) for d in ok]
    b = [float(got[(d, three)]["distance_mm"]) for d in ok]
    line = (f"- {two} against {three} over the {len(ok)} within the height rule in both: Spearman "
            f"{spearman(a, b):.3f}")
    if gap:
        diff = [100 * (y / x - 1) for x, y in zip(a, b)]
        line += (f", 3D {min(diff):+.1f}% to {max(diff):+.1f}% of 2D "
                 f"(mean |difference| {sum(map(abs, diff)) / len(diff):.1f}%)")
    w(line)


def particle_floor(find, w):
    """The floor on the particles at 0.3 mm: the human design's rows and step, the eight designs
    at `accurate`'s lattice (dx 0.05 mm, 1.2 s, 3D) and at the candidate dx 0.05 mm, [2, 2, 4],
    beside the grid floor's points."""
    sg, floor = "shape-gradient", ("strain", "0.3")
    if not find("human", 0.1, step(), "0", 2, 2, 8, 0.2, 0, sg, *floor):
        return
    table(w, "\n## The floor on the particles (0.3 mm), human design, dx 0.1 mm, 0.2 s: distance (mm) "
          "against the rows\n", "| | [2, 2, 6] | [2, 2, 8] | [2, 2, 12] |")
    w(distances_row("APIC", [find("human", 0.1, step(), "0", 2, 2, r, 0.2, 0, sg, *floor) for r in (6, 8, 12)]))
    steps = (CFL_DT[0.25], step(), 6.5e-7, 6e-7, 5e-7, 4e-7, step(k=2), 3e-7, 2.5e-7, step(k=4))
    table(w, "\n## The floor on the particles (0.3 mm), human design, dx 0.1 mm, [2, 2, 8], 0.2 s: "
          "distance (mm) against the step (s)\n",
          "| | CFL 0.25 | " + " | ".join(f"{dt:.3g}" for dt in steps[1:]) + " |")
    w(distances_row("APIC", [find("human", 0.1, dt, "0", 2, 2, 8, 0.2, 0, sg, *floor) for dt in steps]))
    cols = (("[2, 2, 8]", 0.1, 2, 8, 0.2, floor), ("dx 0.05, [2, 2, 8]", 0.05, 2, 8, 0.2, floor),
            ("1.2 s, [2, 2, 8]", 0.1, 2, 8, 1.2, floor), ("3D, [2, 2, 8]", 0.1, 3, 8, 0.2, floor),
            ("dx 0.05, [2, 2, 4]", 0.05, 2, 4, 0.2, floor), ("dx 0.05, [2, 2, 4], 1.2 s", 0.05, 2, 4, 1.2, floor),
            ("3D, dx 0.05, [2, 2, 4]", 0.05, 3, 4, 0.2, floor),
            ("grid floor, [2, 2, 8]", 0.1, 2, 8, 0.2, ()), ("grid floor, 3D, [2, 2, 8]", 0.1, 3, 8, 0.2, ()))
    designs = [d for d, _ in DESIGNS]
    got = {(d, c[0]): find(d, c[1], step(), "0", 2, c[2], c[3], c[4], 0, sg, *c[5])
           for d in designs for c in cols}
    table(w, "\n## The floor on the particles (0.3 mm), APIC, 7e-7 s: the eight designs, distance (mm) / "
          "rise (um), * above 6.6 um\n", "| design | " + " | ".join(c[0] for c in cols) + " |")
    for d in designs:
        w(f"| {d} | " + " | ".join(rule_cell(got[(d, c[0])]) for c in cols) + " |")
    w("")
    for base, col in (("[2, 2, 8]", "dx 0.05, [2, 2, 8]"), ("[2, 2, 8]", "1.2 s, [2, 2, 8]"),
                      ("[2, 2, 8]", "3D, [2, 2, 8]"), ("[2, 2, 8]", "dx 0.05, [2, 2, 4]"),
                      ("dx 0.05, [2, 2, 4]", "dx 0.05, [2, 2, 4], 1.2 s"),
                      ("dx 0.05, [2, 2, 4]", "3D, dx 0.05, [2, 2, 4]"),
                      ("grid floor, [2, 2, 8]", "grid floor, 3D, [2, 2, 8]")):
        against(w, got, designs, base, col, "1.2 s" not in col)
    for two, three in (("[2, 2, 8]", "3D, [2, 2, 8]"), ("dx 0.05, [2, 2, 4]", "3D, dx 0.05, [2, 2, 4]"),
                       ("grid floor, [2, 2, 8]", "grid floor, 3D, [2, 2, 8]")):
        within_the_rule(w, got, designs, two, three)
    for two, three in (("[2, 2, 8]", "1.2 s, [2, 2, 8]"), ("dx 0.05, [2, 2, 4]", "dx 0.05, [2, 2, 4], 1.2 s")):
        within_the_rule(w, got, designs, two, three, gap=False)


def sg_cfl(find, w):
    """The shape gradient at [2, 2, 8] with the step of CFL 0.25 against the thesis's step: the
    eight designs at 0.2 s, 1.2 s and in 3D."""
    sg = "shape-gradient"
    if not find("human", 0.1, CFL_DT[0.25], "0", 2, 2, 8, 0.2, 0, sg):
        return
    table(w, "\n## F from the shape gradient, [2, 2, 8], the step of CFL 0.25 against the thesis's "
          "(CFL 0.126): distance (mm) / rise (um), * above 6.6 um\n",
          "| design | 2D, 0.126 | 2D, 0.25 | 2D 1.2 s, 0.126 | 2D 1.2 s, 0.25 | 3D, 0.126 | 3D, 0.25 |")
    cols = [(dim, dur, dt) for dim, dur in ((2, 0.2), (2, 1.2), (3, 0.2)) for dt in (step(), CFL_DT[0.25])]
    designs = [d for d, _ in DESIGNS]
    got = {(d, c): find(d, 0.1, c[2], "0", 2, c[0], 8, c[1], 0, sg) for d in designs for c in cols}
    for d in designs:
        w(f"| {d} | " + " | ".join(rule_cell(got[(d, c)]) for c in cols) + " |")
    w("")
    for k in range(0, len(cols), 2):
        a_col, b_col = cols[k], cols[k + 1]
        both = [d for d in designs if got[(d, a_col)] and got[(d, b_col)]]
        if len(both) < 3:
            continue
        a = [float(got[(d, a_col)]["distance_mm"]) for d in both]
        b = [float(got[(d, b_col)]["distance_mm"]) for d in both]
        change = [100 * (y / x - 1) for x, y in zip(a, b)]
        agree = sum((float(got[(d, a_col)]["rise_um"]) > 6.6) == (float(got[(d, b_col)]["rise_um"]) > 6.6)
                    for d in both)
        w(f"- {a_col[0]}D, {a_col[1]} s, CFL 0.25 against the thesis's step: Spearman {spearman(a, b):.3f} "
          f"over {len(both)}, distances {min(change):+.1f}% to {max(change):+.1f}%, height verdicts "
          f"agree on {agree} of {len(both)}")
    two, three = cols[1], cols[5]
    ok = [d for d in designs if got[(d, two)] and got[(d, three)]
          and all(float(got[(d, c)]["rise_um"]) <= 6.6 for c in (two, three))]
    if len(ok) >= 3:
        w(f"- at CFL 0.25, 2D against 3D over the {len(ok)} within the height rule in both: Spearman "
          f"{spearman([float(got[(d, two)]['distance_mm']) for d in ok], [float(got[(d, three)]['distance_mm']) for d in ok]):.3f}")


CONVERGENCE_POINTS = os.path.join(ROOT, "results", "convergence", "friction-mu1", "points.csv")


def convergence_points(duration):
    """The convergence study's APIC points at [2, 2, 8], dx 0.1 mm and the thesis step, for the
    given duration ("0.2" or "1.2" s), by (design, dim)."""
    if not os.path.exists(CONVERGENCE_POINTS):
        return {}
    with open(CONVERGENCE_POINTS) as f:
        return {(r["design"], int(r["dim"])): r for r in csv.DictReader(f)
                if r["per_cell"] == "2x2x8" and r["dt"] == "thesis"
                and r["duration_s"] == duration and float(r["dx_mm"]) == 0.1}


def two_against_three(find, designs, w):
    """2D against 3D at [2, 2, 8]: APIC from the convergence study, tau = 1/gamma from here."""
    apic = {k: (float(r["distance_mm"]), float(r["rise_um"]))
            for k, r in convergence_points("0.2").items()}
    tau = repr(TAU_DAMPING)
    flip = {}
    for d in designs:
        for dim in (2, 3):
            r = find(d, 0.1, step(), tau, 2, dim, 8)
            if r:
                flip[(d, dim)] = (float(r["distance_mm"]), float(r["rise_um"]))
    if not any(k[1] == 3 for k in flip):
        return
    table(w, "\n## 2D against 3D at [2, 2, 8] (dx 0.1 mm, thesis step, 3D on the half strip): "
      "distance (mm) / rise (um), * above 6.6 um\n",
          "| design | APIC 2D | APIC 3D | tau = 1/gamma 2D | tau = 1/gamma 3D |")
    cell = lambda v: f"{v[0]:.3f} / {v[1]:.1f}{' *' if v[1] > 6.6 else ''}" if v else "–"
    for d in designs:
        w(f"| {d} | " + " | ".join(cell(m.get((d, dim))) for m in (apic, flip) for dim in (2, 3))
          + " |")
    for label, m in (("APIC", apic), ("tau = 1/gamma", flip)):
        both = [d for d in designs if (d, 2) in m and (d, 3) in m]
        ok = [d for d in both if m[(d, 2)][1] <= 6.6 and m[(d, 3)][1] <= 6.6]
        if len(both) >= 3:
            line = (f"\n{label}: Spearman 2D against 3D {spearman([m[(d, 2)][0] for d in both], [m[(d, 3)][0] for d in both]):.3f}"
                    f" over {len(both)}")
            if len(ok) >= 3:
                line += (f", {spearman([m[(d, 2)][0] for d in ok], [m[(d, 3)][0] for d in ok]):.3f}"
                         f" over the {len(ok)} within the height rule in both")
            agree = sum((m[(d, 2)][1] > 6.6) == (m[(d, 3)][1] > 6.6) for d in both)
            w(line + f"; height verdicts agree on {agree} of {len(both)}")


def past_the_window(find, w):
    """1.2 s at [2, 2, 8] in 2D: APIC from the convergence study (phase 10), tau = 1/gamma here."""
    apic = convergence_points("1.2")
    rows = [(d, apic.get((d, 2)), find(d, 0.1, step(), repr(TAU_DAMPING), 2, 2, 8, 1.2))
            for d in ("human", "cmaes-direction-seed2", "ga-thesis-seed1")]
    if not any(r for _, _, r in rows):
        return
    table(w, "\n## Past the window: 1.2 s in 2D at [2, 2, 8] (dx 0.1 mm, thesis step): distance (mm) / "
      "rise (um)\n",
          "| design | APIC | tau = 1/gamma |")
    cell = lambda r: f'{float(r["distance_mm"]):.3f} / {float(r["rise_um"]):.1f}' if r else "–"
    for d, a, f in rows:
        w(f"| {d} | {cell(a)} | {cell(f)} |")


def figure(_args):
    """docs/img/shape-gradient.png: (a) the human design's distance against dx with F from the
    shape gradient, every placement and their mean; (b) the eight designs' 2D against 3D
    distance at `accurate`'s lattice, with the shape gradient and with the affine update."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    by_ident = {row_ident(r): r for r in load()}
    find = lambda *p: by_ident.get(ident((p[0], None) + p[1:]))
    sg = "shape-gradient"
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.2))
    for label, t, f, dxs, colour in (
            ("APIC, 7e-7 s at every dx", "0", lambda dx: step(), (0.1, 0.07, 0.05, 0.035), "C0"),
            ("APIC, thesis CFL number", "0", lambda dx: step(dx), (0.1, 0.07, 0.05), "C1"),
            ("tau = 1/gamma, a quarter of it", repr(TAU_DAMPING), lambda dx: step(dx, 4),
             (0.1, 0.07, 0.05), "C2")):
        means = []
        for dx in dxs:
            d = [float(r["distance_mm"]) for r in
                 (find("human", dx, f(dx), t, 2, 2, 6, 0.2, sh, sg) for sh in (0,) + SHIFTS) if r]
            a.plot([dx] * len(d), d, ".", color=colour, alpha=0.5)
            if len(d) == 1 + len(SHIFTS):
                means.append((dx, sum(d) / len(d)))
        if means:
            a.plot(*zip(*means), "o-", color=colour, label=f"{label} (mean of 4 placements)")
    a.set_xscale("log")
    a.minorticks_off()
    a.set_xticks([0.035, 0.05, 0.07, 0.1], ["0.035", "0.05", "0.07", "0.1"])
    a.set_xlabel("dx (mm)")
    a.set_ylabel("human design's distance at 0.2 s (mm)")
    a.set_title("(a) F from the shape gradient, [2, 2, 6]: dx does not converge")
    a.legend(fontsize=7)
    affine = convergence_points("0.2")
    designs = [d for d, _ in DESIGNS]
    for label, pick, mk in (
            ("shape gradient", lambda d, dim: find(d, 0.1, step(), "0", 2, dim, 8, 0.2, 0, sg), "o"),
            ("affine (before)", lambda d, dim: affine.get((d, dim)), "x")):
        pts = [(pick(d, 2), pick(d, 3)) for d in designs]
        pts = [(float(p["distance_mm"]), float(q["distance_mm"]), float(p["rise_um"]) > 6.6 or
                float(q["rise_um"]) > 6.6) for p, q in pts if p and q]
        if pts:
            b.plot([x for x, _, bad in pts if not bad], [y for _, y, bad in pts if not bad], mk,
                   label=f"{label}, within the height rule")
            b.plot([x for x, _, bad in pts if bad], [y for _, y, bad in pts if bad], mk, mfc="none",
                   color="grey", label=f"{label}, above it")
    lo, hi = b.get_xlim()
    b.plot([lo, hi], [lo, hi], ":", color="k", lw=0.8)
    b.set_xlabel("2D distance at 0.2 s (mm)")
    b.set_ylabel("3D distance (half strip) at 0.2 s (mm)")
    b.set_title("(b) eight designs at accurate's lattice, 2D against 3D")
    b.legend(fontsize=7)
    fig.tight_layout()
    out = os.path.join(ROOT, "docs", "img", "shape-gradient.png")
    fig.savefig(out, dpi=110)
    print(out)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("--jobs", type=int, default=2)
    r.add_argument("--designs", action="store_true", help="also the eight designs at dx 0.1 mm")
    r.add_argument("--family", action="append", help="run only this family's points (repeatable)")
    sub.add_parser("report")
    sub.add_parser("figure", help="docs/img/shape-gradient.png (needs matplotlib)")
    args = ap.parse_args()
    {"run": run, "report": report, "figure": figure}[args.cmd](args)


if __name__ == "__main__":
    main()
