#!/usr/bin/env bash
# Where one sample's time goes (issue 15 item 6): `perf record` of the peers'
# run (`hydro run --scenario paper --controller ppf-rise-nn --estimator
# nominal --clamp-alone --plant ideal`, outputs included) for the default
# build (hydro_core::f64math, inlined into its callers) and the `f64-libm`
# build (glibc's functions, visible as libm.so symbols), both pinned to
# core 0, and the profile's shares grouped into libm, plant, controller,
# bookkeeping and output by symbol name. Also the user time of 5
# interleaved runs of each build, and (callgrind, repeatable, and with the
# inlined math attributed to its source file) the instructions of one
# sample of the default build by part: controller update, plant RK4 step,
# the true q̈ the recording and metrics need, the rest of the sample
# (reference, Δd, metrics, limits), the output files and the start-up
# checks, and the share of the elementary functions (f64math.rs, inlined,
# and libm) in the whole.
#
# Usage: scripts/sample_breakdown.sh   (needs perf; builds both binaries)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet --bin hydro
cargo build --release --quiet --bin hydro --features f64-libm --target-dir target/features
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
args=(run --scenario paper --controller ppf-rise-nn --estimator nominal --clamp-alone --plant ideal)
declare -A bin=([f64math]=target/release/hydro [f64-libm]=target/features/release/hydro)
for b in f64math f64-libm; do
  taskset -c 0 perf record -q -F 4000 -o "$work/$b.data" "${bin[$b]}" "${args[@]}" --out "$work/out-$b" >/dev/null 2>&1
  perf report -i "$work/$b.data" --no-children --sort dso,symbol --stdio 2>/dev/null |
    grep -E '^ +[0-9]' >"$work/$b.txt"
done
python3 - "$work/f64math.txt" "$work/f64-libm.txt" <<'PY'
import re, sys
# First match wins: the order matters (f64math's functions are inlined into
# their callers, so with the default build the plant and controller rows
# include their share of the math).
cats = [
    ("libm (glibc)", r"^libm"),
    ("output: CSV, JSON, kernel I/O", r"^\[kernel|ryu|fmt|write|memmove|memcpy|io::|to_csv|BufWriter|format"),
    ("plant: kinematics, dynamics, friction, disturbances, RK4",
     r"hydraulic_arm|Actuator|Hydraulics.*kinematics|valve_flows|forward_dynamics|trig|at_rk4_times|integrate|Rk4|physics|from_fn|pressure_rates|add_scaled|holesky"),
    ("controller: network, backstepping, PPF, RISE",
     r"rbf|backstepping|ppc|rise|inverse_dynamics|acceleration::|supervisor|Prescribed|f64math|mass_matrix|coriolis|gravity"),
    ("bookkeeping: loop, reference, metrics, recording", r"run::|metrics|record|reference|Simulator|simulate|Wrapped|is_finite"),
]
for path, name in zip(sys.argv[1:], ["default (f64math)", "f64-libm (glibc)"]):
    share = {}
    for line in open(path):
        m = re.match(r"\s+([\d.]+)%\s+(\S+)\s+\[[.k]\]\s+(.*)", line)
        if not m:
            continue
        p, key = float(m.group(1)), m.group(2) + " " + m.group(3)
        cat = next((c for c, rx in cats if re.search(rx, key)), "other")
        share[cat] = share.get(cat, 0.0) + p
    print(f"{name}: " + ", ".join(f"{k} {v:.1f} %" for k, v in sorted(share.items(), key=lambda kv: -kv[1])))
PY
echo "user time (s), 5 runs each, interleaved, core 0:"
for b in f64math f64-libm; do
  printf '%-9s' "$b"
  for _ in 1 2 3 4 5; do
    /usr/bin/time -f '%U' taskset -c 0 "${bin[$b]}" "${args[@]}" --out "$work/t" 2>&1 >/dev/null | tail -1 | tr '\n' ' '
  done
  echo
done
command -v valgrind >/dev/null || { echo "valgrind not found: no instruction breakdown" >&2; exit 0; }
valgrind --tool=callgrind --callgrind-out-file="$work/cg.out" target/release/hydro "${args[@]}" --out "$work/cg" >/dev/null 2>&1
callgrind_annotate --auto=no --threshold=100 --inclusive=yes "$work/cg.out" >"$work/incl.txt" 2>/dev/null
callgrind_annotate --auto=no --threshold=100 "$work/cg.out" >"$work/excl.txt" 2>/dev/null
python3 - "$work/incl.txt" "$work/excl.txt" <<'PY'
import re, sys
samples = 200_000  # the paper scenario: 20 s at Ts = 100 µs
def rows(path):
    for line in open(path):
        m = re.match(r"\s*([\d,]+) \([ \d.]+%\)\s+(.*)", line)
        if m:
            yield int(m.group(1).replace(",", "")), m.group(2)
incl = list(rows(sys.argv[1]))
total = max(n for n, _ in incl)
def part(rx):  # a function's inclusive count: its largest line
    return max((n for n, name in incl if re.search(rx, name)), default=0)
ctrl = part(r"BacksteppingController<[^>]*>::step\b")
plant = part(r"as hydro_sim::plant::Plant>::rk4_steps?\b")
acc = part(r"HydraulicArm<A,_>::acceleration \[")
sample = part(r"run::Simulator<[^>]*>::sample \[")
out = part(r"hydro::write_outputs")
start = part(r"gains::check_scenario")
math = sum(n for n, name in rows(sys.argv[2])
           if re.match(r"\S*f64math\.rs:", name) or ":hydro_core::f64math::" in name or "libm.so" in name)
parts = [
    ("controller update", ctrl),
    ("plant RK4 step", plant),
    ("true q̈ for the recording and metrics", acc),
    ("rest of the sample: reference, Δd, metrics, limits, recording", sample - ctrl - acc),
    ("output files (CSV, JSON)", out),
    ("start-up checks (gains)", start),
]
zero = [name for name, n in parts if n <= 0]
if zero:  # a renamed or inlined function: the breakdown would hide a part in "other"
    sys.exit(f"sample_breakdown: no instructions found for {', '.join(zero)}: update the symbol patterns")
parts.append(("other (loop, setup)", total - sum(n for _, n in parts)))
print(f"instructions per sample (callgrind, default build, {samples} samples): {total / samples:,.0f}")
for name, n in parts:
    print(f"  {name:<62} {n / samples:>8,.0f}  {100 * n / total:5.1f} %")
print(f"  of all: elementary functions (f64math.rs inlined, libm)      {math / samples:>8,.0f}  {100 * math / total:5.1f} %")
PY

