#!/usr/bin/env python3
"""Tests scripts/screen-2d-3d.py on a made-up results folder with a stand-in for `magevo
simulate`: which runs it screens (verify/ in 3D, 3d-best/; not a 2D verify, not a repeat of
another run's design), the overrides each screen gets, and the summary's counts."""

import csv
import json
import os
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))

# Records its arguments beside the folder it writes, and answers by the run's name: "pass" runs
# complete every copy, the others lose one.
FAKE = r'''#!/usr/bin/env python3
import json, os, sys
args = sys.argv[1:]
out = args[args.index("--out") + 1]
run = args[args.index("--run") + 1]
os.makedirs(out)
json.dump(args, open(out + ".args.json", "w"))
ok = os.path.basename(os.path.dirname(run)).startswith("pass")
copies = [1.0, 1.1] if ok else [1.0, -20.0]
json.dump({"robust": {"fitness_mm": min(copies), "perturbation_fitness_mm": copies,
                      "worst_reason": "completed" if ok else "height"}},
          open(os.path.join(out, "summary.json"), "w"))
'''


def run_dir(root, name, vector, rise_um, verify=None, best3d=None, screened=False):
    d = os.path.join(root, name)
    os.makedirs(os.path.join(d, "gait"))
    with open(os.path.join(d, "config.resolved.toml"), "w") as f:
        f.write("[multi_fidelity]\ndim = 2\n[multi_fidelity.scenario.fitness.robust]\nperturbations = 8\n"
                if screened else "[multi_fidelity]\ndim = 3\n")
    with open(os.path.join(d, "best.toml"), "w") as f:
        f.write(f"vector = {vector!r}\n")
    with open(os.path.join(d, "gait", "best_trajectory.csv"), "w") as f:
        f.write(f"t_s,seg4_z_mm\n0.0,1.0\n0.1,{1.0 + rise_um / 1e3}\n0.2,0.5\n")
    if verify is not None:
        os.makedirs(os.path.join(d, "verify"))
        with open(os.path.join(d, "verify", "verify.json"), "w") as f:
            json.dump(verify, f)
    if best3d is not None:
        os.makedirs(os.path.join(d, "3d-best"))
        with open(os.path.join(d, "3d-best", "summary.json"), "w") as f:
            json.dump(best3d, f)
        with open(os.path.join(d, "3d-best", "scenario.resolved.toml"), "w") as f:
            f.write("[fitness]\ncheck_final_step = true\n[fitness.height_rule]\nmax_rise_mm = 0.0066\n")
    return d


def verified(reason, dim=3, sets=("x=1",)):
    return {"dim": dim, "overrides": [f"dim={dim}", *sets],
            "designs": [{"rank": 0, "verify_reason": "completed", "verify_distance_mm": 9.0},
                        {"rank": 1, "verify_reason": reason, "verify_distance_mm": 2.0}]}


with tempfile.TemporaryDirectory() as tmp:
    fake = os.path.join(tmp, "magevo")
    with open(fake, "w") as f:
        f.write(FAKE)
    os.chmod(fake, 0o755)
    res = os.path.join(tmp, "results")
    run_dir(res, "pass-a/seed1", [0.1], -50.0, verify=verified("completed"))
    run_dir(res, "pass-a/seed2", [0.1], -50.0, verify=verified("completed"))  # a repeat of seed 1
    run_dir(res, "pass-b/seed1", [0.2], -5.0, verify=verified("height"))  # passes, fails in 3D
    c = run_dir(res, "fail-c/seed1", [0.3], -100.0, best3d={"termination_reason": "backward", "distance_mm": -0.4})
    run_dir(res, "fail-d/seed1", [0.4], -100.0, verify=verified("completed", dim=2))  # a 2D check
    # A winner the search's own screen chose: no evidence for the screen.
    run_dir(res, "pass-e/seed1", [0.5], -50.0, verify=verified("completed"), screened=True)
    done = subprocess.run([sys.executable, os.path.join(HERE, "screen-2d-3d.py"), "--results", res,
                           "--magevo", fake, "--jobs", "1"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    out = done.stdout
    assert out.startswith("3 distinct best designs simulated in 3D"), out
    assert "screen passes, holds in 3D:  1" in out, out
    assert "screen passes, fails in 3D:  1  pass-b/seed1" in out, out
    assert "screen fails, fails in 3D:   1" in out, out
    assert "all designs: 2 of 3 fail in 3D (66.7%)" in out, out
    assert "the designs that pass the screen: 1 of 2 fail in 3D (50.0%)" in out, out
    # The margin: pass-b's centre rises to -5 um, not 25 um inside the 6.6 um limit.
    assert "(a 25 µm margin): 1 of 2 fail in 3D (50.0%)  fail-c/seed1" in out, out
    assert "both: 0 of 1 fail in 3D (0.0%)" in out, out
    assert not os.path.exists(os.path.join(res, "pass-a", "seed2", "screen-2d-angle2")), "a repeat is screened once"
    assert not os.path.exists(os.path.join(res, "fail-d", "seed1", "screen-2d-angle2")), "a 2D check is no 3D check"
    assert not os.path.exists(os.path.join(res, "pass-e", "seed1", "screen-2d-angle2")), "screened in its search"
    # The overrides: verify.json's less the dimension; 3d-best's height rule keys.
    args_a = json.load(open(os.path.join(res, "pass-a", "seed1", "screen-2d-angle2.args.json")))
    assert "x=1" in args_a and "dim=3" not in args_a and args_a[args_a.index("--dim") + 1] == "2", args_a
    args_c = json.load(open(os.path.join(c, "screen-2d-angle2.args.json")))
    assert "fitness.height_rule.max_rise_mm=0.0066" in args_c and "fitness.height_from_s=0.0" in args_c, args_c
    assert "fitness.robust.perturbations=8" in args_c and "fitness.robust.angle_deg=2.0" in args_c, args_c
    with open(os.path.join(res, "screen-2d-3d", "points-angle2.csv")) as f:
        rows = {r["run"]: r for r in csv.DictReader(f)}
    assert rows["fail-c/seed1"]["copies_failed"] == "1" and rows["pass-a/seed1"]["copies_failed"] == "0", rows
    # A second call screens nothing again: the stand-in would fail on an existing folder.
    again = subprocess.run([sys.executable, os.path.join(HERE, "screen-2d-3d.py"), "--results", res,
                            "--magevo", fake, "--jobs", "1"], capture_output=True, text=True)
    assert again.returncode == 0 and again.stdout == out, again.stderr

print("screen-2d-3d: ok")
