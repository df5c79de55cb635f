#!/usr/bin/env python3
"""hydro and its Python peers, side by side, in one run on one machine (issue 15 item 5).

Every peer runs the same closed loop as

    hydro run --scenario crates/hydro-sim/scenarios/paper_2dof.toml --controller ppf-rise-nn
              --estimator nominal --clamp-alone --plant ideal --out DIR

read from the same scenario file: the paper's 20 s Section V run on set L,
the 2-DOF arm of SPEC.md 1 on the ideal constant-βe plant (8), the first
version's PPF-RISE-NN law (the nominal-model acceleration inside α̇2, no
supervisor), a 10 kHz controller with zero-order hold. The peers:

- hydro: the release binary above as a process, outputs included (its
  CSV is where the peers' q is compared), median of --repeats runs
  (`--scenario paper` is the same file: the same CSV, byte for byte);
- hydro.simulate, if the Python bindings are installed (pip install
  ./crates/hydro-py): the same run in-process, recorded in memory, no
  files; the three flags become scenario keys (RUN_FLAGS_AS_KEYS); its q
  must equal the CLI's to --tol; median of --repeats runs;
- Python, scalar math (`peer_loop.py`): the loop written for speed in plain
  CPython, floats and `math` (faster than small NumPy arrays for two
  joints: compare the next row), hydro's algorithm (analytic α̇2, the grid
  network's Gaussians factored per axis), RK4 at dt = Ts; --slow-repeats runs;
- NumPy arrays (`numpy_peer.py`, the project's peer that BENCHMARKS.md
  quotes): the same loop on small NumPy arrays, α̇2 by complex step, RK4 at
  dt = Ts; over --numpy-duration, extrapolated linearly to the full run;
- Numba: `peer_loop.py`'s very source compiled by `numba.njit(cache=False)`,
  control and plant inlined (`inline="always"`) into one jitted loop that
  runs the whole simulation in one call; the JIT compile (the first call)
  is timed and reported apart from the --repeats timed runs;
- SciPy: `solve_ivp` (--ivp-methods, rtol --rtol, hydro's adaptive-mode
  atol) called once per sample period with u held, the controller the
  scalar Python one; over --ivp-duration, extrapolated;
- python-control: `control.input_output_response` of a `NonlinearIOSystem`
  plant (RK45, the same tolerances) once per sample, as `scipy_peer.py`
  does; over --control-duration, extrapolated.

Printed: the CPU (/proc/cpuinfo), the load average before the run and at
the start of each peer, the versions; per peer the simulated duration, the
walls of every run, their median, the median per full run (extrapolated
where the peer ran shorter, marked so), how many times faster hydro's full
run is (peer / hydro: against `hydro run`, and against hydro.simulate
where it ran), and max |q_peer − q_hydro| over the peer's run, at
hydro's recorded samples (1 kHz; sample times checked equal). The RK4 peers
must agree with hydro to --tol (1e-9 rad); the scalar peers also check that
the run stays where their law is hydro's `--clamp-alone` law (inside the
envelope, valve unsaturated). Also printed: one evaluation of the plant's
right-hand side as scalar math and as NumPy arrays (numpy_peer.py's, the
same equations), the measurement behind the scalar peer's choice.
Exit status 1 if a check fails.

Usage (needs numpy, scipy, numba, control and the release binary):
    python3 -m venv .venv && .venv/bin/pip install numpy scipy numba control
    cargo build --release --bin hydro
    .venv/bin/python scripts/peers.py [--repeats 5] [--slow-repeats 1]
        [--numpy-duration 2] [--ivp-duration 1] [--control-duration 0.1]
    .venv/bin/python scripts/peers.py --quick   # 0.5 s simulated, 1 run each: a smoke test
"""
from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeVar

import control as ct
import numba
import numpy as np
import scipy
from scipy.integrate import solve_ivp

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from numpy_peer import ROOT, Peer, load  # noqa: E402
from peer_loop import make_loop  # noqa: E402
from scipy_peer import ATOL, rk4_step, run_hydro, simulate  # noqa: E402

T = TypeVar("T")
# A plant step over one sample period with u held: (t, x, u1, u2, h) -> x(t + h).
Step = Callable[[float, list, float, float, float], list]


@dataclass
class Row:
    name: str
    duration: float  # simulated seconds per run
    walls: list[float]
    q: np.ndarray  # q at hydro's recorded samples over the run, shape (rows, 2)
    rk4: bool  # held to --tol
    note: str = ""
    lam_u: tuple[float, float] | None = None  # max |λ|/δ, max |u|/limit
    max_dq: float = float("nan")


def cpu_name() -> str:
    """The first CPU of /proc/cpuinfo: model name, family/model, MHz, and whether it is a virtual machine's."""
    info: dict[str, str] = {}
    for line in pathlib.Path("/proc/cpuinfo").read_text().splitlines():
        if not line.strip():
            break
        key, _, value = line.partition(":")
        info[key.strip()] = value.strip()
    vm = ", virtual machine" if "hypervisor" in info.get("flags", "").split() else ""
    return (f"{info.get('model name', platform.processor())} (family {info.get('cpu family', '?')} model "
            f"{info.get('model', '?')}, {float(info.get('cpu MHz', 'nan')):.0f} MHz{vm})")


def load_avg() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def timed(f: Callable[[], T]) -> tuple[float, T]:
    t0 = time.perf_counter()
    r = f()
    return time.perf_counter() - t0, r


def sampled(control: Callable, step: Step, x_init: tuple[float, ...], ts: float, K: int,
            every: int) -> tuple[float, np.ndarray]:
    """The scalar controller every sample, `step` between samples; (wall, q every `every` samples)."""
    w, zeta, st = [0.0] * 46, [0.0] * 27, [0.0] * 8
    x = list(x_init)
    qs = []
    t0 = time.perf_counter()
    for k in range(K + 1):
        u1, u2, _, _ = control(k * ts, *x, w, zeta, st, k == 0)
        if k % every == 0:
            qs.append(x[:2])
        if k < K:
            x = step(k * ts, x, u1, u2, ts)
    return time.perf_counter() - t0, np.array(qs)


# The `hydro run` flags --estimator nominal --clamp-alone --plant ideal as scenario keys (src/main.rs
# load_with, Scenario::set_clamp_alone), for hydro.simulate: (old line, new line or None to drop it).
RUN_FLAGS_AS_KEYS = (
    ("[acceleration.observer]", None),
    ("bandwidth_rad_s = [300.0, 300.0]", None),
    ("anti_windup = { back-calculation = { time_s = 0.05 } }", 'anti_windup = "hold"\nacceleration = "nominal"'),
    ("edge = { relaxed = { margin = 0.2 } }", 'edge = "clamp"'),
    ("enabled = true", "enabled = false"),
    ('model = "physical"', 'model = "ideal"'),
)


def with_run_flags(text: str) -> str:
    """The scenario text with RUN_FLAGS_AS_KEYS applied (each key's line must occur once)."""
    lines = text.splitlines()
    for old, new in RUN_FLAGS_AS_KEYS:
        hits = [i for i, line in enumerate(lines) if line.split("#")[0].strip() == old]
        if len(hits) != 1:
            raise ValueError(f"the scenario has {len(hits)} lines `{old}`, expected 1")
        if new is None:
            del lines[hits[0]]
        else:
            lines[hits[0]] = new
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default=str(ROOT / "crates" / "hydro-sim" / "scenarios" / "paper_2dof.toml"))
    ap.add_argument("--hydro", default=str(ROOT / "target" / "release" / "hydro"))
    ap.add_argument("--repeats", type=int, default=5, help="runs of hydro and Numba, median taken (default 5)")
    ap.add_argument("--slow-repeats", type=int, default=1, help="runs of each other peer (default 1)")
    ap.add_argument("--duration", type=float, default=None,
                    help="simulated seconds of hydro, the scalar Python and the Numba peer (default: the scenario's)")
    ap.add_argument("--numpy-duration", type=float, default=2.0, help="simulated s of the NumPy-array peer (2)")
    ap.add_argument("--ivp-duration", type=float, default=1.0, help="simulated s of each solve_ivp peer (1)")
    ap.add_argument("--ivp-methods", default="RK45", help="solve_ivp methods, comma-separated (RK45)")
    ap.add_argument("--control-duration", type=float, default=0.1, help="simulated s of python-control (0.1)")
    ap.add_argument("--rtol", type=float, default=1e-8, help="solve_ivp / python-control rtol (1e-8)")
    ap.add_argument("--tol", type=float, default=1e-9, help="max |q_peer - q_hydro| allowed for RK4 peers (1e-9 rad)")
    ap.add_argument("--quick", action="store_true",
                    help="smoke test: 0.5 s simulated (solve_ivp 0.01 s, python-control 0.005 s), 1 run each")
    ap.add_argument("--json", default=None,
                    help="also write the table (CPU, versions, and per peer its walls, median per full run, "
                         "ratio to hydro run and max|dq|) to this file, for scripts/render_benchmarks.py")
    args = ap.parse_args()
    if args.quick:
        args.duration, args.numpy_duration, args.ivp_duration, args.control_duration = 0.5, 0.5, 0.01, 0.005
        args.repeats = args.slow_repeats = 1
    scenario = pathlib.Path(args.scenario)
    s = load(scenario)
    ts, every = s["sim"]["ts_s"], s["sim"]["record_every"]
    full = args.duration if args.duration is not None else s["sim"]["duration_s"]
    if max(args.numpy_duration, args.ivp_duration, args.control_duration) > full:
        ap.error("the shorter peers' durations must not exceed --duration")
    K = round(full / ts)
    t_start = time.perf_counter()
    print(f"CPU: {cpu_name()} ({os.cpu_count()} logical CPUs), load average at start {load_avg()}")
    print(f"Python {platform.python_version()}, numpy {np.__version__}, scipy {scipy.__version__}, "
          f"numba {numba.__version__}, control {ct.__version__}; hydro {args.hydro}")
    print(f"{scenario.name}: {full:g} s simulated, Ts = {ts:g} s, q compared at hydro's every {every}th sample\n")

    rows: list[Row] = []
    loads: list[str] = []

    def add(row: Row) -> None:
        rows.append(row)
        print(f"  {row.name}: {' '.join(f'{w:.3f}' for w in row.walls)} s", flush=True)

    # hydro, the reference trajectory.
    loads.append(load_avg())
    runs = [run_hydro(args.hydro, scenario, None if args.duration is None else full) for _ in range(args.repeats)]
    rec = runs[-1][2]
    r_idx = np.arange(len(rec))
    if len(rec) != K // every + 1 or np.abs(rec[:, 0] - r_idx * every * ts).max() > 1e-9 * ts:
        raise AssertionError("hydro's recorded samples are not t = r * record_every * Ts, r = 0 .. K / record_every")
    q_hydro = rec[:, 1:]
    add(Row("hydro run (process, CSV)", full, [r[0] for r in runs], q_hydro, False))

    # hydro.simulate, in-process and without files, if the bindings are installed.
    try:
        import hydro
    except ImportError:
        print("  hydro.simulate: the bindings are not installed (pip install ./crates/hydro-py), row skipped")
    else:
        text = with_run_flags(scenario.read_text())
        if args.duration is not None:
            text = text.replace("duration_s = 20.0", f"duration_s = {full}")
        sc = hydro.Scenario.from_toml_str(text)
        loads.append(load_avg())
        sims = [timed(lambda: hydro.simulate(sc, "ppf-rise-nn")) for _ in range(args.repeats)]
        res = sims[-1][1]
        add(Row("hydro.simulate (in-process, no files)", full, [w for w, _ in sims], np.asarray(res.q), True,
                f"its own wall_s {res.wall_s:.3f} s (last run)"))

    # Scalar Python.
    loads.append(load_avg())
    py_control, py_deriv, py_dist, py_loop, x_init = make_loop(s, lambda f: f, lambda f: f)
    walls, out, lam_u = [], [], (0.0, 0.0)
    for _ in range(args.slow_repeats):
        out = [0.0] * (2 * (K // every + 1))
        wall, lam_u = timed(lambda: py_loop(K, every, [0.0] * 46, [0.0] * 27, [0.0] * 8, out))
        walls.append(wall)
    add(Row("Python, scalar math (RK4)", full, walls, np.array(out).reshape(-1, 2), True, lam_u=lam_u))
    # Scalars against small arrays on identical equations: the plant's right-hand side both ways.
    x_arr, u_arr, n_eval = np.array(x_init), np.array([0.5, -0.5]), 20000
    w_scalar, _ = timed(lambda: [py_deriv(*x_init, 0.5, -0.5, *py_dist(0.1)) for _ in range(n_eval)])
    array_peer = Peer(s)
    w_array, _ = timed(lambda: [array_peer.deriv(0.1, x_arr, u_arr) for _ in range(n_eval)])
    rhs_note = (f"plant right-hand side, one evaluation (the same equations): scalar math "
                f"{w_scalar / n_eval * 1e6:.1f} µs, NumPy arrays (numpy_peer.Peer.deriv) "
                f"{w_array / n_eval * 1e6:.1f} µs")
    print(f"  {rhs_note}")

    # NumPy arrays: numpy_peer.py's Peer through scipy_peer.simulate (bit-identical to Peer.run).
    loads.append(load_avg())
    walls, q = [], np.empty((0, 2))
    for _ in range(args.slow_repeats):
        r = simulate(Peer(s), args.numpy_duration, rk4_step)
        walls.append(r.wall)
        q = r.q[::every]
    add(Row("NumPy arrays, numpy_peer.py (RK4)", args.numpy_duration, walls, q, True, "complex-step α̇2"))

    # Numba: the first call compiles (timed apart), then --repeats full runs.
    loads.append(load_avg())
    t0 = time.perf_counter()
    _, _, _, nb_loop, _ = make_loop(s, numba.njit(inline="always", cache=False), numba.njit(cache=False))
    nb_loop(1, 1, np.zeros(46), np.zeros(27), np.zeros(8), np.zeros(4))
    compile_s = time.perf_counter() - t0
    walls, q_nb, nb_lam_u = [], np.empty(0), (0.0, 0.0)
    for _ in range(args.repeats):
        q_nb = np.zeros(2 * (K // every + 1))
        wall, nb_lam_u = timed(lambda: nb_loop(K, every, np.zeros(46), np.zeros(27), np.zeros(8), q_nb))
        walls.append(wall)
    add(Row("Numba @njit port (RK4)", full, walls, q_nb.reshape(-1, 2), True,
            f"JIT compile {compile_s:.1f} s, not in the wall", nb_lam_u))

    def rhs(t: float, x: np.ndarray, u1: float, u2: float) -> np.ndarray:
        return np.array(py_deriv(*x.tolist(), u1, u2, *py_dist(t)))

    # SciPy solve_ivp, one call per sample.
    def per_sample_row(name: str, step: Callable[..., list], duration: float) -> None:
        """A peer that integrates once per sample period with u held (`step`),
        the scalar-Python controller at every sample, --slow-repeats runs over
        `duration` (extrapolated to the full run)."""
        loads.append(load_avg())
        walls, q = [], np.empty((0, 2))
        for _ in range(args.slow_repeats):
            wall, q = sampled(py_control, step, x_init, ts, round(duration / ts), every)
            walls.append(wall)
        add(Row(name, duration, walls, q, False, f"rtol {args.rtol:g}"))

    for method in args.ivp_methods.split(","):
        def ivp_step(t: float, x: list, u1: float, u2: float, h: float, method: str = method) -> list:
            sol = solve_ivp(rhs, (t, t + h), x, method=method, args=(u1, u2), rtol=args.rtol, atol=ATOL)
            if not sol.success:
                raise RuntimeError(f"solve_ivp {method} failed at t = {t}: {sol.message}")
            return sol.y[:, -1].tolist()

        per_sample_row(f"SciPy solve_ivp {method} per sample", ivp_step, args.ivp_duration)

    # python-control, one input_output_response per sample.
    plant = ct.nlsys(lambda t, x, u, params: rhs(t, x, u[0], u[1]), None, inputs=2, states=8, outputs=8,
                     name="plant")

    def control_step(t: float, x: list, u1: float, u2: float, h: float) -> list:
        resp = ct.input_output_response(plant, T=np.array([t, t + h]), U=np.array([[u1, u1], [u2, u2]]), X0=x,
                                        solve_ivp_method="RK45",
                                        solve_ivp_kwargs={"rtol": args.rtol, "atol": ATOL})
        return resp.states[:, -1].tolist()

    per_sample_row("python-control RK45 per sample", control_step, args.control_duration)

    # The table.
    hydro_wall = statistics.median(rows[0].walls)
    in_process = [statistics.median(row.walls) for row in rows if row.name.startswith("hydro.simulate")]
    print(f"\n{'peer':<37} {'sim s':>6} {'runs':>4} {'median s':>9} {f'per {full:g} s':>11} "
          f"{'/hydro run':>10} {'/simulate':>9} {'max|dq| rad':>11}  load at start, notes")
    ok = True
    for row, ld in zip(rows, loads):
        med = statistics.median(row.walls)
        per_full = med * full / row.duration
        extrap = "*" if row.duration < full else " "
        n = len(row.q)
        row.max_dq = float(np.abs(row.q - q_hydro[:n]).max()) if row is not rows[0] else 0.0
        notes = [f"load {ld}"] + ([row.note] if row.note else [])
        if row.lam_u is not None:
            notes.append(f"max|λ|/δ {row.lam_u[0]:.3f}, max|u|/limit {row.lam_u[1]:.3f}")
            if max(row.lam_u) >= 1:
                ok = False
                notes.append("FAIL: outside the region where the peer's law is --clamp-alone's")
        if row.rk4 and not row.max_dq <= args.tol:
            ok = False
            notes.append(f"FAIL: above {args.tol:g} rad")
        dq = "reference" if row is rows[0] else f"{row.max_dq:.2e}"
        ratio2 = f"{per_full / in_process[0]:>9.2f}" if in_process else f"{'-':>9}"
        print(f"{row.name:<37} {row.duration:>6g} {len(row.walls):>4} {med:>9.3f} {per_full:>10.3f}{extrap} "
              f"{per_full / hydro_wall:>10.2f} {ratio2} {dq:>11}  {'; '.join(notes)}")
    print(f"* extrapolated linearly from the peer's shorter run; /hydro run: the peer's median per {full:g} s over "
          f"the median wall of `hydro run` ({hydro_wall:.3f} s, process start-up and CSV output included), i.e. how "
          f"many times faster hydro is; /simulate: the same over hydro.simulate's median (in-process, no files)")
    print(f"max|dq|: max over joints and hydro's recorded samples of |q_peer - q_hydro|; RK4 peers held to "
          f"{args.tol:g} rad")
    print(rhs_note)
    print(f"load average at end {load_avg()}; whole script {time.perf_counter() - t_start:.0f} s; "
          f"{'all checks passed' if ok else 'A CHECK FAILED'}")
    if args.json:
        table = [{"name": row.name, "simulated_s": row.duration, "walls_s": row.walls,
                  "median_s": statistics.median(row.walls),
                  "per_full_s": statistics.median(row.walls) * full / row.duration,
                  "extrapolated": row.duration < full,
                  "over_hydro_run": statistics.median(row.walls) * full / row.duration / hydro_wall,
                  "max_dq_rad": row.max_dq, "rk4": row.rk4, "note": row.note} for row in rows]
        pathlib.Path(args.json).write_text(json.dumps({
            "cpu": cpu_name(), "logical_cpus": os.cpu_count(), "python": platform.python_version(),
            "numpy": np.__version__, "scipy": scipy.__version__, "numba": numba.__version__,
            "control": ct.__version__, "full_s": full, "tol_rad": args.tol, "checks_passed": ok,
            "plant_rhs": rhs_note, "rows": table}, indent=1))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
