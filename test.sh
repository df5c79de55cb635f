#!/usr/bin/env bash
# Runs every check of the project: formatting, clippy, all Rust tests (the
# closed-loop tests are optimised by [profile.test]), the examples and docs,
# the no_std cross-build, and, once the bindings exist, the Python tests.
# Usage: ./test.sh            (from the repository root)
set -euo pipefail
cd "$(dirname "$0")"

step() { printf '\n==> %s\n' "$*"; }

step "cargo fmt --check"
cargo fmt --all -- --check

step "cargo clippy (all targets, -D warnings)"
cargo clippy --workspace --all-targets -- -D warnings

step "cargo test (workspace, default features)"
cargo test --workspace

step "cargo test -p hydro-core --no-default-features (no std)"
cargo test -p hydro-core --no-default-features --lib

step "no_std cross-build for thumbv7em-none-eabihf"
cargo build -p hydro-core --no-default-features --target thumbv7em-none-eabihf

step "cargo doc (broken intra-doc links denied)"
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --quiet

if [ -f crates/hydro-py/pyproject.toml ] && [ -d crates/hydro-py/tests ]; then
  step "Python bindings: build into the venv and run pytest"
  PY="${HYDRO_PYTHON:-.venv/bin/python}"
  "$PY" -m pip install --quiet ./crates/hydro-py
  "$PY" -m pytest -q crates/hydro-py/tests
fi

step "all checks passed"
