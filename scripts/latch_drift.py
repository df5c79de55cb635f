#!/usr/bin/env python3
"""How far the arm drifts after the supervisor's latch, in a Monte-Carlo.

Reads a `hydro study --json` report, replays a random sample of its latched
runs with `hydro study --replay K --csv FILE` (the same scenario, seed, runs
and sampling, which must be given again: the report does not carry them)
and prints, per run and in summary, the largest |q_i - q_i(latch)| over the
rest of the run (rad), the worst joint.

Usage:
    scripts/latch_drift.py REPORT.json --scenario heavy --runs 1000 --seed 5001 \
        --ts-s 1e-3 --substeps 10 [--sample 25] [--sample-seed 1]

The README's figures: the 1 ms reports of scripts/reliability.py
(`reliability/{paper,heavy,excavator}_1ms.json`), 25 runs each.

Builds nothing: run `cargo build --release` first (target/release/hydro, or
the binary in $HYDRO_BIN).
"""

import argparse
import csv
import json
import os
import pathlib
import random
import subprocess
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parent.parent
BIN = pathlib.Path(os.environ.get("HYDRO_BIN", ROOT / "target" / "release" / "hydro"))


def drift(rows: list[dict[str, str]], t_latch: float) -> float:
    """max over joints and samples at or after t_latch of |q - q(t_latch)|."""
    joints = [c for c in rows[0] if c.startswith("q_")]
    q0 = None
    worst = 0.0
    for row in rows:
        if float(row["t"]) < t_latch:
            continue
        q = [float(row[c]) for c in joints]
        if q0 is None:
            q0 = q
        worst = max(worst, *(abs(a - b) for a, b in zip(q, q0)))
    return worst


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("report")
    ap.add_argument("--scenario", required=True)
    ap.add_argument("--runs", type=int, required=True)
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--ts-s", type=float, required=True)
    ap.add_argument("--substeps", type=int, required=True)
    ap.add_argument("--sample", type=int, default=25, help="latched runs to replay")
    ap.add_argument("--sample-seed", type=int, default=1)
    a = ap.parse_args()
    if not BIN.exists():
        sys.exit(f"{BIN} is missing: run `cargo build --release` first")
    runs = json.loads(pathlib.Path(a.report).read_text())["runs"]
    if len(runs) != a.runs:
        sys.exit(f"{a.report} has {len(runs)} runs, not --runs {a.runs}")
    latched = [r for r in runs if r["latch"] is not None]
    if not latched:
        print("no latched run")
        return 0
    random.seed(a.sample_seed)
    sample = random.sample(latched, min(a.sample, len(latched)))
    drifts = []
    with tempfile.TemporaryDirectory() as tmp:
        path = pathlib.Path(tmp) / "run.csv"
        for r in sorted(sample, key=lambda r: r["index"]):
            subprocess.run(
                [str(BIN), "study", "--scenario", a.scenario, "--runs", str(a.runs),
                 "--seed", str(a.seed), "--ts-s", str(a.ts_s), "--substeps", str(a.substeps),
                 "--replay", str(r["index"]), "--csv", str(path)],
                check=True, stdout=subprocess.DEVNULL)
            with path.open() as f:
                d = drift(list(csv.DictReader(f)), r["latch"]["step"] * a.ts_s)
            drifts.append(d)
            print(f"run {r['index']}: latched ({r['latch']['reason']}, joint {r['latch']['joint']}) "
                  f"at {r['latch']['step'] * a.ts_s:.3f} s, drift {d:.3f} rad")
    drifts.sort()
    print(f"{a.scenario}: {len(drifts)} of {len(latched)} latched runs, drift after the latch "
          f"median {drifts[len(drifts) // 2]:.3f}, max {drifts[-1]:.3f} rad")
    return 0


if __name__ == "__main__":
    sys.exit(main())
