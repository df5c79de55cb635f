#!/usr/bin/env bash
# Wall time of the command-line program, as the performance issue states it:
#   - `hydro run --scenario paper --controller ppf-rise-nn` on one core
#     (taskset -c 0), the whole process: scenario, gain check, the 20 s
#     closed loop at the default Ts = dt = 1e-4 s, the CSV at the default
#     decimation and metrics.json; median of 7;
#   - the same with `--plant ideal` (the paper's plant (8)) right after it,
#     in the same session: the cost of the physical plant;
#   - `hydro paper` (three controllers, CSVs, metrics, SVG figures), all
#     cores, median of 5;
#   - Monte-Carlo throughput: `hydro study --scenario paper --runs 10
#     --threads 1` (10 runs of 20 s at Ts = 1 ms, 10 RK4 steps per sample,
#     the physical plant) on one core, the user time of 5, in runs per
#     core-second.
# Usage: scripts/bench_cli.sh   (builds the release binary first)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
bin=target/release/hydro
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
median() { sort -g | awk '{a[NR]=$1} END {print a[int((NR+1)/2)]}'; }
wall() { # command... -> seconds
  local t0 t1
  t0=$(date +%s.%N); "$@" >/dev/null 2>&1; t1=$(date +%s.%N)
  echo "$t1 - $t0" | bc -l
}
"$bin" run --scenario paper --out "$out/warm" >/dev/null 2>&1 # page cache
run=$(for _ in 1 2 3 4 5 6 7; do wall taskset -c 0 "$bin" run --scenario paper --controller ppf-rise-nn --out "$out/run"; done | median)
ideal=$(for _ in 1 2 3 4 5 6 7; do wall taskset -c 0 "$bin" run --scenario paper --controller ppf-rise-nn --plant ideal --out "$out/run"; done | median)
paper=$(for _ in 1 2 3 4 5; do wall "$bin" paper --out "$out/paper"; done | median)
user() { # command... -> user seconds (bash's time keyword); a failed run stops the script
  local TIMEFORMAT=%3U rc=0
  { time "$@" >/dev/null 2>&1 || rc=$?; } 2>&1
  [ "$rc" = 0 ] || { echo "bench_cli.sh: '$*' failed (exit status $rc)" >&2; exit 1; }
}
studies=$(for _ in 1 2 3 4 5; do user taskset -c 0 "$bin" study --scenario paper --runs 10 --threads 1; done)
printf 'hydro run (paper, ppf-rise-nn, one core), median of 7: %.3f s (%.0fx real time)\n' "$run" "$(echo "20 / $run" | bc -l)"
printf 'hydro run --plant ideal (the paper plant (8), same otherwise), median of 7: %.3f s (physical / ideal %.2f)\n' "$ideal" "$(echo "$run / $ideal" | bc -l)"
printf 'hydro paper (3 controllers, CSVs, figures), median of 5: %.3f s\n' "$paper"
mc=$(median <<<"$studies")
printf 'Monte-Carlo: hydro study --scenario paper --runs 10 --threads 1 (one core), user time of 5: %s s; median %.3f s user: %.2f runs per core-second\n' \
  "$(tr '\n' ' ' <<<"$studies" | sed 's/ $//')" "$mc" "$(echo "10 / $mc" | bc -l)"
