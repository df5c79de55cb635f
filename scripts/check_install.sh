#!/usr/bin/env bash
# Installs hydro-rise the two ways a user does, each into a fresh venv, and
# runs the README's Python example (the block between the `quickstart`
# markers of README.md, extracted here, so it is exactly the text users read):
#   (a) the wheel of scripts/build_wheels.sh, with no Rust on PATH;
#   (b) the sdist, built by pip (isolated build env: maturin from PyPI) with Rust.
# Rebuilds the wheel and sdist first (incremental: cargo reuses target/).
# The sdist build keeps its own cargo target dir, target/check-install/cargo,
# for the third-party crates; the hydro crates in it are cleaned first and
# always recompile from the sdist (its files all carry one fixed mtime, so
# cargo's mtime check could otherwise reuse a stale build of them).
# Needs Rust, python3 and access to PyPI (numpy; maturin for the sdist).
# Usage: scripts/check_install.sh          (from anywhere; run by ./test.sh)
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT="$PWD"
WORK="$ROOT/target/check-install"
DIST="$WORK/dist"
BASE_PY="${HYDRO_BASE_PYTHON:-python3}"
mkdir -p "$WORK"

step() { printf '\n--> %s\n' "$*"; }

step "wheel and sdist (scripts/build_wheels.sh)"
scripts/build_wheels.sh "$DIST"
WHEEL="$(ls "$DIST"/hydro_rise-*-cp39-abi3-manylinux2014_x86_64.manylinux_2_17_x86_64.whl)"
SDIST="$(ls "$DIST"/hydro_rise-*.tar.gz)"

# The README's example, verbatim.
EXAMPLE="$WORK/readme_example.py"
awk '/^<!-- quickstart:/{inb=1; next} /^<!-- \/quickstart -->/{inb=0} inb' README.md \
  | sed -e '1{/^```python$/d}' -e '${/^```$/d}' >"$EXAMPLE"
grep -q '^import hydro' "$EXAMPLE" || { echo "no quickstart block in README.md" >&2; exit 1; }

# Runs the example from an empty directory (nothing of the checkout on
# sys.path) and checks that `hydro` came from the venv.
run_example() { # venv
  local venv="$1" cwd
  cwd="$(mktemp -d)"
  (cd "$cwd" && "$venv/bin/python" -c \
    'import hydro, sys; assert hydro.__file__.startswith(sys.prefix), hydro.__file__; print("hydro from", hydro.__file__)' \
    && "$venv/bin/python" "$EXAMPLE")
  rm -rf "$cwd"
}

step "(a) the wheel into a fresh venv, no Rust on PATH: $(basename "$WHEEL")"
NORUST_PATH=""
IFS=: read -r -a dirs <<<"$PATH"
for d in "${dirs[@]}"; do
  [ -n "$d" ] || continue
  if [ -e "$d/cargo" ] || [ -e "$d/rustc" ] || [ -e "$d/rustup" ]; then continue; fi
  NORUST_PATH="${NORUST_PATH:+$NORUST_PATH:}$d"
done
rm -rf "$WORK/venv-wheel"
(
  export PATH="$NORUST_PATH"
  unset CARGO RUSTC RUSTUP_TOOLCHAIN CARGO_TARGET_DIR
  if command -v cargo >/dev/null || command -v rustc >/dev/null; then
    echo "Rust is still on PATH" >&2; exit 1
  fi
  echo "cargo, rustc: not on PATH"
  "$BASE_PY" -m venv "$WORK/venv-wheel"
  "$WORK/venv-wheel/bin/python" -m pip install --quiet --only-binary :all: "$WHEEL"
  run_example "$WORK/venv-wheel"
)

step "(b) the sdist built and installed by pip in a fresh venv, with Rust: $(basename "$SDIST")"
command -v cargo >/dev/null || { echo "cargo not found: (b) needs Rust" >&2; exit 1; }
rm -rf "$WORK/venv-sdist"
"$BASE_PY" -m venv "$WORK/venv-sdist"
cargo clean --quiet --release --target-dir "$WORK/cargo" -p hydro-rise-core -p hydro-rise-sim -p hydro-py
CARGO_TARGET_DIR="$WORK/cargo" "$WORK/venv-sdist/bin/python" -m pip install --quiet --no-binary hydro-rise "$SDIST"
run_example "$WORK/venv-sdist"

step "check_install: the wheel (no Rust) and the sdist install and run the README example"
