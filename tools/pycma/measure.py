#!/usr/bin/env python3
"""Measure pycma's evaluation counts for the magevo-evolve comparison.

Setup (identical to crates/evolve/tests/pycma_comparison.rs):
n = 10, x0 = (3, ..., 3), sigma0 = 1, pycma defaults otherwise, stop when f < 1e-8
(pycma option ftarget=1e-8; tolerance-based stops left at their defaults).
A run that stops without reaching the target counts as a failure.

Usage: python3 tools/pycma/measure.py [--seeds 21] [--dim 10]
Prints a JSON object per function: median, failures, all evaluation counts.
"""
import argparse
import json
import statistics
import warnings

import cma

warnings.filterwarnings("ignore")

FUNCS = {
    "sphere": cma.ff.sphere,
    "elli": cma.ff.elli,
    "rosen": cma.ff.rosen,
}


def run(f, n, seed):
    es = cma.CMAEvolutionStrategy(
        n * [3.0], 1.0, {"ftarget": 1e-8, "seed": seed, "verbose": -9}
    )
    while not es.stop():
        X = es.ask()
        es.tell(X, [f(x) for x in X])
    ok = es.best.f < 1e-8
    return es.countevals, ok


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=21)
    ap.add_argument("--dim", type=int, default=10)
    args = ap.parse_args()
    print(json.dumps({"pycma": cma.__version__, "dim": args.dim, "seeds": args.seeds}))
    for name, f in FUNCS.items():
        evals, fails = [], 0
        for seed in range(1, args.seeds + 1):
            e, ok = run(f, args.dim, seed)
            if ok:
                evals.append(e)
            else:
                fails += 1
        print(json.dumps({
            "function": name,
            "median_evals": statistics.median(evals) if evals else None,
            "failures": fails,
            "evals": evals,
        }))


if __name__ == "__main__":
    main()
