#!/usr/bin/env bash
# Instructions per controller `update` on the host, counted by callgrind
# (the repeatable proxy for a target's cost): the difference between runs of
# 11 000 and 1 000 updates of `examples/update_loop.rs`, divided by 10 000,
# so that setup and process start cancel.
#
# Usage: scripts/instructions.sh [f32|f64 ...]   (default: f32 f64)
set -euo pipefail
cd "$(dirname "$0")/.."
command -v valgrind >/dev/null || { echo "valgrind not found" >&2; exit 1; }
cargo build --release --quiet --example update_loop
bin=target/release/examples/update_loop
count() { # scalar variant n -> total instructions
  local out
  out=$(valgrind --tool=callgrind --callgrind-out-file=/dev/null "$bin" "$1" "$2" "$3" 2>&1 >/dev/null)
  sed -n 's/.*Collected : \([0-9]*\).*/\1/p' <<<"$out"
}
scalars=("${@:-f32 f64}")
printf '%-6s %-12s %12s\n' scalar variant instr/update
for s in ${scalars[*]}; do
  for v in ppf-rise-nn rise-nn rise; do
    a=$(count "$s" "$v" 1000)
    b=$(count "$s" "$v" 11000)
    printf '%-6s %-12s %12d\n' "$s" "$v" $(((b - a) / 10000))
  done
done
