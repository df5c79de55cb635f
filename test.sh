#!/usr/bin/env bash
# Runs every check of the project: formatting, clippy, all Rust tests (the
# closed-loop tests are optimised by [profile.test]), the examples and docs,
# the no_std cross-build, the fast f64 math's agreement with the library's
# (scripts/fast_math_agreement.sh), and, once the bindings exist, the Python tests and
# the install check of the wheel and sdist (scripts/check_install.sh).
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

step "cargo test -p hydro-rise-core --no-default-features (no std)"
cargo test -p hydro-rise-core --no-default-features --lib

step "no_std cross-build for thumbv7em-none-eabihf"
cargo build -p hydro-rise-core --no-default-features --target thumbv7em-none-eabihf

step "firmware example (embedded/, thumbv7em-none-eabihf, release)"
(cd embedded && cargo build --release --quiet)

step "cargo test -p hydro-rise-core -p hydro-rise-sim --features f64-libm (the library's f64 math)"
cargo test -p hydro-rise-core -p hydro-rise-sim --features f64-libm --lib

step "fast f64 math against the library's: every shipped run within 1e-9 rad (scripts/fast_math_agreement.sh)"
scripts/fast_math_agreement.sh

step "cargo doc (broken intra-doc links denied)"
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --quiet

if [ -f crates/hydro-py/pyproject.toml ] && [ -d crates/hydro-py/tests ]; then
  step "Python bindings: build into the venv, stubtest, pytest"
  PY="${HYDRO_PYTHON:-.venv/bin/python}"
  # The release CLI is the reference of the parity test (tests/test_parity.py).
  cargo build --release --bin hydro
  # Build with the interpreter's own maturin (no isolated build env, no
  # download) into the workspace's target/ beside the CLI: one release build.
  # maturin's PEP 517 hook runs the `maturin` program: put its scripts dir first.
  "$PY" -m pip install --quiet "maturin>=1.9.4,<2"
  PATH="$("$PY" -c 'import sysconfig; print(sysconfig.get_path("scripts"))'):$PATH" \
    "$PY" -m pip install --quiet --no-build-isolation "./crates/hydro-py[test]"
  "$PY" scripts/sync_stub.py --check
  "$PY" -m mypy.stubtest hydro._hydro --allowlist crates/hydro-py/stubtest-allowlist.txt
  # HYDRO_CLI: the parity test requires that binary (fails, not skips).
  HYDRO_CLI="$PWD/target/release/hydro" "$PY" -m pytest -q crates/hydro-py/tests

  step "peers smoke test: the RK4 peers agree with hydro to 1e-9 rad (scripts/peers.py --quick)"
  peers_json=$(mktemp)
  "$PY" scripts/peers.py --quick --json "$peers_json"
  "$PY" -c 'import json, sys; d = json.load(open(sys.argv[1])); assert d["checks_passed"] and len(d["rows"]) >= 6, d' "$peers_json"
  rm -f "$peers_json"

  step "BENCHMARKS.md's renderer on fixtures (scripts/render_benchmarks.py --self-test)"
  "$PY" scripts/render_benchmarks.py --self-test

  # The published artefacts as a user gets them: the manylinux2014 wheel into
  # a fresh venv without Rust, the sdist built by pip in another, the README
  # example in each (3-4 min on a warm target/, README "Packaging").
  if [ "${HYDRO_SKIP_INSTALL_CHECK:-0}" = 1 ]; then
    step "install check skipped (HYDRO_SKIP_INSTALL_CHECK=1)"
  else
    step "install check: wheel without Rust, sdist with Rust (scripts/check_install.sh)"
    HYDRO_PYTHON="$PY" scripts/check_install.sh
  fi
fi

step "all checks passed"
