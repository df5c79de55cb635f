#!/usr/bin/env bash
# The fast f64 math against the library's (issue 15): every shipped
# scenario × controller × plant model of scripts/compare_outputs.sh, plus
# `hydro paper`, run by the default build (hydro_core::f64math's exp,
# tanh, sin_cos) and by the `f64-libm` build (std/libm's, the results of
# the library bit for bit); the joint angles and errors of every recorded
# sample must agree within 1e-9 rad (HYDRO_TOLERANCE_RAD to change it). It
# prints each file's largest differences and the overall worst.
#
# Usage: scripts/fast_math_agreement.sh   (from anywhere in the repository)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet --bin hydro --features f64-libm --target-dir target/features >&2
mkdir -p target/agreement
cp target/features/release/hydro target/agreement/hydro-f64-libm
HYDRO_BASE_BIN=$PWD/target/agreement/hydro-f64-libm \
  HYDRO_TOLERANCE_RAD=${HYDRO_TOLERANCE_RAD:-1e-9} \
  HYDRO_COMPARE_DIR=${HYDRO_COMPARE_DIR:-$PWD/target/agreement} \
  scripts/compare_outputs.sh HEAD
