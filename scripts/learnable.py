#!/usr/bin/env python3
"""How much of the true lumped uncertainty Δd (28) of each joint is a
function of that joint's network input χ_i = [1, q_id, q̇_id, q̈_id].

Along a sinusoidal trajectory χ_i(t) traces a closed curve once per period
2π/ω_i, so the functions of χ_i are the signals of that period. This runs
the paper scenario for 1000 s (`hydro run`, Δd is computed on the desired
trajectory, so the controller does not matter), takes each joint's Δd
from the CSV, and splits its variance into the component at the
trajectory's period (the phase average over all periods) and the rest.

Usage: scripts/learnable.py [--duration 1000]   (needs target/release/hydro and NumPy)
"""

import argparse
import pathlib
import re
import subprocess
import sys
import tempfile
import tomllib

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=1000.0)
    a = ap.parse_args()
    text = (ROOT / "scenarios" / "paper_2dof.toml").read_text()
    text = re.sub(r"(?m)^duration_s = .*$", f"duration_s = {a.duration}", text)
    text = re.sub(r"(?m)^record_every = .*$", "record_every = 100", text)
    omega = tomllib.loads(text)["trajectory"]["omega_rad_s"]
    with tempfile.TemporaryDirectory() as tmp:
        path = pathlib.Path(tmp) / "scenario.toml"
        path.write_text(text)
        subprocess.run([str(ROOT / "target/release/hydro"), "run", "--scenario", str(path),
                        "--controller", "rise", "--out", tmp], check=True, capture_output=True)
        d = np.genfromtxt(pathlib.Path(tmp) / "rise.csv", delimiter=",", names=True)
    t = d["t"]
    for j, w in enumerate(omega, start=1):
        x = d[f"delta_{j}"]
        period = 2 * np.pi / w
        bins = 400
        phase = ((t % period) / period * bins).astype(int)
        mean = np.bincount(phase, weights=x, minlength=bins) / np.bincount(phase, minlength=bins)
        var = np.mean((x - x.mean()) ** 2)
        periodic = np.mean((mean[phase] - x.mean()) ** 2) / var
        print(f"joint {j}: trajectory period {period:.3f} s; share of Δd's variance that is a "
              f"function of χ{j}: {100 * periodic:.1f} %, not: {100 * (1 - periodic):.1f} %")
    return 0


if __name__ == "__main__":
    sys.exit(main())
