#!/usr/bin/env python3
"""Tests scripts/screen-select.py on a made-up results folder with a stand-in for `magevo
simulate`: the order in which a run's designs are screened (the best, then the search's distinct
completed designs by fitness, each named by its evaluation), where the screening stops, which
winners are simulated in 3D, the winner's second screen on other draws, the summary's counts, and
that a second call simulates nothing again."""

import json
import os
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))

# A design passes the screen when its first value is at least 0.5, and holds in 3D when its
# second is positive. Without --design it is the run's best.toml. Each call records its arguments.
FAKE = r'''#!/usr/bin/env python3
import json, os, sys, tomllib
args = sys.argv[1:]
out = args[args.index("--out") + 1]
run = args[args.index("--run") + 1]
if "--evaluation" in args:
    g, i = (int(v) for v in args[args.index("--evaluation") + 1].split(":"))
    records = [json.loads(l) for l in open(os.path.join(run, "evaluations.jsonl"))]
    design = [e["design"] for e in records if (e["generation"], e["index"]) == (g, i)][0]
else:
    design = tomllib.load(open(os.path.join(run, "best.toml"), "rb"))["vector"]
os.makedirs(out)
json.dump(args, open(out + ".args.json", "w"))
if "fitness.robust.perturbations=8" in args:
    # On other draws (a seed of its own) the design [0.6, 1.0] fails: its first pass was luck.
    ok = design[0] >= 0.5 and not ("fitness.robust.seed=1" in args and design[0] == 0.6)
    s = {"robust": {"fitness_mm": 1.0 if ok else -20.0, "perturbation_fitness_mm": [1.0, 1.0 if ok else -20.0],
                    "worst_reason": "completed" if ok else "height"}}
else:
    assert args[args.index("--dim") + 1] == "3", args
    s = {"termination_reason": "completed" if design[1] > 0 else "height", "distance_mm": 2.0}
json.dump(s, open(os.path.join(out, "summary.json"), "w"))
open(os.path.join(out, "trajectory.csv"), "w").write("t_s,seg4_z_mm\n0.0,1.0\n")
'''


def run_dir(root, name, best, evaluations):
    d = os.path.join(root, name)
    os.makedirs(os.path.join(d, "verify"))
    with open(os.path.join(d, "config.resolved.toml"), "w") as f:
        f.write("[multi_fidelity]\ndim = 3\n")
    with open(os.path.join(d, "run.json"), "w") as f:
        json.dump({"preset": "code" if "bad" in name else "thesis"}, f)
    with open(os.path.join(d, "best.toml"), "w") as f:
        f.write(f"fitness_mm = 3.0\nvector = {best!r}\n")
    with open(os.path.join(d, "verify", "verify.json"), "w") as f:
        json.dump({"dim": 3, "overrides": ["dim=3", "x=1"],
                   "designs": [{"rank": 1, "verify_reason": "height", "verify_distance_mm": 1.5}]}, f)
    with open(os.path.join(d, "evaluations.jsonl"), "w") as f:
        for i, (design, fit, reason) in enumerate([(best, 3.0, "completed"), *evaluations]):
            f.write(json.dumps({"generation": i // 2, "index": i % 2, "design": design,
                                "fitness_mm": fit, "termination_reason": reason}) + "\n")
        # A multi-fidelity confirmation of the best is no candidate of its own.
        f.write(json.dumps({"generation": 0, "index": 0, "design": [0.95, 1.0], "fitness_mm": 8.0,
                            "termination_reason": "completed", "fidelity": "high"}) + "\n")
    return d


with tempfile.TemporaryDirectory() as tmp:
    fake = os.path.join(tmp, "magevo")
    with open(fake, "w") as f:
        f.write(FAKE)
    os.chmod(fake, 0o755)
    res = os.path.join(tmp, "results")
    # The best passes: it is the winner, and its own 3D check is its verdict.
    run_dir(res, "keep/seed1", [0.9, -1.0], [([0.8, 1.0], 2.0, "completed")])
    # The best fails; a stopped design with a higher fitness is never screened; the repeat of
    # the best neither; [0.6, 1.0] (1.2 mm) passes after [0.2, 1.0] (1.5 mm) fails.
    b = run_dir(res, "move/seed1", [0.1, 1.0],
                [([0.7, 1.0], 9.0, "height"), ([0.1, 1.0], 3.0, "completed"), ([0.6, 1.0], 1.2, "completed"),
                 ([0.2, 1.0], 1.5, "completed"), ([0.9, 1.0], 0.5, "completed")])
    # The winner fails in 3D.
    run_dir(res, "move-bad/seed1", [0.11, 1.0], [([0.5, -1.0], 2.5, "completed")])
    # Nothing passes within three designs.
    n = run_dir(res, "none/seed1", [0.12, 1.0], [([0.2, 1.0], 2.0, "completed"), ([0.3, 1.0], 1.0, "completed"),
                                                 ([0.9, 1.0], 0.5, "completed")])
    cmd = [sys.executable, os.path.join(HERE, "screen-select.py"), "--results", res, "--magevo", fake,
           "--jobs", "1", "--max-candidates", "3"]
    done = subprocess.run(cmd, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    out = done.stdout
    assert out.startswith("4 runs; screen: 8 copies in 2D at ±5°"), out
    assert "winners that are the run's best (their verdict helped choose the angle): 1 of 1 fail in 3D (100.0%)  keep/seed1" in out, out
    assert "winners the screen moved to another design (the test): 1 of 2 fail in 3D (50.0%)  move-bad/seed1" in out, out
    assert "all winners: 2 of 3 fail in 3D (66.7%)" in out, out
    assert "  moved, at the code preset: 1 of 1 fail in 3D (100.0%)  move-bad/seed1" in out, out
    assert "  moved, at the thesis preset: 0 of 1 fail in 3D (0.0%)" in out, out
    assert "runs without a winner in 3 designs: 1  none/seed1" in out, out
    assert "moved winners that pass again on other draws (fitness.robust.seed=1): 1 of 1 fail in 3D (100.0%)  move-bad/seed1" in out, out
    assert "moved winners that fail on other draws: 0 of 1 fail in 3D (0.0%)" in out, out
    assert "all winners that pass again on other draws: 2 of 2 fail in 3D (100.0%)  keep/seed1 move-bad/seed1" in out, out
    assert "median 0.617, range 0.400-0.833" in out, out
    s = json.load(open(os.path.join(b, "screen-select-angle5", "select.json")))
    assert [c["design"] for c in s["candidates"]] == [[0.1, 1.0], [0.2, 1.0], [0.6, 1.0]], s["candidates"]
    assert s["winner"] == 2 and s["winner_3d"]["reason"] == "completed", s
    assert s["fresh"]["seed"] == 1 and s["fresh"]["worst_reason"] == "height", s
    args_f = json.load(open(os.path.join(b, "screen-select-angle5", "fresh-seed1.args.json")))
    assert args_f[args_f.index("--evaluation") + 1] == "1:1" and "fitness.robust.seed=1" in args_f, args_f
    # The best's screen is screen-2d-3d.py's folder; a later candidate is given by its values, and
    # the 3D check is the check's scenario without the screen's copies.
    assert os.path.exists(os.path.join(b, "screen-2d-angle5", "summary.json"))
    args2 = json.load(open(os.path.join(b, "screen-select-angle5", "cand02.args.json")))
    # [0.6, 1.0] is the run's fourth record: generation 1, index 1.
    assert s["candidates"][2]["evaluation"] == "1:1", s["candidates"]
    assert args2[args2.index("--evaluation") + 1] == "1:1" and "x=1" in args2 and "dim=3" not in args2, args2
    args3 = json.load(open(os.path.join(b, "screen-select-angle5", "3d.args.json")))
    assert args3[args3.index("--dim") + 1] == "3" and "fitness.robust.perturbations=8" not in args3, args3
    assert not os.path.exists(os.path.join(res, "keep", "seed1", "screen-select-angle5", "3d")), "known verdict"
    assert not os.path.exists(os.path.join(n, "screen-select-angle5", "cand03")), "stops at --max-candidates"
    # Only the winner's unperturbed 2D run and the 3D one keep their trajectory.
    has = lambda *p: os.path.exists(os.path.join(b, "screen-select-angle5", *p, "trajectory.csv"))
    assert has("cand02") and has("3d"), "the winner's trajectories"
    assert not has("cand01") and not has("fresh-seed1"), "a rejected candidate's, the repeat's"
    # A second call simulates nothing again: the stand-in would fail on an existing folder.
    again = subprocess.run(cmd, capture_output=True, text=True)
    assert again.returncode == 0 and again.stdout == out, again.stderr
    # Allowed a fourth candidate, the run without a winner is screened on (from its fourth) and
    # finds one; the others are left as they were.
    more = subprocess.run(cmd[:-1] + ["4"], capture_output=True, text=True)
    assert more.returncode == 0, more.stderr
    assert "runs without a winner in 4 designs: 0" in more.stdout, more.stdout
    s = json.load(open(os.path.join(n, "screen-select-angle5", "select.json")))
    assert s["winner"] == 3 and s["max_candidates"] == 4, s

print("screen-select: ok")
