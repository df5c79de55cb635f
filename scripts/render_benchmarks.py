#!/usr/bin/env python3
"""Writes BENCHMARKS.md from one session's measurements (scripts/bench_all.sh).

Reads the step outputs bench_all.sh leaves in OUT (default bench-out/) and
criterion's estimates under target/criterion, and writes the whole of
BENCHMARKS.md: the machine, the commit, the performance targets (issue 15)
with what was measured against each, the criterion medians, and every
step's own output verbatim. Nothing in BENCHMARKS.md is typed by hand; what
the figures mean and what earlier sessions measured is in docs/performance.md.

A missing step output or a figure that cannot be parsed is an error (exit
status 1, naming the file and what was looked for): a table with a hole
is not written.

Usage: scripts/render_benchmarks.py [OUT] [--output BENCHMARKS.md]
"""
from __future__ import annotations

import argparse
import json
import pathlib
import re
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent

# The firmware's figures when issue 15 was filed (BENCHMARKS.md of 3c8a313's
# day, scripts/embedded_report.sh): its target is 6,000 instructions per f32
# update, flash and static RAM no larger than these.
FIRMWARE_FLASH_BEFORE = 43_820
FIRMWARE_RAM_BEFORE = 8


class Missing(Exception):
    pass


def read(out: pathlib.Path, name: str) -> str:
    p = out / name
    if not p.is_file():
        raise Missing(f"{p}: missing (run scripts/bench_all.sh)")
    return p.read_text()


def find(pattern: str, text: str, what: str) -> re.Match[str]:
    m = re.search(pattern, text, re.MULTILINE)
    if m is None:
        raise Missing(f"{what}: no match for /{pattern}/")
    return m


def criterion(root: pathlib.Path, since: float = 0.0) -> dict[str, dict[str, float]]:
    """Every criterion benchmark's median and its 95 % interval (ns), by full id;
    an estimate written before `since` (seconds since the epoch: the session's
    start) is an error, not a figure of the session."""
    res: dict[str, dict[str, float]] = {}
    for b in root.glob("**/new/benchmark.json"):
        meta = json.loads(b.read_text())
        e = b.parent / "estimates.json"
        if e.stat().st_mtime < since:
            raise Missing(f"{e}: written before this session's start (a stale criterion estimate)")
        est = json.loads(e.read_text())["median"]
        ci = est["confidence_interval"]
        res[meta["full_id"]] = {"median": est["point_estimate"], "lo": ci["lower_bound"], "hi": ci["upper_bound"]}
    return res


def ns(x: float) -> str:
    if x >= 1e6:
        return f"{x / 1e6:.2f} ms"
    if x >= 1e3:
        return f"{x / 1e3:.3f} µs"
    return f"{x:.1f} ns"


def mark(ok: bool) -> str:
    return "✓" if ok else "**✗**"


def block(text: str) -> str:
    return "```text\n" + text.strip("\n") + "\n```\n"


def render(out: pathlib.Path, crit_root: pathlib.Path) -> str:
    meta = json.loads(read(out, "meta.json"))
    peers = json.loads(read(out, "peers.json"))
    crit = criterion(crit_root, float(meta.get("start_epoch", 0)))
    if not crit:
        raise Missing(f"{crit_root}: no criterion estimates (cargo bench)")

    def c(full_id: str) -> dict[str, float]:
        if full_id not in crit:
            raise Missing(f"criterion: no benchmark {full_id!r}")
        return crit[full_id]

    rows = {r["name"]: r for r in peers["rows"]}

    def peer(prefix: str) -> dict:
        for name, r in rows.items():
            if name.startswith(prefix):
                return r
        raise Missing(f"peers.json: no row starting {prefix!r}")

    hydro_run = peer("hydro run")
    numba = peer("Numba")
    scalar = peer("Python, scalar math")
    numpy_rows = peer("NumPy arrays")
    cli = read(out, "cli.txt")
    mc = find(r"^Monte-Carlo: .*--runs (\d+) .*median ([0-9.]+) s user", cli, "cli.txt")
    mc_rate = int(mc.group(1)) / float(mc.group(2))
    emb = read(out, "embedded.txt")
    fw_instr = int(find(r"^instructions per update \(thumbv7em, qemu\): (\d+)", emb, "embedded.txt").group(1))
    fw_flash = int(find(r"^flash \(.*\): (\d+) bytes", emb, "embedded.txt").group(1))
    fw_ram = int(find(r"^static RAM \(.*\): (\d+) bytes", emb, "embedded.txt").group(1))
    gate = read(out, "fast_math.txt")
    g = find(r"within ([0-9.e+-]+) rad: max \|dq\|, \|de\| = ([0-9.e+-]+) rad over (\d+) gated values", gate,
             "fast_math.txt")
    instr = read(out, "instructions.txt")
    upd_instr = int(find(r"^f64\s+ppf-rise-nn\s+(\d+)", instr, "instructions.txt").group(1))
    upd = c("controller_update/f64/N=2/ppf-rise-nn")
    rk4 = c("plant/rk4_step")
    rk4_ideal = c("plant/rk4_step_ideal")

    numba_x = numba["per_full_s"] / hydro_run["per_full_s"]
    strongest = min(scalar, numpy_rows, key=lambda r: r["over_hydro_run"])

    def python_peer(r: dict) -> str:
        x = f"{r['over_hydro_run']:.0f}×{' (extrapolated)' if r['extrapolated'] else ''}"
        return f"{r['name']}: " + (f"**{x}**" if r is strongest else x)
    targets = [
        ("≥ 4× the Numba port, 20 s paper loop with outputs",
         f"Numba {numba['median_s']:.3f} s, `hydro run` {hydro_run['median_s']:.3f} s (medians of "
         f"{len(numba['walls_s'])} and {len(hydro_run['walls_s'])}): **{numba_x:.2f}×**", numba_x >= 4),
        ("≥ 300× the NumPy implementation (the strongest Python peer)",
         f"{python_peer(scalar)}; {python_peer(numpy_rows)}", strongest["over_hydro_run"] >= 300),
        ("`update` 2-DOF f64 ≤ 0.3 µs",
         f"{ns(upd['median'])} (criterion median), {upd_instr:,} instructions (callgrind)", upd["median"] <= 300),
        ("one RK4 plant step ≤ 0.15 µs (the default, physical plant)",
         f"**{ns(rk4['median'])}** (the ideal plant (8): {ns(rk4_ideal['median'])})", rk4["median"] <= 150),
        ("Monte-Carlo ≥ 10 runs of 20 s at 1 ms per core-second", f"**{mc_rate:.2f}** runs per core-second",
         mc_rate >= 10),
        ("firmware ≤ 6,000 instructions per f32 update, flash and RAM no larger",
         f"{fw_instr:,} instructions, flash {fw_flash:,} B ({FIRMWARE_FLASH_BEFORE:,} before), static RAM "
         f"{fw_ram} B ({FIRMWARE_RAM_BEFORE})",
         fw_instr <= 6000 and fw_flash <= FIRMWARE_FLASH_BEFORE and fw_ram <= FIRMWARE_RAM_BEFORE),
        ("closed loop within 1e-9 rad of the libm build on every shipped scenario",
         f"worst {float(g.group(2)):.2g} rad over {int(g.group(3)):,} gated values", float(g.group(2)) <= 1e-9),
    ]

    s = []
    s.append("# Benchmarks\n")
    s.append(
        f"Generated by `scripts/bench_all.sh` on {meta['date']} at commit `{meta['commit']}`"
        f"{' (with uncommitted changes)' if meta['dirty'] else ''}: every figure below is from that one "
        "session, measured side by side on one machine; the script runs the measurements and then "
        "`scripts/render_benchmarks.py`, which writes this file (do not edit it by hand). What the "
        "figures mean, how they are taken and what earlier sessions measured: "
        "[docs/performance.md](docs/performance.md).\n")
    s.append(f"Machine: {peers['cpu']}, {peers['logical_cpus']} logical CPUs; {meta['rustc']}; Python "
             f"{peers['python']}, NumPy {peers['numpy']}, SciPy {peers['scipy']}, Numba {peers['numba']}, "
             f"python-control {peers['control']}. Load average before the session: {meta['load_start']}, "
             f"after: {meta['load_end']}.\n")
    s.append("## Targets (issue 15)\n")
    s.append("| target | measured | met |\n|---|---|---|")
    for t, m, ok in targets:
        s.append(f"| {t} | {m} | {mark(ok)} |")
    s.append("")
    s.append("Where a target is missed, [one sample's breakdown](#one-samples-breakdown) shows where the "
             "time goes; docs/performance.md says why.\n")

    s.append("## Criterion medians\n")
    s.append("`taskset -c 0 cargo bench` (each benchmark's median and its 95 % confidence interval).\n")
    s.append("| benchmark | median | interval |\n|---|---|---|")
    for k in sorted(crit):
        v = crit[k]
        s.append(f"| `{k}` | {ns(v['median'])} | {ns(v['lo'])} – {ns(v['hi'])} |")
    batch = {k: v for k, v in crit.items() if k.startswith("plant_batch/")}
    if "plant_batch/scalar_x4" in batch:
        base = batch["plant_batch/scalar_x4"]["median"]
        s.append("")
        s.append("Batched plant experiment (`benches/plant_batch.rs`, four plants stepped per call), "
                 "speed-up over four scalar steps of the same file: " + ", ".join(
                     f"`{k.split('/', 1)[1]}` {base / v['median']:.2f}×" for k, v in sorted(batch.items())
                     if k != "plant_batch/scalar_x4") + ".")
    s.append("")

    sections = [
        ("Instructions per controller update (host, callgrind)", "scripts/instructions.sh", "instructions.txt"),
        ("Firmware (Cortex-M4F, thumbv7em-none-eabihf, qemu)", "scripts/embedded_report.sh", "embedded.txt"),
        ("Command line and Monte-Carlo throughput", "scripts/bench_cli.sh", "cli.txt"),
        ("Peers side by side", "taskset -c 0 .venv/bin/python scripts/peers.py --numpy-duration 2 "
         "--ivp-methods RK45,DOP853 --ivp-duration 1 --control-duration 0.1", "peers.txt"),
        ("Python overhead", ".venv/bin/python scripts/bench_python.py", "python.txt"),
        ("One sample's breakdown", "scripts/sample_breakdown.sh", "breakdown.txt"),
        ("Fast f64 math against the library build", "scripts/fast_math_agreement.sh", "fast_math.txt"),
    ]
    for title, cmd, f in sections:
        s.append(f"## {title}\n")
        s.append(f"`{cmd}`:\n")
        s.append(block(read(out, f)))
    return "\n".join(s)


def self_test() -> None:
    """Renders fixtures in the formats the steps print, every target once
    exactly at its threshold (met) and once just beyond it (missed), and
    checks the marks; then checks that criterion estimates older than the
    session and a missing figure are refused."""
    import tempfile

    def fixture(d: pathlib.Path, numba_s: float, scalar_s: float, upd: float, rk4: float, mc_rate: float, fw: int,
                gate: float) -> None:
        crit = d / "criterion"
        for full_id, med in [("controller_update/f64/N=2/ppf-rise-nn", upd), ("plant/rk4_step", rk4),
                             ("plant/rk4_step_ideal", 900.0), ("plant_batch/scalar_x4", 4000.0),
                             ("plant_batch/soa4", 2000.0)]:
            b = crit / full_id.replace("/", "_") / "new"
            b.mkdir(parents=True)
            (b / "benchmark.json").write_text(json.dumps({"full_id": full_id}))
            ci = {"lower_bound": med * 0.9, "upper_bound": med * 1.1, "confidence_level": 0.95}
            (b / "estimates.json").write_text(json.dumps({"median": {"point_estimate": med,
                                                                     "confidence_interval": ci}}))
        out = d / "out"
        out.mkdir()
        (out / "meta.json").write_text(json.dumps({"date": "2026-01-01", "commit": "abc1234", "dirty": False,
                                                   "rustc": "rustc 1.0", "load_start": "0 0 0",
                                                   "load_end": "0 0 0"}))

        def row(name: str, per_full: float, dur: float = 20.0) -> dict:
            return {"name": name, "simulated_s": dur, "walls_s": [per_full * dur / 20.0],
                    "median_s": per_full * dur / 20.0, "per_full_s": per_full, "extrapolated": dur < 20.0,
                    "over_hydro_run": per_full / 0.1, "max_dq_rad": 0.0, "rk4": True, "note": ""}

        (out / "peers.json").write_text(json.dumps({
            "cpu": "test CPU", "logical_cpus": 2, "python": "3", "numpy": "2", "scipy": "1", "numba": "0",
            "control": "0", "full_s": 20.0, "tol_rad": 1e-9, "checks_passed": True, "plant_rhs": "",
            "rows": [row("hydro run (process, CSV)", 0.1), row("Numba @njit", numba_s),
                     row("Python, scalar math (RK4)", scalar_s), row("NumPy arrays, numpy_peer.py (RK4)", 50.0, 2.0)]}))
        (out / "cli.txt").write_text("hydro run ...: 0.5 s\nMonte-Carlo: hydro study --scenario paper --runs 10 "
                                     "--threads 1 (one core), user time of 5: 1 1 1 1 1 s; "
                                     f"median {10 / mc_rate!r} s user: {mc_rate:.2f} runs per core-second\n")
        (out / "embedded.txt").write_text(f"flash (.vector_table+.text+.rodata): 42000 bytes (41.0 KiB)\n"
                                          f"static RAM (.data+.bss): 8 bytes\n"
                                          f"instructions per update (thumbv7em, qemu): {fw}\n")
        (out / "fast_math.txt").write_text(f"within 1e-9 rad: max |dq|, |de| = {gate!r} rad over 2160108 gated "
                                           "values, 45 runs and hydro paper\n")
        (out / "instructions.txt").write_text("scalar variant instr/update\nf64    ppf-rise-nn          7043\n")
        for f in ["python.txt", "breakdown.txt", "peers.txt"]:
            (out / f).write_text("output\n")

    def marks(text: str) -> list[bool]:
        table = text.split("## Targets")[1].split("\n\n")[1]
        return [line.rstrip().endswith("✓ |") for line in table.splitlines()[2:]]

    with tempfile.TemporaryDirectory() as tmp:
        a, b = pathlib.Path(tmp) / "a", pathlib.Path(tmp) / "b"
        # Each target exactly at its threshold (met) in a, just beyond it (missed) in b.
        fixture(a, 0.4, 30.0, 300.0, 150.0, 10.0, 6000, 1e-9)
        fixture(b, 0.39, 29.9, 300.5, 150.5, 9.99, 6001, 1.01e-9)
        got_a = marks(render(a / "out", a / "criterion"))
        got_b = marks(render(b / "out", b / "criterion"))
        # Numba, NumPy, update, RK4, MC, firmware, 1e-9.
        want_a = [True] * 7
        want_b = [False] * 7
        assert got_a == want_a, f"{got_a} != {want_a}"
        assert got_b == want_b, f"{got_b} != {want_b}"
        def refused(needle: str, what: str) -> None:
            try:
                render(a / "out", a / "criterion")
            except Missing as e:
                assert needle in str(e), e
            else:
                raise AssertionError(f"rendered {what}")

        meta = json.loads((a / "out" / "meta.json").read_text())
        (a / "out" / "meta.json").write_text(json.dumps({**meta, "start_epoch": 4e9}))  # after every estimate
        refused("stale", "criterion estimates older than the session")
        (a / "out" / "meta.json").write_text(json.dumps(meta))
        (a / "out" / "fast_math.txt").write_text("no figure here\n")
        refused("fast_math.txt", "without the agreement figure")
    print("render_benchmarks self-test: every target met at its threshold and missed just beyond it, "
          "stale estimates and a hole refused: ok")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", default="bench-out")
    ap.add_argument("--criterion", default=str(ROOT / "target" / "criterion"))
    ap.add_argument("--output", default=str(ROOT / "BENCHMARKS.md"))
    ap.add_argument("--self-test", action="store_true", help="check the renderer on fixtures and exit")
    args = ap.parse_args()
    if args.self_test:
        self_test()
        return 0
    try:
        text = render(pathlib.Path(args.out), pathlib.Path(args.criterion))
    except Missing as e:
        print(f"render_benchmarks: {e}", file=sys.stderr)
        return 1
    pathlib.Path(args.output).write_text(text)
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
