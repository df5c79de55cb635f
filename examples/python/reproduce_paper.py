#!/usr/bin/env python3
"""Reproduces Section V of Deng et al. (IEEE TSMC 2022) from Python.

Runs PPF-RISE-NN, RISE-NN and RISE on the paper scenario in parallel
(``hydro.simulate`` releases the GIL, so plain threads do), prints the metrics table (the numbers of the
``metrics.json`` that ``hydro paper`` writes) and writes the paper's figures
(Figs. 3-9) with matplotlib into a directory.

Usage:
    pip install "./crates/hydro-py[plot]"
    python examples/python/reproduce_paper.py [OUT_DIR] [--scenario paper|heavy|FILE]
        [--duration SECONDS] [--format png|svg|pdf]

OUT_DIR defaults to ``out/python``.
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import hydro


def load(name: str) -> hydro.Scenario:
    if name == "paper":
        return hydro.Scenario.paper()
    if name == "heavy":
        return hydro.Scenario.heavy()
    return hydro.Scenario.from_toml(name)


def print_table(results: list[hydro.SimulationResult]) -> None:
    head = ("controller", "joint", "max|e|", "late max|e|", "late RMS e", "env. use", "first out", "max|u|", "sat. s")
    print("{:<12} {:>5} {:>11} {:>11} {:>11} {:>9} {:>10} {:>8} {:>8}".format(*head))
    for r in results:
        for j, m in enumerate(r.metrics["joints"]):
            first = "kept" if m["first_violation_s"] is None else f"{m['first_violation_s']:.3f} s"
            print(
                f"{r.controller:<12} {j + 1:>5} {m['max_abs_e']:>11.4e} {m['max_abs_e_late']:>11.4e} "
                f"{m['rms_e_late']:>11.4e} {m['max_envelope_use']:>9.3f} {first:>10} "
                f"{m['max_abs_u']:>8.3f} {m['saturated_s']:>8.4f}"
            )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", nargs="?", default="out/python", help="output directory (default: out/python)")
    parser.add_argument("--scenario", default="paper", help="paper, heavy or a TOML file")
    parser.add_argument("--duration", type=float, default=None, help="override sim.duration_s (s)")
    parser.add_argument("--format", default="png", help="figure format (png, svg, pdf)")
    args = parser.parse_args(argv)

    try:
        import matplotlib

        matplotlib.use("Agg")
    except ImportError:
        print("reproduce_paper.py needs matplotlib: pip install 'hydro-rise[plot]'", file=sys.stderr)
        return 2
    from hydro.plot import paper_figures

    scenario = load(args.scenario)
    if args.duration is not None:
        scenario.sim.duration_s = args.duration
    # hydro.simulate releases the GIL, so Python threads run the three
    # controllers in parallel (as `hydro paper` does).
    with ThreadPoolExecutor(max_workers=len(hydro.CONTROLLERS)) as pool:
        results = list(pool.map(lambda c: hydro.simulate(scenario, c), hydro.CONTROLLERS))
    print_table(results)

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    doc = {"scenario": scenario.name, "controllers": {r.controller: r.metrics for r in results}}
    (out / "metrics.json").write_text(json.dumps(doc, indent=2))
    figs = paper_figures({r.controller: r for r in results}, out_dir=out, fmt=args.format, titles=True)
    print(f"wrote {len(figs)} figures and metrics.json to {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
