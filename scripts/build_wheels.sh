#!/usr/bin/env bash
# Builds the release artefacts of the Python distribution hydro-rise: one
# abi3 wheel (CPython >= 3.9) tagged manylinux2014 / manylinux_2_17, stripped,
# and the sdist. The one command behind it, run in crates/hydro-py:
#
#   maturin build --release --zig --compatibility manylinux2014
#
# zig (the `ziglang` package from PyPI) links against glibc 2.17's symbol
# versions, so the wheel needs no manylinux container; maturin checks the
# result against the manylinux2014 policy and fails if a symbol is newer.
# `strip = true` in pyproject.toml drops the debug info of the workspace's
# release profile (23 MB -> 3.6 MB of extension module).
#
# Usage: scripts/build_wheels.sh [OUT_DIR]     (default: dist/)
#        HYDRO_PYTHON=/path/to/python scripts/build_wheels.sh   (default: .venv/bin/python)
# Needs Rust and a Python with pip; installs maturin and ziglang into it.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT="$PWD"
PY="${HYDRO_PYTHON:-.venv/bin/python}"
OUT="${1:-dist}"
mkdir -p "$OUT"
OUT="$(cd "$OUT" && pwd)"

"$PY" -m pip install --quiet "maturin>=1.9.4,<2" "ziglang==0.17.1"
# maturin runs zig as `python -m ziglang` with the interpreter it runs under.
SCRIPTS="$("$PY" -c 'import sysconfig; print(sysconfig.get_path("scripts"))')"
export PATH="$SCRIPTS:$PATH"

rm -f "$OUT"/hydro_rise-*.whl "$OUT"/hydro_rise-*.tar.gz
cd "$ROOT/crates/hydro-py"
maturin build --release --zig --compatibility manylinux2014 --out "$OUT"
maturin sdist --out "$OUT"

cd "$OUT"
for f in hydro_rise-*.whl hydro_rise-*.tar.gz; do
  printf '%s  %s bytes\n' "$f" "$(stat -c %s "$f")"
done
