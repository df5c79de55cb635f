#!/usr/bin/env bash
# Every figure of BENCHMARKS.md in one session, side by side on this machine,
# and BENCHMARKS.md itself: criterion benches, host instruction counts, the
# firmware report, the command-line timings and Monte-Carlo throughput, all
# peers side by side (scripts/peers.py, pinned to one core), the Python
# overhead, one sample's breakdown and the fast math's agreement with the
# library build; then scripts/render_benchmarks.py writes BENCHMARKS.md
# from those outputs and criterion's estimates. Outputs go to $1 (default:
# bench-out/), one text file per step. Run it on an otherwise idle machine.
#
# Needs: the venv of .ci/run (.venv, with numpy, scipy, numba, control and
# the bindings installed by ./test.sh or `pip install ./crates/hydro-py`),
# valgrind, perf, qemu-system-arm and the thumbv7em-none-eabihf target.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-bench-out}
mkdir -p "$out"
py=.venv/bin/python
step() { echo "== $1"; }
load() { cut -d' ' -f1-3 /proc/loadavg; }
# Every prerequisite before the first measurement (the criterion step alone
# takes a quarter of an hour).
missing=()
for tool in valgrind perf qemu-system-arm taskset bc; do
  command -v "$tool" >/dev/null || missing+=("$tool")
done
rustup target list --installed | grep -qx thumbv7em-none-eabihf || missing+=("rustup target thumbv7em-none-eabihf")
rustup component list --installed | grep -q '^llvm-tools' || missing+=("rustup component llvm-tools")
"$py" -c 'import numpy, scipy, numba, control, hydro' 2>/dev/null ||
  missing+=("$py with numpy, scipy, numba, control and the bindings (./.ci/run, or pip install ./crates/hydro-py)")
if [ ${#missing[@]} -gt 0 ]; then
  printf 'bench_all.sh: missing: %s\n' "${missing[@]}" >&2
  exit 1
fi
load_start=$(load)
start_epoch=$(date +%s)
cargo build --release --quiet --bin hydro
# Only this session's estimates: criterion keeps every earlier run's.
rm -rf target/criterion
# Built first, then run pinned to core 0 like the whole-run timings.
cargo bench --no-run --quiet 2>/dev/null
step "cargo bench (core 0)";   taskset -c 0 cargo bench 2>&1 | grep -E '^[a-z_0-9]+/|time:' | tee "$out/criterion.txt"
step "host instructions";      scripts/instructions.sh | tee "$out/instructions.txt"
step "firmware";               scripts/embedded_report.sh | tee "$out/embedded.txt"
step "command line";           scripts/bench_cli.sh | tee "$out/cli.txt"
step "Python overhead";        "$py" scripts/bench_python.py | tee "$out/python.txt"
# Pinned to one core: the two cores of the measuring machine differ by 1.6×.
step "peers (one core)";       taskset -c 0 "$py" scripts/peers.py --numpy-duration 2 --ivp-methods RK45,DOP853 \
                                 --ivp-duration 1 --control-duration 0.1 --json "$out/peers.json" | tee "$out/peers.txt"
step "one sample's breakdown"; scripts/sample_breakdown.sh | tee "$out/breakdown.txt"
step "fast math agreement";    scripts/fast_math_agreement.sh 2>&1 | tee "$out/fast_math.txt"
dirty=false
[ -z "$(git status --porcelain -- . ':!BENCHMARKS.md')" ] || dirty=true
printf '{"date": "%s", "commit": "%s", "dirty": %s, "rustc": "%s", "load_start": "%s", "load_end": "%s", "start_epoch": %s}\n' \
  "$(date -u +%Y-%m-%d)" "$(git rev-parse --short HEAD)" "$dirty" "$(rustc --version)" "$load_start" "$(load)" \
  "$start_epoch" >"$out/meta.json"
step "BENCHMARKS.md";          "$py" scripts/render_benchmarks.py "$out"
