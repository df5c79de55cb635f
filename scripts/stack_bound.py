#!/usr/bin/env python3
"""Worst-case stack of a function from the call graph of a Thumb-2 ELF.

Reads `llvm-objdump -d --demangle` output, takes each function's frame
from every stack adjustment in it (`push`/`stmdb sp!` registers, `vpush`
registers, `sub sp, #imm`, all summed: an upper bound) and adds the
deepest callee over every `bl` and every branch to another function's
start (a tail call, counted as a call), recursively. Refuses (exit 1) when the graph has an indirect call
(`blx rN`), a recursion, or a stack adjustment it cannot read (`sub sp,
rN`): then the bound would not be sound.

Usage: llvm-objdump -d --no-show-raw-insn --demangle ELF | stack_bound.py ROOT
(ROOT: a prefix of the demangled function name, e.g. hydro_embedded::control_step)
"""
from __future__ import annotations

import re
import sys

FUNC = re.compile(r"^([0-9a-f]+) <(.+)>:$")
INSN = re.compile(r"^\s*[0-9a-f]+:\s+(\S+)\s*(.*)$")
CALL = re.compile(r"<([^>+]+)>")


def regs(text: str) -> list[str]:
    m = re.search(r"\{([^}]*)\}", text)
    if not m:
        return []
    out = []
    for part in m.group(1).split(","):
        part = part.strip()
        r = re.fullmatch(r"([rsd])(\d+)-[rsd](\d+)", part)
        if r:
            out += [f"{r.group(1)}{k}" for k in range(int(r.group(2)), int(r.group(3)) + 1)]
        elif part:
            out.append(part)
    return out


def parse(lines: list[str]) -> dict[str, tuple[int, set[str], list[str]]]:
    funcs: dict[str, tuple[int, set[str], list[str]]] = {}
    name = None
    frame, calls, problems = 0, set(), []
    for line in lines:
        m = FUNC.match(line.strip())
        if m:
            if name:
                funcs[name] = (frame, calls, problems)
            name, frame, calls, problems = m.group(2), 0, set(), []
            continue
        m = INSN.match(line)
        if not (m and name):
            continue
        op, args = m.group(1), m.group(2)
        base = op.split(".")[0]
        if base == "push" or (base == "stmdb" and args.startswith("sp!")):
            frame += 4 * len(regs(args))
        elif base == "vpush":
            frame += sum(8 if r.startswith("d") else 4 for r in regs(args))
        elif base in ("sub", "subw") and re.match(r"sp,\s*(sp,\s*)?#", args):
            frame += int(re.search(r"#(0x[0-9a-f]+|\d+)", args).group(1), 0)
        elif base in ("sub", "subw") and args.startswith("sp,"):
            problems.append(f"{op} {args}")
        elif base == "bl" or (base.startswith("b") and base[1:] in ("", "eq", "ne", "cs", "cc", "mi", "pl", "hi", "ls", "ge", "lt", "gt", "le")):
            # bl, and a branch to the start of another function (a tail
            # call), counted as a call: an upper bound either way.
            c = CALL.search(args)
            if c and c.group(1) != name:
                calls.add(c.group(1))
        elif base == "blx":
            problems.append(f"indirect call {op} {args}")
    if name:
        funcs[name] = (frame, calls, problems)
    return funcs


def main() -> int:
    root_prefix = sys.argv[1]
    funcs = parse(sys.stdin.read().splitlines())
    roots = [f for f in funcs if f.startswith(root_prefix)]
    if len(roots) != 1:
        print(f"need exactly one function named {root_prefix}*, found {roots}", file=sys.stderr)
        return 1
    memo: dict[str, tuple[int, list[str]]] = {}

    def depth(f: str, path: tuple[str, ...]) -> tuple[int, list[str]]:
        if f in path:
            raise SystemExit(f"recursion through {f}: no static bound")
        if f in memo:
            return memo[f]
        frame, calls, problems = funcs.get(f, (None, set(), []))
        if frame is None:
            raise SystemExit(f"callee {f} not found in the disassembly")
        if problems:
            raise SystemExit(f"{f}: {problems[0]}: no static bound")
        best, chain = 0, []
        for c in calls:
            d, ch = depth(c, path + (f,))
            if d > best:
                best, chain = d, ch
        memo[f] = (frame + best, [f"{f} ({frame} B)"] + chain)
        return memo[f]

    total, chain = depth(roots[0], ())
    print(f"worst-case stack of {roots[0]}: {total} bytes")
    for c in chain:
        print(f"  {c}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
