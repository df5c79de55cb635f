#!/usr/bin/env python3
"""The README's Monte-Carlo reliability table (issue 11), from `hydro study`.

Runs `hydro study --compare-clamp` on every shipped scenario at T_s = 1 ms
(plant RK4 at 0.1 ms) and 0.1 ms (one RK4 step per sample), +-40 % plant
mismatch, the study's sensor noise, and prints one Markdown row per study:
share of runs that kept the envelope, runaways (late |e| > 0.2 rad or a
joint out of its range while not latched), share latched (by criterion),
the per-run comparison with the clamp alone (runs not latched whose late
max|e| exceeds the clamp's by more than 10 %, and by how much at most), the
clamp's own runaways, the latched runs where the clamp alone ended inside the
envelope (and kept it throughout),
and the late max|e| of the runs not latched (median / 99th percentile /
worst). A second table gives the physical limits per study (issue 12): runs
that reached one on some joint (at the cavitation floor / at relief / on an
end stop / outside the joint range), and the extreme chamber pressures over
every run. `--plant ideal` runs the paper's plant (8) instead of the
scenarios' physical one (the limits are then detected, not enforced).

Usage:
    scripts/reliability.py [--runs 1000] [--seed 5001] [--out DIR] [--plant ideal] [--only 1ms]
    scripts/reliability.py --from DIR      # tabulate existing JSON reports

Builds nothing: run `cargo build --release` first (target/release/hydro, or
the binary in $HYDRO_BIN).
"""

import argparse
import json
import os
import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
BIN = pathlib.Path(os.environ.get("HYDRO_BIN", ROOT / "target" / "release" / "hydro"))
SCENARIOS = ["paper", "heavy", "excavator"]
SAMPLING = {"1ms": ["--ts-s", "1e-3", "--substeps", "10"], "01ms": ["--ts-s", "1e-4", "--substeps", "1"]}
LABEL = {"1ms": "1 ms", "01ms": "0.1 ms"}


def percentile(v: list[float], q: float) -> float:
    v = sorted(v)
    return v[min(len(v) - 1, round((len(v) - 1) * q))] if v else float("nan")


def row(name: str, ts: str, report: dict) -> str:
    runs = report["runs"]
    n = len(runs)
    free = [r for r in runs if r["latch"] is None]
    late = [r["late_max_abs_e"] for r in free]
    cc = report["clamp_comparison"]
    worse = [r["late_max_abs_e"] - r["clamp"]["late_max_abs_e"] for r in free
             if r["clamp"] is not None and r["late_max_abs_e"] > 1.1 * r["clamp"]["late_max_abs_e"]]
    by = ", ".join(f"{k} {v}" for k, v in sorted(report["latched_by"].items(), key=lambda kv: -kv[1]))
    return (
        f"| {name} | {LABEL[ts]} | {n} | {100 * report['kept_share']:.1f} % | {report['runaways']} | "
        f"{100 * report['latched_share']:.1f} % ({by}) | "
        f"{cc['worse_than_clamp']} of {cc['compared']} ({100 * cc['worse_share']:.2f} %; "
        f"by at most {1e3 * max(worse, default=0.0):.1f} mrad) | "
        f"{cc['clamp_runaways']} | {cc['latched_where_clamp_ended_inside']} ({cc['latched_where_clamp_kept']}) | "
        f"{percentile(late, 0.5):.2e} / {percentile(late, 0.99):.2e} / {max(late, default=float('nan')):.2e} |"
    )


def limits_row(name: str, ts: str, report: dict) -> str:
    runs = report["runs"]
    at = lambda key: sum(1 for r in runs if any(j[key] > 0 for j in r["metrics"]))
    p_min = min(j["p_min_pa"] for r in runs for j in r["metrics"])
    p_max = max(j["p_max_pa"] for r in runs for j in r["metrics"])
    pen = max(j["max_penetration"] for r in runs for j in r["metrics"])
    return (
        f"| {name} | {LABEL[ts]} | {report['at_limits']} of {len(runs)} | {at('cavitation_s')} / {at('relief_s')} / "
        f"{at('end_stop_s')} / {at('outside_range_s')} | {p_min / 1e6:.3f} / {p_max / 1e6:.2f} | {pen:.2e} | "
        f"{100 * report['kept_within_limits_share']:.1f} % |"
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=5001)
    ap.add_argument("--out", default="reliability", help="where the JSON reports go")
    ap.add_argument("--from", dest="source", help="tabulate the reports already in this directory")
    ap.add_argument("--plant", choices=["physical", "ideal"], default="physical")
    ap.add_argument("--only", choices=list(SAMPLING), help="run one sampling only")
    a = ap.parse_args()
    out = pathlib.Path(a.source or a.out)
    if a.source is None:
        if not BIN.exists():
            sys.exit(f"{BIN} is missing: run `cargo build --release` first")
        out.mkdir(parents=True, exist_ok=True)
        for ts, flags in SAMPLING.items():
            if a.only and ts != a.only:
                continue
            for name in SCENARIOS:
                path = out / f"{name}_{ts}.json"
                subprocess.run([str(BIN), "study", "--scenario", name, "--runs", str(a.runs),
                                "--seed", str(a.seed), "--compare-clamp", "--plant", a.plant, *flags,
                                "--json", str(path)],
                               check=True, stdout=subprocess.DEVNULL)
    reports = [(name, ts, json.loads(path.read_text()))
               for ts in SAMPLING for name in SCENARIOS
               if (path := out / f"{name}_{ts}.json").exists()]
    print("| scenario | T_s | runs | kept | runaways | latched (by criterion) | worse than the clamp by > 10 % | clamp runaways | latched where the clamp ended inside (kept it throughout) | late max\\|e\\| not latched: p50 / p99 / max [rad] |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in reports:
        print(row(*r))
    print()
    print("| scenario | T_s | runs at a physical limit | cavitation floor / relief / end stop / outside the range | chamber pressure min / max [MPa] | deepest penetration | kept the envelope within the limits |")
    print("|---|---|---|---|---|---|---|")
    for r in reports:
        print(limits_row(*r))
    return 0


if __name__ == "__main__":
    sys.exit(main())
