#!/usr/bin/env python3
"""The acceleration estimators inside alpha2_dot, side by side (SPEC.md 2.6).

For every shipped scenario and every estimator (the oracle included, as the
reference a realizable estimator should come close to), runs PPF-RISE-NN
with `hydro run` at the scenario's own sampling and the Monte-Carlo of
`hydro study` (T_s = 1 ms, +-40 % plant mismatch, sensor noise), and prints
one Markdown table per scenario: late RMS e, max envelope use, RMS z3, RMS
of the alpha2_dot error, the Delta_hat ratio of claim 4 (per joint), and the
Monte-Carlo's kept share.

Usage:
    scripts/estimators.py [--runs 200] [--seed 1] [--bandwidths 100,300,1000]
                          [--scenarios paper,heavy,excavator] [--json FILE]

Builds nothing: run `cargo build --release` first (target/release/hydro, or
the binary in $HYDRO_BIN).
"""

import argparse
import json
import os
import pathlib
import re
import subprocess
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parent.parent
BIN = pathlib.Path(os.environ.get("HYDRO_BIN", ROOT / "target" / "release" / "hydro"))
FILES = {
    "paper": "paper_2dof.toml",
    "heavy": "heavy_2dof.toml",
    "excavator": "excavator_3dof.toml",
}


def with_estimator(text: str, kind: str, bandwidth: float | None, joints: int) -> str:
    """The scenario text with its `acceleration` replaced: the shipped files'
    `[acceleration.observer]` table dropped and the estimator given as a
    top-level key (`"oracle"` is the core's `measured` estimator)."""
    kept, inside = [], False
    for line in text.splitlines():
        if re.match(r"\s*\[", line):  # a table header ends the one before it
            inside = line.strip() == "[acceleration.observer]"
        if not inside:
            kept.append(line)
    name = "measured" if kind == "oracle" else kind
    if bandwidth is not None:
        value = f"{{ {name} = {{ bandwidth_rad_s = [{', '.join([repr(float(bandwidth))] * joints)}] }} }}"
    else:
        value = f'"{name}"'
    return f"acceleration = {value}\n" + "\n".join(kept).rstrip() + "\n"


def run(args: list[str]) -> None:
    subprocess.run([str(BIN), *args], check=True, capture_output=True, text=True)


def measure(path: pathlib.Path, tmp: pathlib.Path, runs: int, seed: int) -> dict:
    out = tmp / "run"
    run(["run", "--scenario", str(path), "--out", str(out)])
    joints = json.loads((out / "metrics.json").read_text())["controllers"]["ppf-rise-nn"]["joints"]
    row = {
        "late_rms_e": [j["rms_e_late"] for j in joints],
        "max_use": [j["max_envelope_use"] for j in joints],
        "z3_rms": [j["z3_rms"] for j in joints],
        "alpha2_dot_err_rms": [j["alpha2_dot_err_rms"] for j in joints],
        "alpha2_dot_rms": [j["alpha2_dot_rms"] for j in joints],
        "nn_ratio": [j["nn_rms_err"] / j["delta_rms"] for j in joints],
    }
    if runs > 0:
        report = tmp / "mc.json"
        run(["study", "--scenario", str(path), "--runs", str(runs), "--seed", str(seed),
             "--json", str(report)])
        mc = json.loads(report.read_text())
        row["mc_kept_share"] = mc["kept_share"]
        row["mc_median_max_use"] = [j["median_max_use"] for j in mc["joints"]]
        row["mc_worst_late_max_abs_e"] = [j["worst_late_max_abs_e"] for j in mc["joints"]]
    return row


def fmt(v: list[float], spec: str) -> str:
    return " / ".join(format(x, spec) for x in v)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=200, help="Monte-Carlo runs per cell (0: none)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--bandwidths", default="300", help="observer bandwidths (rad/s), comma-separated")
    ap.add_argument("--scenarios", default="paper,heavy,excavator")
    ap.add_argument("--json", help="also write every number to this file")
    a = ap.parse_args()
    if not BIN.exists():
        sys.exit(f"{BIN} is missing: run `cargo build --release` first")
    kinds = [("nominal", None), ("desired", None), ("nominal-network", None)]
    kinds += [("observer", float(b)) for b in a.bandwidths.split(",")]
    kinds += [("oracle", None)]
    results = {}
    with tempfile.TemporaryDirectory() as tmpdir:
        tmp = pathlib.Path(tmpdir)
        for name in a.scenarios.split(","):
            text = (ROOT / "scenarios" / FILES[name]).read_text()
            joints = len(re.search(r"link_length_m\s*=\s*\[([^\]]*)\]", text).group(1).split(","))
            print(f"\n### {name} (scenario sampling; Monte-Carlo: {a.runs} runs, seed {a.seed}, "
                  "T_s = 1 ms, ±40 %)\n")
            print("| estimator | late RMS e [rad] | max use | RMS z3 | RMS α̇2 error | "
                  "RMS dα2/dt | Δ̂d ratio | MC kept | MC median use |")
            print("|---|---|---|---|---|---|---|---|---|")
            for kind, bw in kinds:
                label = kind if bw is None else f"{kind} ℓ = {bw:g}"
                path = tmp / "scenario.toml"
                path.write_text(with_estimator(text, kind, bw, joints))
                r = measure(path, tmp, a.runs, a.seed)
                results[f"{name}/{label}"] = r
                mc = (f"{100 * r['mc_kept_share']:.1f} % | {fmt(r['mc_median_max_use'], '.2f')}"
                      if a.runs > 0 else "– | –")
                print(f"| {label} | {fmt(r['late_rms_e'], '.3e')} | {fmt(r['max_use'], '.3f')} | "
                      f"{fmt(r['z3_rms'], '.3g')} | {fmt(r['alpha2_dot_err_rms'], '.3g')} | "
                      f"{fmt(r['alpha2_dot_rms'], '.3g')} | {fmt(r['nn_ratio'], '.3f')} | {mc} |",
                      flush=True)
    if a.json:
        pathlib.Path(a.json).write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
