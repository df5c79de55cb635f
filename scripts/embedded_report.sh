#!/usr/bin/env bash
# Firmware report for embedded/ (the 2-DOF f32 PPF-RISE-NN update on a
# Cortex-M4F, thumbv7em-none-eabihf):
#   - flash (.vector_table + .text + .rodata) and static RAM (.data + .bss)
#     of the release build, with llvm-size;
#   - the worst-case stack of the control step from the call graph of the
#     release build (scripts/stack_bound.py: frames from the prologues, the
#     deepest chain of calls; refuses on indirect calls or recursion);
#   - size_of the controller and its state, and the stack high-water mark of
#     the control loop (stack painting: how far below main's stack pointer
#     `sample` and `control_step` wrote), printed by the firmware itself under
#     qemu (netduinoplus2 = STM32F405) over semihosting. That binary is the
#     `--features report` build, whose code differs from the default build's
#     (report::latch's extra `update` calls keep `update` out of line), so the
#     mark is compared with the call-graph bound of THAT build's loop (the
#     deeper of `control_step` and `sample`), and the script fails if the mark
#     exceeds it; the default build's bound stays the firmware's figure;
#   - instructions per update on the thumbv7em build under qemu: every guest
#     instruction is its own translation block (-singlestep) and every block
#     execution is logged (-d exec,nochain); the count per update is the
#     difference of two runs (20 and 120 updates) divided by 100, so start-up
#     and exit cancel; the harness's `sample` (fake sensor data and the
#     reference) is counted separately and left out of the per-update figure.
# Needs: rustup target thumbv7em-none-eabihf, rustup component llvm-tools,
# qemu-system-arm (Debian package).
set -euo pipefail
cd "$(dirname "$0")/../embedded"
LLVM="$(rustc --print sysroot)/lib/rustlib/$(rustc -vV | sed -n 's/^host: //p')/bin"
ELF=target/thumbv7em-none-eabihf/release/hydro-embedded
QEMU=(qemu-system-arm -cpu cortex-m4 -machine netduinoplus2 -nographic -semihosting-config enable=on,target=native)

# The call-graph bound of ROOT in the ELF just built: prints the chain, sets
# $BOUND to the bytes.
bound() {
  local out
  out=$("$LLVM/llvm-objdump" -d --no-show-raw-insn --demangle "$ELF" \
    | python3 ../scripts/stack_bound.py "$1")
  echo "$out"
  BOUND=$(sed -n 's/^worst-case stack of .*: \([0-9][0-9]*\) bytes$/\1/p' <<<"$out")
  [[ -n $BOUND ]] || { echo "no bound parsed for $1" >&2; exit 1; }
}

echo "== default build (the firmware: flash, RAM, stack bound, instruction counts) =="
cargo build --release --quiet
"$LLVM/llvm-size" -A "$ELF" | awk '
  /^\.vector_table|^\.text|^\.rodata/ { flash += $2 }
  /^\.data|^\.bss/ { ram += $2 }
  END { printf "flash (.vector_table+.text+.rodata): %d bytes (%.1f KiB)\nstatic RAM (.data+.bss): %d bytes\n", flash, flash/1024, ram }'

# Worst-case stack from the call graph of the release build (control_step =
# update inlined plus the command sum): every frame on the deepest call chain,
# from the stack pointer at the call (main's own frame not included).
bound hydro_embedded::control_step
echo "worst-case stack of the control step (default build): $BOUND bytes"

echo "== --features report build (prints sizes; paints the stack) =="
cargo build --release --quiet --features report
# The bound of the loop of this build: `sample` and `control_step` are both
# called from main's stack pointer, so the deeper of the two.
bound hydro_embedded::control_step
rstep=$BOUND
bound hydro_embedded::sample
rloop=$(( BOUND > rstep ? BOUND : rstep ))
echo "worst-case stack of the control loop (report build): $rloop bytes (control_step $rstep, sample $BOUND)"
qout=$(timeout 120 "${QEMU[@]}" -kernel "$ELF")
echo "$qout"
mark=$(sed -n 's/^stack high-water mark of the control loop.* = \([0-9][0-9]*\) bytes$/\1/p' <<<"$qout")
[[ -n $mark ]] || { echo "no stack high-water mark in the firmware's output" >&2; exit 1; }
if (( mark > rloop )); then
  echo "FAIL: stack high-water mark (report build, painted) $mark bytes > worst-case stack of its loop (report build) $rloop bytes" >&2
  exit 1
fi
echo "stack high-water mark (report build, painted): $mark bytes <= its loop's worst-case stack $rloop bytes (report build): OK"

echo "== default build, HYDRO_UPDATES=20 and 120 (instruction counts) =="
tmp=$(mktemp -d)
for n in 20 120; do
  HYDRO_UPDATES=$n cargo build --release --quiet
  cp "$ELF" "$tmp/fw$n"
  timeout 600 "${QEMU[@]}" -singlestep -d exec,nochain -D "$tmp/log$n" -kernel "$tmp/fw$n"
  grep -c '^Trace' "$tmp/log$n" > "$tmp/count$n"
  # Instructions in the harness's own `sample` (fake sensors and reference).
  grep '^Trace' "$tmp/log$n" | grep -c 'hydro_embedded6sample' > "$tmp/harness$n" || true
done
a=$(cat "$tmp/count20"); b=$(cat "$tmp/count120")
ha=$(cat "$tmp/harness20"); hb=$(cat "$tmp/harness120")
echo "instructions per loop iteration (thumbv7em, qemu): $(( (b - a) / 100 ))"
echo "  of which the harness's sample (sensor data and reference): $(( (hb - ha) / 100 ))"
echo "instructions per update (thumbv7em, qemu): $(( (b - a - hb + ha) / 100 ))"
echo "per function, 120 updates (top 12):"
awk '/^Trace/ {print $NF}' "$tmp/log120" | sort | uniq -c | sort -rn | head -12
rm -rf "$tmp"
cargo build --release --quiet
