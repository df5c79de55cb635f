#!/usr/bin/env bash
# Firmware report for embedded/ (the 2-DOF f32 PPF-RISE-NN update on a
# Cortex-M4F, thumbv7em-none-eabihf):
#   - flash (.vector_table + .text + .rodata) and static RAM (.data + .bss)
#     of the release build, with llvm-size;
#   - the worst-case stack of the control step from the call graph of the
#     release build (scripts/stack_bound.py: frames from the prologues, the
#     deepest chain of calls; refuses on indirect calls or recursion);
#   - size_of the controller and its state, and the stack high-water mark of
#     the control loop (stack painting), printed by the firmware itself under
#     qemu (netduinoplus2 = STM32F405) over semihosting;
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

cargo build --release --quiet
"$LLVM/llvm-size" -A "$ELF" | awk '
  /^\.vector_table|^\.text|^\.rodata/ { flash += $2 }
  /^\.data|^\.bss/ { ram += $2 }
  END { printf "flash (.vector_table+.text+.rodata): %d bytes (%.1f KiB)\nstatic RAM (.data+.bss): %d bytes\n", flash, flash/1024, ram }'

# Worst-case stack from the call graph of the release build (control_step =
# update inlined plus the command sum): every frame on the deepest call chain.
"$LLVM/llvm-objdump" -d --no-show-raw-insn --demangle "$ELF" \
  | python3 ../scripts/stack_bound.py hydro_embedded::control_step

cargo build --release --quiet --features report
timeout 120 "${QEMU[@]}" -kernel "$ELF"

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
