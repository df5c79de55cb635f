#!/usr/bin/env bash
# Where one sample's time goes (issue 15 item 6): `perf record` of the peers'
# run (`hydro run --scenario paper --controller ppf-rise-nn --estimator
# nominal --clamp-alone --plant ideal`, outputs included) for the default
# build (hydro_core::f64math, inlined into its callers) and the `f64-libm`
# build (glibc's functions, visible as libm.so symbols), both pinned to
# core 0, and the profile's shares grouped into libm, plant, controller,
# bookkeeping and output by symbol name. Also the user time of 5
# interleaved runs of each build.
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
