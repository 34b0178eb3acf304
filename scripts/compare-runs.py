#!/usr/bin/env python3
"""Compare two run directories evaluation by evaluation.

Usage: scripts/compare-runs.py RUN_A RUN_B

Reads each run's evaluations.jsonl and compares the evaluations in order, every field but the
wall time (generation, index, restart, design, fitness, distance, termination reason, error), to
the bit: a float is compared by its shortest round-trip text, so two values differ here exactly
when their bits do. Prints how many lead the two runs equal and, if they part, the first
evaluation that differs and the fields it differs in. This is how the README's "the same to the
bit" claims are checked (a restart run whose rule never fired against its twin without the rule,
a run continued with a later build against one never stopped).

Exit status: 0 when both runs hold the same evaluations, 1 when they differ (in a field or in
their number), 2 when a file is missing or is not a run's evaluations.jsonl.
"""

import json
import sys
from pathlib import Path


def evaluations(run: Path) -> list:
    """The run's evaluations, in file order, each without its wall time."""
    path = run / "evaluations.jsonl"
    try:
        lines = path.read_text().splitlines()
    except OSError as e:
        print(f"compare-runs: cannot read {path}: {e.strerror}", file=sys.stderr)
        sys.exit(2)
    out = []
    for n, line in enumerate(lines, 1):
        try:
            e = json.loads(line)
        except json.JSONDecodeError as err:
            print(f"compare-runs: {path}, line {n}: not JSON ({err.msg})", file=sys.stderr)
            sys.exit(2)
        if not isinstance(e, dict) or "generation" not in e or "index" not in e:
            print(f"compare-runs: {path}, line {n}: not an evaluation (no generation/index)", file=sys.stderr)
            sys.exit(2)
        e.pop("wall_s", None)
        out.append(e)
    return out


def canonical(v) -> str:
    # Python writes a float as its shortest round-trip repr, so equal text means equal bits
    # (and -0.0 stays apart from 0.0, which == would not keep).
    return json.dumps(v, sort_keys=True)


def main(argv: list) -> int:
    if len(argv) != 3:
        print(__doc__.strip().splitlines()[2], file=sys.stderr)
        return 2
    a, b = Path(argv[1]), Path(argv[2])
    ea, eb = evaluations(a), evaluations(b)
    same = 0
    for x, y in zip(ea, eb):
        if canonical(x) != canonical(y):
            break
        same += 1
    print(f"{a}: {len(ea)} evaluations, {b}: {len(eb)}; the first {same} equal (wall time aside)")
    if same < min(len(ea), len(eb)):
        x, y = ea[same], eb[same]
        fields = sorted(k for k in set(x) | set(y) if canonical(x.get(k)) != canonical(y.get(k)))
        print(f"first difference: evaluation {same + 1} (generation {x['generation']}, index {x['index']}), in {', '.join(fields)}")
        for k in fields:
            if k != "design":
                print(f"  {k}: {canonical(x.get(k))} against {canonical(y.get(k))}")
        return 1
    if len(ea) != len(eb):
        print("the shorter run is the start of the longer one")
        return 1
    print("the same evaluations, to the bit")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
