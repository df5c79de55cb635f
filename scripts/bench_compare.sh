#!/usr/bin/env bash
# Two builds side by side on this machine, interleaved so that both see the
# same load: the criterion benches (each bench executable run alternately
# for the base and the head, ROUNDS times; per benchmark the median of the
# rounds' point estimates) and `hydro run --scenario paper` on one core
# (alternately, 7 times each; median). Prints head/base per benchmark.
# Usage: scripts/bench_compare.sh BASE [BENCH_FILTER]
#   BASE: a commit (built in a worktree under $HYDRO_BENCH_DIR, default
#   /tmp/hydro-bench-base); the head is the working tree.
#   ROUNDS (default 3), MEASURE (criterion --measurement-time, default 3 s).
set -euo pipefail
cd "$(dirname "$0")/.."
base=${1:?usage: scripts/bench_compare.sh BASE [BENCH_FILTER]}
filter=${2:-}
rounds=${ROUNDS:-3}
measure=${MEASURE:-3}
dir=${HYDRO_BENCH_DIR:-/tmp/hydro-bench-base}
head=$PWD

if [ ! -d "$dir" ]; then
  git worktree add --detach "$dir" "$base" >/dev/null
else
  git -C "$dir" checkout --quiet --detach "$base"
fi

# The bench executables of a tree, one per line as "name path".
benches() {
  (cd "$1" && cargo bench --no-run --message-format=json 2>/dev/null) |
    python3 -c '
import json, sys
for line in sys.stdin:
    m = json.loads(line)
    if m.get("reason") == "compiler-artifact" and "bench" in m["target"]["kind"] and m.get("executable"):
        print(m["target"]["name"], m["executable"])'
}
(cd "$dir" && cargo build --release --quiet --bin hydro)
(cd "$head" && cargo build --release --quiet --bin hydro)
declare -A bexe hexe
while read -r n p; do bexe[$n]=$p; done < <(benches "$dir")
while read -r n p; do hexe[$n]=$p; done < <(benches "$head")

out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
for n in "${!hexe[@]}"; do
  [ -n "${bexe[$n]:-}" ] || { echo "(bench $n is new: no base)"; continue; }
  for r in $(seq "$rounds"); do
    for side in base head; do
      if [ $side = base ]; then exe=${bexe[$n]}; cwd=$dir; else exe=${hexe[$n]}; cwd=$head; fi
      (cd "$cwd" && "$exe" --bench --warm-up-time 1 --measurement-time "$measure" $filter 2>/dev/null) |
        python3 -c '
import re, sys
name = None
units = {"ps": 1e-3, "ns": 1.0, "µs": 1e3, "us": 1e3, "ms": 1e6, "s": 1e9}
for line in sys.stdin:
    m = re.match(r"^(\S+)\s+time:\s+\[\S+ \S+ (\S+) (\S+)", line)
    if m:
        print(m.group(1), float(m.group(2)) * units[m.group(3)])
        continue
    m = re.match(r"^(\S+/\S+)\s*$", line)
    if m:
        name = m.group(1)
        continue
    m = re.match(r"^\s+time:\s+\[\S+ \S+ (\S+) (\S+)", line)
    if m and name:
        print(name, float(m.group(1)) * units[m.group(2)])' >>"$out/$side.txt"
    done
  done
done

median() { sort -g | awk '{a[NR]=$1} END {print a[int((NR+1)/2)]}'; }
wall() {
  local t0 t1
  t0=$(date +%s.%N); "$@" >/dev/null 2>&1; t1=$(date +%s.%N)
  echo "$t1 - $t0" | bc -l
}
"$dir/target/release/hydro" run --scenario paper --out "$out/warm" >/dev/null 2>&1
for _ in 1 2 3 4 5 6 7; do
  echo "cli/run_paper $(wall taskset -c 0 "$dir/target/release/hydro" run --scenario paper --out "$out/rb")" >>"$out/base.txt"
  echo "cli/run_paper $(wall taskset -c 0 "$head/target/release/hydro" run --scenario paper --out "$out/rh")" >>"$out/head.txt"
done

echo "CPU: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2- | sed 's/^ //'), $(nproc) cores"
echo "base $(git -C "$dir" rev-parse --short HEAD), head $(git rev-parse --short HEAD)$(git diff --quiet || echo ' + working tree'); $rounds rounds (cli: 7), medians"
python3 - "$out/base.txt" "$out/head.txt" <<'EOF'
import statistics, sys
def load(p):
    d = {}
    for line in open(p):
        k, v = line.split()
        d.setdefault(k, []).append(float(v))
    return {k: statistics.median(v) for k, v in d.items()}
b, h = load(sys.argv[1]), load(sys.argv[2])
print(f"{'benchmark':58} {'base':>12} {'head':>12} {'head/base':>9}")
worst = 0.0
for k in sorted(h):
    if k in b:
        unit = "s" if k.startswith("cli/") else "ns"
        r = h[k] / b[k]
        worst = max(worst, r)
        print(f"{k:58} {b[k]:10.4g}{unit:>2} {h[k]:10.4g}{unit:>2} {r:9.3f}")
print(f"worst head/base: {worst:.3f}")
EOF
