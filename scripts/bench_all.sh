#!/usr/bin/env bash
# Every figure of BENCHMARKS.md in one session, side by side on this machine:
# criterion benches, host instruction counts, the firmware report, the
# command-line timings, the NumPy and SciPy peers, the Python overhead, all
# peers side by side (scripts/peers.py) and one sample's breakdown.
# Outputs go to $1 (default: bench-out/), one text file per step.
#
# Needs: the venv of .ci/run (.venv, with the bindings installed by
# ./test.sh or `pip install ./crates/hydro-py`), valgrind, qemu-system-arm,
# and for the SciPy peer a Python with scipy (SCIPY_PY, default python3;
# the step is skipped if scipy is missing).
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-bench-out}
mkdir -p "$out"
py=.venv/bin/python
scipy_py=${SCIPY_PY:-python3}
step() { echo "== $1"; }
step "cargo bench";            cargo bench 2>&1 | grep -E '^[a-z_0-9]+/|time:' | tee "$out/criterion.txt"
step "host instructions";      scripts/instructions.sh | tee "$out/instructions.txt"
step "firmware";               scripts/embedded_report.sh | tee "$out/embedded.txt"
step "command line";           scripts/bench_cli.sh | tee "$out/cli.txt"
step "NumPy peer";             "$py" scripts/numpy_peer.py 2>/dev/null | tee "$out/numpy_peer.txt"
if "$scipy_py" -c 'import scipy' 2>/dev/null; then
  step "SciPy peer";           "$scipy_py" scripts/scipy_peer.py 2>/dev/null | tee "$out/scipy_peer.txt"
else
  echo "(no scipy in $scipy_py: SciPy peer skipped)"
fi
step "Python overhead";        "$py" scripts/bench_python.py | tee "$out/python.txt"
# Pinned to one core: the two cores of the measuring machine differ by 1.6×.
step "peers (one core)";       taskset -c 0 "$py" scripts/peers.py --numpy-duration 2 --ivp-methods RK45,DOP853 --ivp-duration 1 --control-duration 0.1 | tee "$out/peers.txt"
step "one sample's breakdown"; scripts/sample_breakdown.sh | tee "$out/breakdown.txt"
