#!/usr/bin/env python3
"""Choose each run's winner by the 2D screen, then check that winner in 3D.

The screen (scripts/screen-2d-3d.py, docs/validation.md): K copies of a design in 2D, each
segment's magnetization turned by its own uniform angle in ±ANGLE degrees (`fitness.robust`); it
passes when every copy completes. For every run that screen-2d-3d.py counts (its best simulated in
3D, its search not screened, repeats counted once), the winner under the screen is the best design
of the search that passes it: the run's best first (its screen is screen-2d-3d.py's,
RUN/screen-2d-angle<ANGLE>/), then the search's other distinct designs that completed, by their
fitness in the search, at most --max-candidates of them, each screened in the scenario of the run's
3D check into RUN/screen-select-angle<ANGLE>/cand<NN>/. The first that passes is simulated in 3D in
that scenario (RUN/screen-select-angle<ANGLE>/3d/) unless it is the best, whose 3D verdict is known,
and screened once more on draws of its own (--fresh-seed), since screening designs until one passes
favours lucky draws. RUN/screen-select-angle<ANGLE>/select.json records every candidate and the
verdicts.

Where the best passes, its 3D verdict helped choose ANGLE (the threshold was read off
screen-2d-3d.py's table), so it is no test of the screen; the winners that the screen moved to
another design are. The summary counts both, and how much 2D distance the screen cost.

Every simulation is skipped when its summary.json exists, so a stopped call continues where it
stopped; select.json is written last. A run without a winner is screened on when a later call
allows more candidates.

  python3 scripts/screen-select.py [--results results] [--out RESULTS/screen-2d-3d] [--angle 5]
      [--copies 8] [--max-candidates 12] [--fresh-seed 1] [--filter TEXT ...] [--jobs 2] [--magevo target/release/magevo]
"""

import argparse
import json
import os
import statistics
import tomllib
from concurrent.futures import ThreadPoolExecutor

from walker_study import distinct_checked_runs, simulate_run, write_atomically, write_rows

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def candidates(run, best):
    """The run's best design, then the search's other distinct designs that completed, by their
    fitness in the search (best first): (design vector, search fitness mm, "GEN:INDEX" or None for
    the best, which is simulated from best.toml)."""
    seen, out = {repr(best["vector"])}, [(best["vector"], best["fitness_mm"], None)]
    rows = []
    with open(os.path.join(run, "evaluations.jsonl")) as f:
        for line in f:
            e = json.loads(line)
            # A multi-fidelity confirmation is no design of the search.
            if (e.get("termination_reason") == "completed" and e.get("fitness_mm") is not None
                    and e.get("fidelity", "low") == "low"):
                rows.append((e["fitness_mm"], e["design"], f"{e['generation']}:{e['index']}"))
    # Sorted by fitness alone (stable, so ties keep the search's order).
    for fit, design, which in sorted(rows, key=lambda r: -r[0]):
        if repr(design) not in seen:
            seen.add(repr(design))
            out.append((design, fit, which))
    return out


def select(a, run, reason3, dist3, sets):
    """Screens the run's candidates in order until one passes; that one in 3D. Returns select.json's
    content (and writes it)."""
    folder = os.path.join(run, f"screen-select-angle{a.angle:g}")
    record = os.path.join(folder, "select.json")
    if os.path.exists(record):
        with open(record) as f:
            done = json.load(f)
        # A run without a winner is screened further when more candidates are allowed now.
        if done["winner"] is not None or done["max_candidates"] >= a.max_candidates:
            return with_fresh(a, run, done, sets, record)
    with open(os.path.join(run, "best.toml"), "rb") as f:
        best = tomllib.load(f)
    tried, winner = [], None
    for k, (design, fit, which) in enumerate(candidates(run, best)[: a.max_candidates]):
        # The best's screen is screen-2d-3d.py's: the same command, in the same folder.
        out = (os.path.join(run, f"screen-2d-angle{a.angle:g}") if k == 0
               else os.path.join(folder, f"cand{k:02d}"))
        r = simulate_run(a.magevo, run, 2, out, sets, which, (a.copies, a.angle))["robust"]
        tried.append(dict(candidate=k, evaluation=which, search_fitness_mm=fit,
                          screen_worst_reason=r["worst_reason"],
                          screen_copies_mm=r["perturbation_fitness_mm"], design=design))
        if r["worst_reason"] == "completed":
            winner = k
            break
        if k > 0:
            drop_trajectory(out)
    verdict = None
    if winner == 0:
        verdict = dict(reason=reason3, distance_mm=dist3, source="the run's own 3D check")
    elif winner is not None:
        s3 = simulate_run(a.magevo, run, 3, os.path.join(folder, "3d"), sets, tried[winner]["evaluation"])
        verdict = dict(reason=s3["termination_reason"], distance_mm=s3["distance_mm"],
                       source=os.path.relpath(os.path.join(folder, "3d"), a.results))
    content = dict(run=os.path.relpath(run, a.results), angle_deg=a.angle, copies=a.copies,
                   max_candidates=a.max_candidates, overrides=sets,
                   best_3d=dict(reason=reason3, distance_mm=dist3),
                   winner=winner, winner_3d=verdict, candidates=tried)
    os.makedirs(folder, exist_ok=True)
    return with_fresh(a, run, content, sets, record)


def drop_trajectory(out):
    """Removes a screen's trajectory.csv (its design unperturbed) where no one reads it: a rejected
    candidate's, and the second screen's, which repeats the winner's; summary.json keeps the
    verdict, and is what a later call skips by."""
    path = os.path.join(out, "trajectory.csv")
    if os.path.exists(path):
        os.remove(path)


def with_fresh(a, run, content, sets, record):
    """`content` with its winner screened again on draws of its own (`fitness.robust.seed` =
    --fresh-seed; the first screen's are seed 0's), into RUN/screen-select-angle<ANGLE>/fresh-seed<S>/,
    written to `record`. Screening designs until one passes favours one whose draws were lucky; a
    second screen on other draws is the check that the pass was not luck."""
    w = content["winner"]
    if w is not None and content.get("fresh", {}).get("seed") != a.fresh_seed:
        out = os.path.join(os.path.dirname(record), f"fresh-seed{a.fresh_seed}")
        r = simulate_run(a.magevo, run, 2, out, [*sets, f"fitness.robust.seed={a.fresh_seed}"],
                         content["candidates"][w]["evaluation"], (a.copies, a.angle))["robust"]
        content["fresh"] = dict(seed=a.fresh_seed, worst_reason=r["worst_reason"],
                                copies_mm=r["perturbation_fitness_mm"])
        drop_trajectory(out)
    write_atomically(record, json.dumps(content, indent=1))
    return content


def preset(run):
    """The preset the run searched at (run.json)."""
    with open(os.path.join(run, "run.json")) as f:
        return json.load(f).get("preset", "")


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--results", default=os.path.join(ROOT, "results"))
    p.add_argument("--out", default=None, help="default: RESULTS/screen-2d-3d")
    p.add_argument("--angle", type=float, default=5.0)
    p.add_argument("--copies", type=int, default=8)
    p.add_argument("--max-candidates", type=int, default=12,
                   help="designs screened per run, the best included; a run with none passing has no winner")
    p.add_argument("--fresh-seed", type=int, default=1,
                   help="the winner is screened again with fitness.robust.seed = this (other draws)")
    p.add_argument("--filter", action="append", default=[],
                   help="only runs whose name (e.g. cmaes-thesis/seed3) contains this; repeatable")
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--magevo", default=os.path.join(ROOT, "target", "release", "magevo"))
    a = p.parse_args()
    a.out = a.out or os.path.join(a.results, "screen-2d-3d")
    runs = [r for r in distinct_checked_runs(a.results)
            if not a.filter or any(t in os.path.relpath(r[0], a.results) for t in a.filter)]
    with ThreadPoolExecutor(a.jobs) as pool:
        done = list(pool.map(lambda r: select(a, *r), runs))
    rows = []
    for c in done:
        w = c["winner"]
        best_fit = c["candidates"][0]["search_fitness_mm"]
        rows.append(dict(
            run=c["run"], preset=preset(os.path.join(a.results, c["run"])),
            best_3d=c["best_3d"]["reason"], screened=len(c["candidates"]),
            winner=("" if w is None else w),
            winner_search_mm=("" if w is None else c["candidates"][w]["search_fitness_mm"]),
            best_search_mm=best_fit,
            fresh=("" if w is None else "pass" if c["fresh"]["worst_reason"] == "completed" else "fail"),
            winner_3d=("" if w is None else c["winner_3d"]["reason"]),
            winner_3d_mm=("" if w is None else c["winner_3d"]["distance_mm"])))
    os.makedirs(a.out, exist_ok=True)
    write_rows(os.path.join(a.out, f"select-angle{a.angle:g}.csv"), rows)
    kept = [r for r in rows if r["winner"] == 0]
    moved = [r for r in rows if r["winner"] not in ("", 0)]
    none = [r for r in rows if r["winner"] == ""]
    fails = lambda sel: [r["run"] for r in sel if r["winner_3d"] != "completed"]

    def line(label, sel):
        bad = fails(sel)
        pct = f" ({100 * len(bad) / len(sel):.1f}%)" if sel else ""
        return f"{label}: {len(bad)} of {len(sel)} fail in 3D{pct}  " + " ".join(bad)

    cost = [r["winner_search_mm"] / r["best_search_mm"] for r in moved if r["best_search_mm"] > 0]
    lines = [
        f"{len(rows)} runs; screen: {a.copies} copies in 2D at ±{a.angle:g}°, pass = all complete; "
        f"winner = the best design of the search that passes, of at most {a.max_candidates} screened",
        line("winners that are the run's best (their verdict helped choose the angle)", kept),
        line("winners the screen moved to another design (the test)", moved),
        line("all winners", kept + moved),
        *[line(f"  moved, at the {p} preset", [r for r in moved if r["preset"] == p])
          for p in sorted({r["preset"] for r in moved})],
        line(f"moved winners that pass again on other draws (fitness.robust.seed={a.fresh_seed})",
             [r for r in moved if r["fresh"] == "pass"]),
        line("moved winners that fail on other draws", [r for r in moved if r["fresh"] == "fail"]),
        line("all winners that pass again on other draws", [r for r in kept + moved if r["fresh"] == "pass"]),
        f"runs without a winner in {a.max_candidates} designs: {len(none)}  "
        + " ".join(r["run"] for r in none),
        (f"moved winners' search fitness / the best's: median {statistics.median(cost):.3f}, "
         f"range {min(cost):.3f}-{max(cost):.3f}" if cost else "no moved winners"),
    ]
    write_atomically(os.path.join(a.out, f"select-angle{a.angle:g}.txt"), "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
