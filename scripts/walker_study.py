"""What the study scripts share: running `magevo simulate` once per output folder, reading a
trajectory, the central segment's rise, the Spearman rank correlation, the runs of results/
whose best was checked in 3D, simulating a run's design (screened or not), and writing a file
atomically.

Imported by scripts/convergence.py, scripts/random-2d-3d.py, scripts/mo-front-3d.py,
scripts/rise-2d-3d.py, scripts/screen-2d-3d.py, scripts/screen-select.py, scripts/flip-study.py and scripts/flip-snap.py (each run as `python3 scripts/NAME.py`, so this folder is on the path).
"""

import csv
import glob
import io
import json
import os
import subprocess
import tomllib

# The walker falls onto the floor for its first ~30 ms; the rise is measured after it has landed.
LANDED_S = 0.05


def simulate_once(args, out, nice=False):
    """`args` (a `magevo simulate` command line without `--out`) into the folder `out`, unless
    an earlier call finished it: summary.json is written last, so its presence means the run
    ended, and the study continues where it stopped. A run that ended "cancelled" (the study was
    stopped by a signal, which `magevo simulate` answers by writing what it had) is no result and
    runs again. Returns the summary; raises RuntimeError with the command and its error output
    when the simulation fails."""
    summary = os.path.join(out, "summary.json")
    if os.path.exists(summary):
        with open(summary) as f:
            if json.load(f).get("termination_reason") == "cancelled":
                os.remove(summary)
    if not os.path.exists(summary):
        cmd = (["nice", "-n", "10"] if nice else []) + list(args) + ["--out", str(out)]
        done = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        if done.returncode != 0:
            raise RuntimeError(f"{' '.join(map(str, args))} failed:\n{done.stderr.strip()}")
    with open(summary) as f:
        return json.load(f)


def simulate_run(magevo, run, dim, out, sets=(), evaluation=None, screen=None):
    """`magevo simulate` on one thread in run directory `run`'s scenario at `dim`, of the run's
    best design or of its evaluation "GEN:INDEX" (decoded by the run's encoding), as `screen` =
    (copies, angle in degrees) perturbed copies (`fitness.robust`) when given, with `sets` last;
    into `out` by simulate_once. Returns the summary."""
    args = [magevo, "simulate", "-q", "--threads", "1", "--run", run, "--dim", str(dim)]
    if evaluation is not None:
        args += ["--evaluation", evaluation]
    if screen is not None:
        copies, angle = screen
        args += ["--set", f"fitness.robust.perturbations={copies}",
                 "--set", f"fitness.robust.angle_deg={angle}"]
    for s in sets:
        args += ["--set", s]
    return simulate_once(args, out)


def write_atomically(path, text):
    """`text` into `path` by way of `path`.tmp, moved into place, so that the file is never half
    written."""
    tmp = f"{path}.tmp"
    with open(tmp, "w", newline="") as f:
        f.write(text)
    os.replace(tmp, path)


def write_rows(path, rows):
    """`rows` (dicts with the same keys, in order) as a CSV file with a header, atomically."""
    buf = io.StringIO(newline="")
    w = csv.DictWriter(buf, fieldnames=list(rows[0]))
    w.writeheader()
    w.writerows(rows)
    write_atomically(path, buf.getvalue())


def read_trajectory(path):
    """A trajectory.csv as its header and rows of floats."""
    with open(path) as f:
        rows = list(csv.reader(f))
    return rows[0], [[float(v) for v in r] for r in rows[1:]]


def central_rise(header, data):
    """The central segment's highest mean height after landing (t >= LANDED_S) above its height
    at t = 0, in um (what the thesis's height rule compares with 6.6 um; negative while it stays
    below), and the time of that highest point. A run stopped before landing: its whole record."""
    zc = header.index("seg4_z_mm")
    after = [r for r in data if r[0] >= LANDED_S] or data[1:] or data
    top = max(after, key=lambda r: r[zc])
    return 1e3 * (top[zc] - data[0][zc]), top[0]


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


def pearson(a, b):
    n = len(a)
    ma, mb = sum(a) / n, sum(b) / n
    cov = sum((x - ma) * (y - mb) for x, y in zip(a, b))
    va = sum((x - ma) ** 2 for x in a)
    vb = sum((y - mb) ** 2 for y in b)
    return cov / (va * vb) ** 0.5


def spearman(a, b):
    """The Spearman rank correlation of two equally long sequences (ties at their mean rank)."""
    return pearson(ranks(a), ranks(b))


def screened_in_search(run):
    """Whether the run's search confirmed its bests by a perturbed 2D screen (`[multi_fidelity]`
    with `fitness.robust` in its scenario): its winner was chosen by the screen, so it is no
    evidence for the screen."""
    with open(os.path.join(run, "config.resolved.toml"), "rb") as f:
        mf = tomllib.load(f).get("multi_fidelity", {})
    return "robust" in mf.get("scenario", {}).get("fitness", {})


def checked_runs(results):
    """(run directory, 3D outcome, 3D distance mm, the check's scenario overrides) for every run
    under `results` whose best was simulated in 3D, less those screened in their search."""
    out = []
    for run in sorted(glob.glob(os.path.join(results, "*", "seed*", ""))):
        run = run.rstrip(os.sep)
        if screened_in_search(run):
            continue
        verify = os.path.join(run, "verify", "verify.json")
        best3d = os.path.join(run, "3d-best", "summary.json")
        if os.path.exists(verify):
            with open(verify) as f:
                v = json.load(f)
            if v.get("dim") != 3:
                continue
            top = [d for d in v["designs"] if d["rank"] == 1][0]
            sets = [s for s in v["overrides"] if not s.startswith("dim=")]
            out.append((run, top["verify_reason"], top["verify_distance_mm"], sets))
        elif os.path.exists(best3d):
            with open(best3d) as f:
                s = json.load(f)
            with open(os.path.join(run, "3d-best", "scenario.resolved.toml"), "rb") as f:
                fitness = tomllib.load(f)["fitness"]
            sets = [f"fitness.height_rule.max_rise_mm={fitness['height_rule']['max_rise_mm']}",
                    f"fitness.height_from_s={fitness.get('height_from_s', 0.0)}"]
            out.append((run, s["termination_reason"], s["distance_mm"], sets))
    return out


def distinct_checked_runs(results):
    """checked_runs, each design counted once: runs that repeat another evaluation for evaluation
    (results/README.md) have the same best design and 3D check, and only the first is kept."""
    runs, seen = [], set()
    for r in checked_runs(results):
        with open(os.path.join(r[0], "best.toml"), "rb") as f:
            key = (repr(tomllib.load(f)["vector"]), repr(r[3]))
        if key not in seen:
            seen.add(key)
            runs.append(r)
    return runs

