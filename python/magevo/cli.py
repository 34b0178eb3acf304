"""`python -m magevo simulate|optimize|verify|report ...`: the `magevo` CLI from the Python package,
with a choice of executor for `optimize` and `verify`.

    python -m magevo simulate [SCENARIO.toml] [--design D] [--dim 2|3] [--out DIR] [CLI flags...]
    python -m magevo optimize EXPERIMENT.toml --executor ray [--address ADDR] [CLI flags...]
    python -m magevo verify RUN_DIR... --dim 3 --top K --executor ray [--address ADDR]
    python -m magevo report RUN_DIR... [--out DIR]

The flags, the run directory, the printed summary and the error messages are the `magevo`
ones; `--executor ray` evaluates each generation (or the verification's simulations) as Ray tasks
(one CPU each) on the cluster at `--address` (default: a new local one; "auto": the one `ray
start` made on this machine).
"""

from __future__ import annotations

import argparse
import math
import os
import sys

from . import api
from ._core import MagevoError


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m magevo", description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    o = sub.add_parser("optimize", help="optimize a design (as `magevo optimize`)")
    o.add_argument("experiment", nargs="?", help="an experiment file (default: the built-in study)")
    o.add_argument("--algorithm", help="cmaes or ga")
    o.add_argument("--seed", type=int, help="master seed")
    o.add_argument("--generations", type=int, help="generations")
    o.add_argument("--popsize", type=int, help="candidates per generation")
    o.add_argument("--preset", help="thesis (default) or thesis-code")
    o.add_argument("--objective", help="a test function instead of a robot: NAME:N")
    o.add_argument("--target", type=float, help="stop when the best fitness reaches this")
    o.add_argument("--workers", type=int, help="local executor: parallel evaluations (0 = one per core)")
    o.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                   help="override any experiment key by its dotted path")
    o.add_argument("--out", default="out/optimize", help="the run directory")
    o.add_argument("--resume", action="store_true", help="continue the run in --out")
    o.add_argument("--max-wall", type=float, metavar="S", help="stop (resumably) after S seconds")
    _executor_args(o)
    o.add_argument("--quiet", "-q", action="store_true", help="no progress lines")
    v = sub.add_parser("verify", help="re-simulate runs' best designs at another fidelity (as `magevo verify`)")
    v.add_argument("run_dirs", nargs="+", metavar="RUN_DIR", help="run directories (the seeds of a study)")
    v.add_argument("--dim", type=int, default=3, help="dimension of the check (default 3)")
    v.add_argument("--top", type=int, default=1, help="best distinct designs per run (default 1)")
    v.add_argument("--rank", choices=["search", "confirmed"], default="search",
                   help="rank the search's evaluations, or a multi-fidelity run's confirmed designs")
    v.add_argument("--duration", type=float, help="simulated time, s (default: the run's)")
    v.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                   help="override any scenario key by its dotted path")
    v.add_argument("--workers", type=int, default=0, help="local executor: parallel simulations (0 = one per core)")
    _executor_args(v)
    v.add_argument("--quiet", "-q", action="store_true", help="accepted for the CLI's sake (no progress is shown)")
    m = sub.add_parser("simulate", help="simulate one robot (as `magevo simulate`)")
    m.add_argument("scenario", nargs="?", help="a scenario file (default: the built-in walker)")
    m.add_argument("--preset", help="thesis (default) or thesis-code")
    m.add_argument("--design", help="human, a design file (best.toml), or comma-separated values "
                   "(values that start with a minus: --design=-0.5,...)")
    m.add_argument("--dim", type=int, help="2 or 3 (default: the scenario's)")
    m.add_argument("--duration", type=float, help="simulated time, s")
    m.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                   help="override any scenario key by its dotted path")
    m.add_argument("--out", default="out/simulate", help="output directory")
    m.add_argument("--animate", type=float, nargs="?", const=1.0, metavar="MS",
                   help="write animation.gif, a frame every MS ms of simulated time (default 1)")
    m.add_argument("--vtk", type=float, nargs="?", const=5.0, metavar="MS",
                   help="write VTK particle files every MS ms (default 5)")
    m.add_argument("--field-plot", action="store_true", help="write field.csv and the field plot")
    m.add_argument("--quiet", "-q", action="store_true", help="accepted for the CLI's sake (no progress is shown)")
    r = sub.add_parser("report", help="draw the report of run directories (as `magevo report`)")
    r.add_argument("run_dirs", nargs="+", metavar="RUN_DIR", help="run directories")
    r.add_argument("--out", help="output directory (default: report/ next to the first run)")
    return p


def _executor_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--executor", choices=["local", "ray"], default="local",
                   help="where evaluations run (default: local threads)")
    p.add_argument("--address", help="Ray cluster address (default: a new local cluster)")
    p.add_argument("--max-retries", type=int, default=3,
                   help="Ray: retries of a task whose worker died (default 3)")


def _fmt(v) -> str:
    return "none" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.4f}"


def optimize(a) -> int:
    if a.resume and (a.experiment or a.seed is not None or a.algorithm or a.sets):
        print(
            f"note: --resume uses {a.out}/config.resolved.toml; other settings are ignored "
            "(except --generations)",
            file=sys.stderr,
        )

    def progress(event, data):
        if a.quiet:
            return
        if event == "start":
            label, seed, done, workers, human = data
            if human is not None:
                print(f"human design: {human:.4f}", file=sys.stderr)
            print(f"{label} seed {seed} on {workers} workers ({a.executor})", file=sys.stderr)
        elif event == "mo_generation":
            hv = data["hypervolume"]
            hv = "" if hv is None else f", hypervolume {hv:.6f}"
            print(
                f"gen {data['generation']}: {data['evaluations']} evaluations, front of "
                f"{data['front_size']}{hv}",
                file=sys.stderr,
            )
        elif event == "generation":
            print(
                f"gen {data['generation']}: {data['evaluations']} evaluations, best "
                f"{data['best_mm']:.4f}, best so far {data['best_so_far_mm']:.4f}",
                file=sys.stderr,
            )

    load = {}
    if not a.resume:
        load = dict(
            preset=a.preset, algorithm=a.algorithm, seed=a.seed, popsize=a.popsize,
            objective=a.objective, target=a.target, sets=a.sets,
        )
    load["generations"] = a.generations
    try:
        s = api.optimize(
            None if a.resume else a.experiment,
            a.out,
            executor=a.executor,
            address=a.address,
            resume=a.resume,
            workers=a.workers,
            max_wall=a.max_wall,
            max_retries=a.max_retries,
            progress=progress,
            **load,
        )
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        print(f"resume with: python -m magevo optimize --out {a.out} --resume")
        return 130
    if s.get("multi_objective"):
        best = f"front in {os.path.join(a.out, 'front.csv')}"
    else:
        best = _fmt(s["best"]["fitness"]) if s["best"] else "none"
    print(
        f"{s['stop']}: {s['generations']} generations, {s['evaluations']} evaluations "
        f"({s['failures']} failed), best {best}, {s['wall_s']:.1f} s wall"
    )
    if s["evaluations_to_target"] is not None:
        print(f"target reached after {s['evaluations_to_target']} evaluations")
    if s["resumable"]:
        print(f"resume with: python -m magevo optimize --out {a.out} --resume")
    if s["stop"] == "cancelled":
        return 130
    print(f"wrote {a.out}")
    return 0


def verify(a) -> int:
    try:
        table = api.verify(
            a.run_dirs, dim=a.dim, top=a.top, rank=a.rank, duration=a.duration, sets=a.sets,
            executor=a.executor, address=a.address, workers=a.workers, max_retries=a.max_retries,
        )
    except KeyboardInterrupt:
        print("interrupted; nothing was written", file=sys.stderr)
        return 130
    print(table, end="")
    return 0


def simulate(a) -> int:
    try:
        r = api.simulate(
            a.scenario, a.design, preset=a.preset, dim=a.dim, duration=a.duration, out=a.out,
            animate=a.animate, vtk=a.vtk, field_plot=a.field_plot, sets=a.sets,
        )
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    s = r.summary
    print(
        f"fitness {s['fitness_mm']:.4f} mm (distance {s['distance_mm']:.4f} mm, "
        f"{s['termination_reason']}), {s['particles']} particles, {s['steps']} steps, "
        f"{s['wall_s']:.1f} s wall, {s['particle_steps_per_s'] / 1e6:.2f} M particle-steps/s"
    )
    print(f"height rule: {s['height_rule']}")
    for n in r.notes or []:
        print(f"note: {n}", file=sys.stderr)
    print(f"wrote {a.out}")
    return 0


def report(a) -> int:
    r = api.report(a.run_dirs, a.out)
    for n in r["notes"]:
        print(f"note: {n}", file=sys.stderr)
    print(f"wrote {r['html']} ({len(r['figures'])} figures)")
    return 0


def main(argv=None) -> int:
    a = _parser().parse_args(argv)
    command = {"optimize": optimize, "verify": verify, "simulate": simulate, "report": report}
    try:
        return command[a.command](a)
    except MagevoError as e:
        # The CLI's message, as `magevo` prints it.
        print(f"error: {e}", file=sys.stderr)
        return 1
