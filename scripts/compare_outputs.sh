#!/usr/bin/env bash
# Bit-for-bit comparison of every shipped scenario × controller between two
# commits (issue 14's "unchanged behaviour" check).
#
# Usage: scripts/compare_outputs.sh [BASE [HEAD]]
#   BASE  commit to compare against (default: HEAD~1)
#   HEAD  commit under test (default: the working tree, built as it is)
# HYDRO_BASE_BIN=path uses an already built `hydro` of BASE instead of
# building it; HYDRO_COMPARE_DIR=dir keeps the outputs there;
# HYDRO_HEAD_FEATURES=f64-libm builds the working tree with those cargo
# features (in target/features/, beside the default build), e.g. the
# library's f64 math, which the base revisions before issue 15 used.
# HYDRO_TOLERANCE_RAD=tol compares numerically instead of byte for byte
# (scripts/fast_math_agreement.sh): every CSV's joint angles q_<i> and
# errors e_<i> (the gated columns) must agree within tol (rad); the largest
# difference of every other column and of metrics.json is reported, not
# gated (NaN on both sides counts as agreement there; a NaN or infinite
# q_<i> or e_<i> fails); stdout (the printed metrics and the exit status)
# must still be equal; figures are not compared. So that it cannot pass
# vacuously, it also fails on a CSV with no gated column or no data row,
# on two CSVs whose headers or row counts differ, when no gated value was
# compared at all, and when the two builds' CSV and JSON outputs are
# bit-identical on every file (the comparison then proves nothing about
# the fast math); it prints the gated values compared per file and in all.
# HYDRO_ALLOW_IDENTICAL=1 accepts bit-identical outputs in that mode.
#
# For each of the shipped scenarios (scenario::SHIPPED) and each
# controller (ppf-rise-nn, rise-nn, rise), on both plant models (physical,
# ideal), plus the adaptive integrator and the clamp-alone controller on the
# paper scenario, it runs `hydro run` with both builds and compares every
# output file (the CSV of every recorded signal and metrics.json) byte for
# byte, wall times and output paths excepted.
# It also compares `hydro paper`: its stdout table, CSVs, JSON and SVG figures;
# and `hydro study` in the Monte-Carlo setting (3 runs, Ts = 1 ms, 10 RK4
# sub-steps per sample): its report, JSON and run 0 replayed as a CSV.
# Exit status 0 only if every file is identical.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
BASE=${1:-HEAD~1}
HEAD_REV=${2:-}
WORK=${HYDRO_COMPARE_DIR:-$(mktemp -d /tmp/hydro-compare.XXXXXX)}
mkdir -p "$WORK/out/base" "$WORK/out/head"

build() { # build <rev or ""> <dir>: prints the path of its release `hydro`
  local rev=$1 dir=$2
  if [ -z "$rev" ]; then
    if [ -n "${HYDRO_HEAD_FEATURES:-}" ]; then
      cargo build --release --quiet --bin hydro --features "$HYDRO_HEAD_FEATURES" \
        --target-dir "$ROOT/target/features" >&2
      echo "$ROOT/target/features/release/hydro"
      return
    fi
    cargo build --release --quiet --bin hydro >&2
    echo "$ROOT/target/release/hydro"
    return
  fi
  if [ ! -d "$dir" ]; then
    git worktree add --quiet --detach "$dir" "$rev" >&2
  fi
  # Share the registry but not target/: the two builds must not mix.
  (cd "$dir" && CARGO_TARGET_DIR="$dir/target" cargo build --release --quiet --bin hydro >&2)
  echo "$dir/target/release/hydro"
}

if [ -n "${HYDRO_BASE_BIN:-}" ]; then
  BASE_BIN=$HYDRO_BASE_BIN
else
  BASE_BIN=$(build "$(git rev-parse "$BASE")" "$WORK/base")
fi
if [ -n "$HEAD_REV" ]; then
  HEAD_BIN=$(build "$(git rev-parse "$HEAD_REV")" "$WORK/head")
else
  HEAD_BIN=$(build "" "")
fi

# The shipped scenarios' names: scenario::SHIPPED of a revision ('' = the
# working tree); before that table existed, the three shipped then.
shipped_names() {
  local src
  if [ -n "$1" ]; then src=$(git show "$1:crates/hydro-sim/src/scenario.rs"); else src=$(cat crates/hydro-sim/src/scenario.rs); fi
  python3 -c '
import re, sys
src = sys.stdin.read()
m = re.search(r"pub const SHIPPED[^=]*=\s*&\[(.*?)\n\];", src, re.S)
names = re.findall(r"\(\s*\"([a-z0-9_-]+)\",\s*include_str!", m.group(1)) if m else []
print(" ".join(names) or "paper heavy excavator")' <<<"$src"
}
base_names=" $(shipped_names "$(git rev-parse "$BASE")") "
head_names=" $(shipped_names "$HEAD_REV") "
missing=0
for s in $base_names; do
  if [[ "$head_names" != *" $s "* ]]; then
    echo "DIFFERS: scenario $s is shipped by the base, not by the head"
    missing=1
  fi
done
cases=()
for s in $head_names; do
  if [[ "$base_names" != *" $s "* ]]; then
    echo "new in head, not compared: scenario $s"
    continue
  fi
  for c in ppf-rise-nn rise-nn rise; do
    for p in physical ideal; do
      cases+=("$s|$c|--plant $p")
    done
  done
done
cases+=("paper|ppf-rise-nn|--adaptive-rtol 1e-8")
cases+=("paper|ppf-rise-nn|--clamp-alone")
cases+=("heavy|ppf-rise-nn|--estimator nominal")

# Byte comparison, except for what differs between any two runs: the wall
# times (`wall_s` in JSON, "(2.54 s)" in the stdout) and the output paths.
TOL=${HYDRO_TOLERANCE_RAD:-}
REPORT="$WORK/tolerance.txt"
: >"$REPORT"
# Numerical comparison (tolerance mode) of base file $1 with head file $2:
# exit 1 if a gated column (a joint angle q_<i> or error e_<i>) differs by
# more than TOL, or is NaN or infinite, or if the comparison would prove
# nothing: a CSV that cannot be read, with no gated column or no data row,
# or whose header, row count or row lengths differ from the other side's;
# a metrics.json whose keys differ. Appends one line per file to REPORT:
# its gated values compared, whether it is bit-identical on both sides
# (floats by their text; wall_s aside) and its largest differences.
near() {
  python3 - "$1" "$2" "$TOL" "$REPORT" <<'PY'
import csv, json, math, re, sys
a_path, b_path, tol, report = sys.argv[1], sys.argv[2], float(sys.argv[3]), sys.argv[4]
name_of = a_path.split("/out/base/")[-1]
# The recorded joint angles and tracking errors: q_1, q_2, ..., e_1, ... (not
# dq_1, qd_1, ..., nor a bare q1 or theta).
GATED = re.compile(r"[qe]_[0-9]+")
def flat(v, key=""):
    if isinstance(v, dict):
        for k, x in v.items():
            if k != "wall_s":
                yield from flat(x, f"{key}.{k}" if key else k)
    elif isinstance(v, list):
        for i, x in enumerate(v):
            yield from flat(x, f"{key}[{i}]")
    elif isinstance(v, (int, float)) and not isinstance(v, bool):
        yield key, float(v)
    else:
        yield key, v
worst = {}
gated = 0.0
n_gated = 0
nonfinite = []
problems = []
identical = False
if a_path.endswith(".json"):
    try:
        ja, jb = (json.load(open(p)) for p in (a_path, b_path))
    except (OSError, ValueError) as err:
        problems.append(f"cannot read: {err}")
        ja = jb = {}
    a, b = dict(flat(ja)), dict(flat(jb))
    if not problems:
        if a.keys() != b.keys():
            problems.append(f"keys differ ({len(a.keys() ^ b.keys())} on one side only)")
        # Floats by their shortest round-trip text: bit for bit.
        identical = json.dumps(list(a.items())) == json.dumps(list(b.items()))
    for k in a.keys() & b.keys():
        x, y = a[k], b[k]
        if isinstance(x, float) and isinstance(y, float):
            if math.isfinite(x) and math.isfinite(y):
                worst[k] = abs(x - y) / max(abs(x), abs(y), 1e-300)
            elif not (x == y or (math.isnan(x) and math.isnan(y))):
                worst[k] = math.inf
        elif x != y:
            worst[k] = math.inf
    unit = "relative"
else:
    unit = "absolute"
    try:
        with open(a_path, newline="") as fa, open(b_path, newline="") as fb:
            rows_a, rows_b = list(csv.reader(fa)), list(csv.reader(fb))
    except OSError as err:
        problems.append(f"cannot read: {err}")
        rows_a = rows_b = []
    if not problems and (not rows_a or not rows_b):
        problems.append("no header (empty file) on the " + ("base" if not rows_a else "head") + " side")
    if not problems:
        ha, hb = rows_a.pop(0), rows_b.pop(0)
        tracked = [bool(GATED.fullmatch(h)) for h in ha]
        if ha != hb:
            problems.append(f"headers differ: base {','.join(ha)} / head {','.join(hb)}")
        if len(rows_a) != len(rows_b):
            problems.append(f"row counts differ: base {len(rows_a)}, head {len(rows_b)}")
        if not any(tracked):
            problems.append(f"no gated column (q_<i> or e_<i>) in header {','.join(ha)}")
        if not rows_a or not rows_b:
            problems.append("no data rows")
        identical = rows_a == rows_b and ha == hb
    if not problems:
        for i, (ya, yb) in enumerate(zip(rows_a, rows_b), start=2):
            if len(ya) != len(ha) or len(yb) != len(ha):
                problems.append(f"line {i}: {len(ya)} / {len(yb)} fields, header has {len(ha)}")
                break
            try:
                pairs = [(float(x), float(y)) for x, y in zip(ya, yb)]
            except ValueError as err:
                problems.append(f"line {i}: {err}")
                break
            for name, is_gated, (x, y) in zip(ha, tracked, pairs):
                d = abs(x - y) if x != y else 0.0
                if is_gated and not (math.isfinite(x) and math.isfinite(y)):
                    # A NaN or infinite angle or error is a failed run, never an agreement.
                    d = math.inf
                    nonfinite.append(f"{name} = {x!r} / {y!r} on line {i}")
                elif math.isnan(x) and math.isnan(y):
                    d = 0.0
                elif math.isnan(d):
                    d = math.inf
                worst[name] = max(worst.get(name, 0.0), d)
                if is_gated:
                    n_gated += 1
                    gated = max(gated, d)
        if nonfinite:
            problems.append(f"{len(nonfinite)} NaN or infinite gated values (first: {nonfinite[0]})")
        elif gated > tol:
            problems.append(f"max |dq|,|de| = {gated:.2e} rad > {tol:g} rad")
ok = not problems
for p in problems:
    print(f"FAILS: {name_of}: {p}")
top = sorted(worst.items(), key=lambda kv: -kv[1])[:3]
with open(report, "a") as f:
    f.write(f"{name_of}: max |dq|,|de| = {gated:.2e} rad over {n_gated} gated values; "
            + ("bit-identical; " if identical else "")
            + f"largest {unit}: " + ", ".join(f"{k} {v:.1e}" for k, v in top)
            + ("" if ok else "  <-- FAILS: " + "; ".join(problems)) + "\n")
sys.exit(0 if ok else 1)
PY
}

same() {
  if [ -n "$TOL" ]; then
    case "$1" in
      *.csv | *.json) near "$1" "$2"; return ;;
      *.svg) return 0 ;; # figures: drawn from the CSVs compared above
      *) ;; # stdout (the printed metrics table, the exit status): as below
    esac
  fi
  case "$1" in
    *.json)
      python3 - "$1" "$2" <<'PY'
import json, sys
def strip(v):
    if isinstance(v, dict):
        return {k: strip(x) for k, x in v.items() if k != "wall_s"}
    if isinstance(v, list):
        return [strip(x) for x in v]
    return v
a, b = (json.load(open(p)) for p in sys.argv[1:3])
# Floats compare by their shortest round-trip text: bit for bit.
sys.exit(0 if json.dumps(strip(a)) == json.dumps(strip(b)) else 1)
PY
      ;;
    *.stdout)
      cmp -s <(sed -E 's/\([0-9.]+ s\)//; s/[0-9.]+ s wall//; s#/out/(base|head)/#/out/#' "$1") \
        <(sed -E 's/\([0-9.]+ s\)//; s/[0-9.]+ s wall//; s#/out/(base|head)/#/out/#' "$2")
      ;;
    *) cmp -s "$1" "$2" ;;
  esac
}

fail=$missing
n=0
for case in "${cases[@]}"; do
  IFS='|' read -r s c extra <<<"$case"
  tag="$s-$c$(echo "$extra" | tr -s ' -' '_' | tr -d '\n')"
  for side in base head; do
    bin=$BASE_BIN
    [ "$side" = head ] && bin=$HEAD_BIN
    rm -rf "$WORK/out/$side/$tag"
    # shellcheck disable=SC2086
    rc=0
    "$bin" run --scenario "$s" --controller "$c" $extra --out "$WORK/out/$side/$tag" \
      >"$WORK/out/$side/$tag.stdout" 2>"$WORK/out/$side/$tag.stderr" || rc=$?
    echo "exit status $rc" >>"$WORK/out/$side/$tag.stdout"
  done
  for f in "$WORK/out/base/$tag"/* "$WORK/out/base/$tag.stdout"; do
    g=${f/\/base\//\/head\/}
    n=$((n + 1))
    if ! same "$f" "$g"; then
      echo "DIFFERS: $tag: ${f#"$WORK/out/base/"}"
      fail=1
    fi
  done
  if [ "$(ls "$WORK/out/base/$tag" | wc -l)" != "$(ls "$WORK/out/head/$tag" 2>/dev/null | wc -l)" ]; then
    echo "DIFFERS: $tag: the file lists differ"
    fail=1
  fi
done

for side in base head; do
  bin=$BASE_BIN
  [ "$side" = head ] && bin=$HEAD_BIN
  rm -rf "$WORK/out/$side/paper-cmd"
  rc=0
  "$bin" paper --out "$WORK/out/$side/paper-cmd" >"$WORK/out/$side/paper-cmd.stdout" 2>&1 || rc=$?
  echo "exit status $rc" >>"$WORK/out/$side/paper-cmd.stdout"
done
for f in "$WORK/out/base/paper-cmd"/*.csv "$WORK/out/base/paper-cmd"/*.json "$WORK/out/base/paper-cmd"/*.svg "$WORK/out/base/paper-cmd.stdout"; do
  [ -e "$f" ] || continue
  g=${f/\/base\//\/head\/}
  n=$((n + 1))
  if ! same "$f" "$g"; then
    echo "DIFFERS: hydro paper: ${f#"$WORK/out/base/"}"
    fail=1
  fi
done

# The Monte-Carlo setting (Ts = 1 ms, 10 RK4 sub-steps per sample, the
# perturbed physical plant and sensors): a 3-run study's report and run 0
# replayed with its time series (the sub-steps' shared disturbance walk and
# anchors are compared here; every run above has one sub-step per sample).
for side in base head; do
  bin=$BASE_BIN
  [ "$side" = head ] && bin=$HEAD_BIN
  d="$WORK/out/$side/study-cmd"
  rm -rf "$d"
  mkdir -p "$d"
  rc=0
  "$bin" study --scenario paper --runs 3 --seed 1 --threads 1 --json "$d/study.json" >"$d.stdout" 2>&1 || rc=$?
  # The replay prints run 0's metrics at full precision (study.json has them):
  # kept apart from the compared stdout, which the tolerance mode compares exactly.
  "$bin" study --scenario paper --runs 3 --seed 1 --threads 1 --replay 0 --csv "$d/replay.csv" >"$d.replay.log" 2>&1 || rc=$?
  echo "exit status $rc" >>"$d.stdout"
done
for f in "$WORK/out/base/study-cmd/study.json" "$WORK/out/base/study-cmd/replay.csv" "$WORK/out/base/study-cmd.stdout"; do
  g=${f/\/base\//\/head\/}
  n=$((n + 1))
  if [ ! -e "$f" ] || [ ! -e "$g" ] || ! same "$f" "$g"; then
    echo "DIFFERS: hydro study: ${f#"$WORK/out/base/"}"
    fail=1
  fi
done

if [ "$(ls "$WORK/out/base/paper-cmd" 2>/dev/null | wc -l)" != "$(ls "$WORK/out/head/paper-cmd" 2>/dev/null | wc -l)" ] ||
  [ -z "$(ls "$WORK/out/base/paper-cmd" 2>/dev/null)" ]; then
  echo "DIFFERS: hydro paper: the file lists differ or are empty"
  fail=1
fi
if [ -n "$TOL" ]; then
  cat "$REPORT"
  # Totals over the report: the worst gated difference, the gated values
  # compared, the files compared and how many of them are bit-identical.
  totals=$(python3 -c '
import re, sys
lines = [l for l in open(sys.argv[1]) if " max |dq|,|de| = " in l]
worst = [float(x) for l in lines for x in re.findall(r"max \|dq\|,\|de\| = (\S+) rad", l)]
counts = [int(x) for l in lines for x in re.findall(r"over (\d+) gated values", l)]
print(max(worst or [0.0]), sum(counts), len(lines), sum("; bit-identical; " in l for l in lines))' "$REPORT")
  read -r worst n_gated n_files n_identical <<<"$totals"
  echo "gated values compared: $n_gated (q_<i>, e_<i>) in $n_files CSV and JSON files, $n_identical of them bit-identical"
  if [ "$n_gated" = 0 ]; then
    echo "FAILS: no gated value (q_<i>, e_<i>) was compared: the tolerance check would pass vacuously"
    fail=1
  fi
  if [ "$n_files" != 0 ] && [ "$n_identical" = "$n_files" ]; then
    if [ "${HYDRO_ALLOW_IDENTICAL:-}" = 1 ]; then
      echo "note: the two builds' outputs are bit-identical on all $n_files files (HYDRO_ALLOW_IDENTICAL=1)"
    else
      echo "FAILS: the two builds' outputs are bit-identical on all $n_files CSV and JSON files: the comparison proves nothing about the fast math (is the base binary the same build as the head's?); HYDRO_ALLOW_IDENTICAL=1 accepts it"
      fail=1
    fi
  fi
  if [ "$fail" = 0 ]; then
    echo "within $TOL rad: max |dq|, |de| = $worst rad over $n_gated gated values, ${#cases[@]} runs, hydro paper and a hydro study (base $(git rev-parse --short "$BASE"), head ${HEAD_REV:-working tree})"
  else
    echo "outputs differ beyond $TOL rad or prove nothing (files in $WORK/out; report above)"
  fi
  exit "$fail"
fi
if [ "$fail" = 0 ]; then
  echo "identical: $n files over ${#cases[@]} runs, hydro paper and a hydro study (base $(git rev-parse --short "$BASE"), head ${HEAD_REV:-working tree})"
else
  echo "outputs differ (files in $WORK/out)"
fi
exit "$fail"
