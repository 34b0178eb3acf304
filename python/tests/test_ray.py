"""Optimization runs on a Ray cluster of a head and two worker nodes (separate processes)."""

import os
import signal
import subprocess
import sys
import time

import shutil

from runs import ROBOT, VERIFY, assert_same_run, normalized, normalized_verify, pym


def ray_run(cluster, out, *extra, wait=True):
    args = ["optimize", *ROBOT, "--executor", "ray", "--address", cluster.address, "--out", str(out), *extra]
    if wait:
        return pym(args, env=cluster.env, timeout=240)
    return subprocess.Popen([sys.executable, "-m", "magevo", *args], env=cluster.env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def local_run(out, *extra):
    return pym(["optimize", *ROBOT, "--workers", "2", "--quiet", "--out", str(out), *extra])


def test_ray_run_equals_local_run(ray_cluster, tmp_path):
    r = ray_run(ray_cluster, tmp_path / "ray", "--generations", "3")
    assert "on 2 workers (ray)" in r.stderr
    local_run(tmp_path / "local", "--generations", "3")
    assert_same_run(tmp_path / "ray", tmp_path / "local")


def test_resume_on_ray(ray_cluster, tmp_path):
    ray_run(ray_cluster, tmp_path / "ray", "--generations", "2")
    r = ray_run(ray_cluster, tmp_path / "ray", "--resume", "--generations", "3")
    assert "3 generations" in r.stdout
    # The same stop-and-resume on the local executor (config.resolved.toml keeps generations = 2).
    local_run(tmp_path / "local", "--generations", "2")
    local_run(tmp_path / "local", "--resume", "--generations", "3")
    assert_same_run(tmp_path / "ray", tmp_path / "local")
    # And the results are those of a run never stopped.
    local_run(tmp_path / "whole", "--generations", "3")
    a, b = normalized(tmp_path / "ray"), normalized(tmp_path / "whole")
    for k in ["generations.csv", "evaluations.jsonl", "best.toml", "checkpoint.json"]:
        assert a[k] == b[k], k


def test_a_dead_worker_costs_a_retry_not_the_run(ray_cluster, tmp_path):
    # Longer evaluations (~1 s) so that the kill lands mid-generation.
    extra = ["--generations", "3", "--set", "scenario.duration_s=0.03"]
    p = ray_run(ray_cluster, tmp_path / "ray", *extra, wait=False)
    gens = tmp_path / "ray" / "generations.csv"
    deadline = time.time() + 120
    while time.time() < deadline and p.poll() is None:
        if gens.exists() and len(gens.read_text().splitlines()) >= 2:  # generation 0 recorded
            break
        time.sleep(0.2)
    time.sleep(0.5)  # generation 1 is running on both workers
    pid = ray_cluster.raylet_pid(ray_cluster.worker_ports[0])
    assert pid is not None, "worker node 0's raylet not found"
    os.kill(pid, signal.SIGKILL)  # the whole worker node goes: its raylet and its workers
    out, _ = p.communicate(timeout=240)
    assert p.returncode == 0, out
    assert "3 generations, 12 evaluations (0 failed)" in out
    local_run(tmp_path / "local", *extra)
    assert_same_run(tmp_path / "ray", tmp_path / "local")


def test_verify_on_ray_equals_local_verify(ray_cluster, tmp_path):
    local_run(tmp_path / "a", "--generations", "2")
    local_run(tmp_path / "b", "--generations", "2", "--seed", "4")
    for run in ("a", "b"):
        shutil.copytree(tmp_path / run, tmp_path / f"ray-{run}")
    pym(["verify", str(tmp_path / "a"), str(tmp_path / "b"), *VERIFY, "--workers", "2"])
    r = pym(["verify", str(tmp_path / "ray-a"), str(tmp_path / "ray-b"), *VERIFY,
             "--executor", "ray", "--address", ray_cluster.address], env=ray_cluster.env, timeout=240)
    assert "rank" in r.stdout
    for run in ("a", "b"):
        x, y = normalized_verify(tmp_path / run), normalized_verify(tmp_path / f"ray-{run}")
        x["verify.json"]["run_dir"] = y["verify.json"]["run_dir"]
        assert x == y, run
