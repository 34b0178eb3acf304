"""Measures what the Ray executor adds to a run, against the local executor, on the 2D walker.

    python python/bench/ray_overhead.py [--duration 0.1] [--popsize 4] [--generations 3]

Starts the test cluster (a head and two worker nodes of one CPU each, separate processes, on
127.0.0.1), then on the same candidates:
  1. per evaluation: one task at a time, round trip minus the evaluation's own wall time
     (submission, scheduling, argument and result transfer), against the same on the local side;
     and the pure per-task cost on a test function (a few microseconds of work);
  2. per generation: whole optimization runs with the same seed on both executors (2 workers
     each), generation by generation from generations.csv.
Prints JSON (what docs/python.md quotes).
"""

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))

import magevo  # noqa: E402
from conftest import RayCluster  # noqa: E402


def gen_times(run: Path):
    rows = (run / "generations.csv").read_text().splitlines()
    w = rows[0].split(",").index("wall_s")
    cum = [float(r.split(",")[w]) for r in rows[1:]]
    return [b - a for a, b in zip(cum, cum[1:])]  # generation 0 also holds the set-up


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=0.1)
    ap.add_argument("--popsize", type=int, default=4)
    ap.add_argument("--generations", type=int, default=3)
    ap.add_argument("--single", type=int, default=4)
    a = ap.parse_args()
    sets = [f"scenario.duration_s={a.duration}"]
    tmp = Path(tempfile.mkdtemp(prefix="magevo-bench-"))
    cluster = RayCluster(tmp).start()
    try:
        import os

        os.environ.update(cluster.env)
        import ray

        from magevo.ray_executor import RayDispatcher, _evaluate_task

        ray.init(address=cluster.address, log_to_driver=False)
        exp = magevo.load_experiment(popsize=a.popsize, generations=a.generations, seed=1, sets=sets)
        X = magevo.Solver.from_experiment(exp).ask()
        d = RayDispatcher()
        desc = exp.problem_description()
        desc_ref = ray.put(desc)
        # Warm up: one task on each worker (process start, import, first rebuild of the problem).
        d(desc, [list(X[0]), list(X[1])], None)

        # 1. Per evaluation, one at a time.
        ray_over, local_over, eval_s = [], [], []
        for x in X[: a.single]:
            t = time.perf_counter()
            e = magevo.Evaluation.from_wire(ray.get(_evaluate_task.remote(desc_ref, list(x))))
            ray_over.append(time.perf_counter() - t - e.wall_s)
            eval_s.append(e.wall_s)
            t = time.perf_counter()
            e2 = magevo.evaluate(exp, x)
            local_over.append(time.perf_counter() - t - e2.wall_s)
            assert e2.fitness == e.fitness
        sphere = magevo.load_experiment(objective="sphere:18")
        ref = ray.put(sphere.problem_description())
        ray.get([_evaluate_task.remote(ref, [0.5] * 18) for _ in range(4)])
        rt = []
        for _ in range(30):
            t = time.perf_counter()
            ray.get(_evaluate_task.remote(ref, [0.5] * 18))
            rt.append(time.perf_counter() - t)

        # 2. Per generation: whole runs, same seed, in the order local, ray, ray, local (the
        # machine is shared: alternating evens out drifts in its load).
        runs = {"local": [], "ray": []}
        totals = {"local": [], "ray": []}
        best = set()
        for i, name in enumerate(["local", "ray", "ray", "local"]):
            kw = dict(executor="local", workers=2) if name == "local" else dict(
                executor="ray", address=cluster.address)
            out = tmp / f"{name}{i}"
            t = time.perf_counter()
            s = magevo.optimize(exp, out, **kw)
            totals[name].append(time.perf_counter() - t)
            runs[name].extend(gen_times(out))
            best.add(json.dumps(s["best"]))
        assert len(best) == 1, "the executors found different bests"
        gl, gr = runs["local"], runs["ray"]
        mean_eval = statistics.mean(eval_s)
        report = {
            "machine": "2 cores; cluster: head (0 CPU) + 2 worker nodes of 1 CPU, one machine",
            "evaluation": f"2D walker, duration_s={a.duration}, popsize {a.popsize}",
            "evaluation_s": mean_eval,
            "per_evaluation_overhead_s": {
                "ray_median": statistics.median(ray_over),
                "local_median": statistics.median(local_over),
                "ray_fraction_of_evaluation": statistics.median(ray_over) / mean_eval,
            },
            "ray_task_round_trip_s_sphere_median": statistics.median(rt),
            "per_generation_s": {
                "local_mean": statistics.mean(gl),
                "ray_mean": statistics.mean(gr),
                "local": gl,
                "ray": gr,
                "ray_overhead_fraction": (statistics.mean(gr) - statistics.mean(gl)) / statistics.mean(gl),
            },
            "whole_run_s": totals,
            "same_best": True,
        }
        print(json.dumps(report, indent=2))
    finally:
        try:
            import ray

            ray.shutdown()
        except Exception:
            pass
        cluster.stop()


if __name__ == "__main__":
    main()
