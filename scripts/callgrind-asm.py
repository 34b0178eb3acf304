#!/usr/bin/env python3
"""Per-instruction costs of one function from a callgrind profile, printed against its disassembly.

callgrind_annotate annotates source lines only, and with the hot loops inlined (nalgebra, the
lane helpers, core::arch) a source line says little; this joins the self cost of every
instruction address of the named function with `objdump -d` of the same binary.

Usage:
    valgrind --tool=callgrind --dump-instr=yes --callgrind-out-file=cg.out \\
        --toggle-collect='*Simulation*step*' target/release/examples/profile_step 3 30
    scripts/callgrind-asm.py cg.out gather_chunk_avx2 target/release/examples/profile_step \\
        [PARTICLE_STEPS]

FUNC is a substring of the (mangled or demangled) function name as callgrind records it; all
functions matching it are joined (e.g. both dimensions' copies, if both ran). With
PARTICLE_STEPS (513000 for `profile_step 3 30`) the costs are printed per particle-step and the
listing keeps only the instructions run at least 0.9 times per particle-step: the per-particle
loop.
"""
import collections
import re
import subprocess
import sys


def self_costs(path, func):
    """Self Ir per instruction address of the functions whose name contains `func`."""
    cost = collections.Counter()
    names = {}
    current = None
    addr = 0
    line = 0
    skip_next = False

    def value(tok, prev):
        if tok == "*":
            return prev
        if tok[0] == "+":
            return prev + int(tok[1:], 0)
        if tok[0] == "-":
            return prev - int(tok[1:], 0)
        return int(tok, 0)

    with open(path) as f:
        for raw in f:
            raw = raw.rstrip("\n")
            if not raw:
                continue
            m = re.match(r"^(c?fn)=\((\d+)\)(?: (.*))?$", raw)
            if m:
                kind, ident, name = m.groups()
                if name:
                    names[ident] = name
                if kind == "fn":
                    current = names.get(ident)
                continue
            if raw.startswith("calls="):
                # The next cost line is the call's inclusive cost, not this function's own.
                skip_next = True
                continue
            if raw[0].isdigit() or raw[0] in "+-*":
                toks = raw.split()
                addr = value(toks[0], addr)
                if len(toks) > 1:
                    line = value(toks[1], line)
                if skip_next:
                    skip_next = False
                    continue
                if current and func in current and len(toks) > 2:
                    cost[addr] += int(toks[2])
    return cost


def main():
    if len(sys.argv) < 4:
        sys.exit(__doc__)
    path, func, binary = sys.argv[1:4]
    per = float(sys.argv[4]) if len(sys.argv) > 4 else None
    cost = self_costs(path, func)
    if not cost:
        sys.exit(f"no instruction of a function matching {func!r} in {path}")
    total = sum(cost.values())
    lo, hi = min(cost), max(cost)
    dis = subprocess.run(
        ["objdump", "-d", "--no-show-raw-insn", "-M", "intel",
         f"--start-address={lo:#x}", f"--stop-address={hi + 16:#x}", binary],
        capture_output=True, text=True, check=True).stdout
    shown = 0
    for l in dis.splitlines():
        m = re.match(r"^\s*([0-9a-f]+):\s*(.*)$", l)
        if not m:
            continue
        a = int(m.group(1), 16)
        c = cost.get(a, 0)
        if per:
            if c < 0.9 * per:
                continue
            print(f"{c / per:6.2f}  {a:x}  {m.group(2)}")
        else:
            print(f"{c:>12}  {a:x}  {m.group(2)}")
        shown += 1
    scale = f", {total / per:.1f} per particle-step" if per else ""
    print(f"# {total} instructions in functions matching {func!r}{scale}; {shown} listed")


if __name__ == "__main__":
    main()
