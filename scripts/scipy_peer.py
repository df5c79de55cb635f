#!/usr/bin/env python3
"""The closed loop with SciPy's `solve_ivp` (and python-control) as the plant integrator.

Issue 5 asks what a Python user's general-purpose ODE tools cost on this
loop. This script reuses the plant and the PPF-RISE-NN controller of
`numpy_peer.py` unchanged and replaces only the plant step between two
samples: instead of one RK4 step at dt = Ts it calls
`scipy.integrate.solve_ivp` once per sample period (zero-order hold: the
valve command u_k is held over [t_k, t_k + Ts), the controller runs at
every t_k), with each requested method (RK45, DOP853, LSODA by default).
It then times, on the same machine and in the same process run:

- each `solve_ivp` method over `--duration` (default 0.2 s = 2000 samples);
- the NumPy RK4 peer over the same duration (also the accuracy reference);
- python-control (`control.input_output_response` of a `NonlinearIOSystem`
  plant, one call per sample) over `--control-duration`, if `control` is
  installed: python-control cannot interconnect a continuous plant with a
  discrete controller (the script shows the error it raises), so a
  sampled loop must call it once per sample like `solve_ivp`;
- `hydro run` (the release binary) over `--duration` and over the
  scenario's full duration (20 s); ratios are taken against the full run,
  whose wall per simulated second is not dominated by process start-up;
  and, over the full duration, `hydro run --adaptive-rtol` at the same
  rtol (hydro's own Dormand-Prince 5(4) per sample period, the Rust
  counterpart of `solve_ivp` RK45).

Walls are extrapolated linearly to the scenario's duration. The default
tolerances are hydro's own for its adaptive reference mode
(`hydro run --adaptive-rtol`): atol = 1e-12 rad, 1e-12 rad/s, 1e-3 Pa,
with rtol = 1e-8 here.

Needs numpy and scipy (optionally control); not part of CI:
    python3 -m venv /tmp/scipyenv
    /tmp/scipyenv/bin/pip install numpy scipy control

Usage:
    /tmp/scipyenv/bin/python scripts/scipy_peer.py [--duration 0.2]
        [--control-duration 0.02] [--methods RK45,DOP853,LSODA]
        [--rtol 1e-8] [--hydro target/release/hydro]
"""
from __future__ import annotations

import argparse
import json
import pathlib
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from numpy_peer import ROOT, Peer, load  # noqa: E402

# hydro's absolute tolerances for its adaptive mode (crates/hydro-sim/src/run.rs): q, dq, p1, p2.
ATOL = np.array([1e-12] * 4 + [1e-3] * 4)

# A plant step: (peer, t, x, u, h) -> (x(t + h) with u held, right-hand-side evaluations used).
Stepper = Callable[[Peer, float, np.ndarray, np.ndarray, float], tuple[np.ndarray, int]]


def rk4_step(peer: Peer, t: float, x: np.ndarray, u: np.ndarray, h: float) -> tuple[np.ndarray, int]:
    """The NumPy peer's step, term for term: one RK4 step at dt = Ts."""
    k1 = peer.deriv(t, x, u)
    k2 = peer.deriv(t + h / 2, x + h / 2 * k1, u)
    k3 = peer.deriv(t + h / 2, x + h / 2 * k2, u)
    k4 = peer.deriv(t + h, x + h * k3, u)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4), 4


def ivp_stepper(method: str, rtol: float) -> Stepper:
    """One `solve_ivp` call over [t, t + h] with u held (zero-order hold)."""

    def step(peer: Peer, t: float, x: np.ndarray, u: np.ndarray, h: float) -> tuple[np.ndarray, int]:
        sol = solve_ivp(peer.deriv, (t, t + h), x, method=method, args=(u,), rtol=rtol, atol=ATOL)
        if not sol.success:
            raise RuntimeError(f"solve_ivp {method} failed at t = {t}: {sol.message}")
        return sol.y[:, -1], sol.nfev

    return step


def control_stepper(peer: Peer, rtol: float) -> Stepper:
    """One `control.input_output_response` call per sample period on a NonlinearIOSystem plant."""
    import control as ct

    plant = ct.nlsys(lambda t, x, u, params: peer.deriv(t, x, u), None, inputs=2, states=8, outputs=8, name="plant")

    def step(_: Peer, t: float, x: np.ndarray, u: np.ndarray, h: float) -> tuple[np.ndarray, int]:
        resp = ct.input_output_response(plant, T=np.array([t, t + h]), U=np.column_stack([u, u]), X0=x,
                                        solve_ivp_method="RK45", solve_ivp_kwargs={"rtol": rtol, "atol": ATOL})
        return resp.states[:, -1], 0  # python-control does not report its evaluations

    return step


@dataclass
class Run:
    wall: float
    plant_wall: float  # the part of wall spent in the plant steps
    q: np.ndarray  # q at every sample, shape (K + 1, 2)
    max_e: np.ndarray
    nfev: int


def simulate(peer: Peer, duration: float, step: Stepper) -> Run:
    """`Peer.run`'s sampled loop (same initial state, controller call and ZOH) with a pluggable plant step."""
    s = peer.s
    ts = s["sim"]["ts_s"]
    K = round(duration / ts)
    q0 = np.array(s["initial"]["q_rad"])
    p2 = np.array(s["initial"]["p2_pa"])
    _, ja0 = peer.hy.xa_ja(q0)
    p1 = ((peer.arm.G(q0) + peer.sine(peer.tau1, 0.0)) / ja0 + peer.hy.A2 * p2) / peer.hy.A1
    x = np.concatenate([q0, np.array(s["initial"]["dq_rad_s"], float), p1, p2])
    st = {"rise1": np.zeros(2), "rise2": np.zeros(2), "w": [np.zeros(len(c)) for c in peer.centres],
          "z2_0": None, "z3_0": None}
    qs = np.empty((K + 1, 2))
    nfev = 0
    plant_wall = 0.0
    t0 = time.perf_counter()
    for k in range(K + 1):
        t = k * ts
        u = peer.update(st, (x[0:2], x[2:4], x[4:6], x[6:8]), t, ts)
        qs[k] = x[0:2]
        if k < K:
            t1 = time.perf_counter()
            x, n = step(peer, t, x, u, ts)
            plant_wall += time.perf_counter() - t1
            nfev += n
    wall = time.perf_counter() - t0
    ref = np.array([peer.ref(k * ts)[0] for k in range(K + 1)])
    return Run(wall, plant_wall, qs, np.abs(qs - ref).max(0), nfev)


def control_mixed_timebase_error(ts: float) -> str:
    """What python-control says when asked to close a continuous plant with a discrete controller."""
    import control as ct

    plant = ct.nlsys(lambda t, x, u, params: -x + u, None, inputs=1, states=1, outputs=1, name="p")
    ctrl = ct.nlsys(lambda t, x, u, params: x, lambda t, x, u, params: -u, inputs=1, states=1, outputs=1,
                    dt=ts, name="c")
    try:
        ct.feedback(plant, ctrl)
    except ValueError as err:
        return f"{type(err).__name__}: {err}"
    return "no error (python-control accepted the mixed timebase)"


@dataclass
class Row:
    method: str
    duration: float
    wall: float
    plant_wall: float | None = None
    nfev: int | None = None
    max_e: np.ndarray | None = None
    max_dq: np.ndarray | None = None  # max |q - q_numpy_rk4| per joint


def run_hydro(binary: str, scenario: pathlib.Path, duration: float | None,
              extra: tuple[str, ...] = ()) -> tuple[float, np.ndarray, np.ndarray]:
    """Wall of the `hydro run` process, its max|e| per joint and its recorded (t, q_1, q_2) rows.

    duration None keeps the scenario's; otherwise the scenario is rewritten the way numpy_peer.py does.
    extra: further `hydro run` arguments.
    """
    with tempfile.TemporaryDirectory() as tmp:
        scen = scenario
        if duration is not None:
            text = scenario.read_text()
            if "duration_s = 20.0" not in text:
                raise ValueError(f"{scenario} has no 'duration_s = 20.0' line to rewrite")
            scen = pathlib.Path(tmp) / "scenario.toml"
            scen.write_text(text.replace("duration_s = 20.0", f"duration_s = {duration}"))
        t0 = time.perf_counter()
        # The peer's law and plant (numpy_peer.py): the nominal-model α̇2, the clamp, the ideal plant.
        subprocess.run([binary, "run", "--scenario", str(scen), "--controller", "ppf-rise-nn",
                        "--estimator", "nominal", "--clamp-alone", "--plant", "ideal", "--out", tmp, *extra],
                       check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        wall = time.perf_counter() - t0
        out = pathlib.Path(tmp)
        joints = json.loads((out / "metrics.json").read_text())["controllers"]["ppf-rise-nn"]["joints"]
        rec = np.genfromtxt(out / "ppf-rise-nn.csv", delimiter=",", names=True)
    return wall, np.array([j["max_abs_e"] for j in joints]), np.column_stack([rec["t"], rec["q_1"], rec["q_2"]])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default=str(ROOT / "scenarios" / "paper_2dof.toml"))
    ap.add_argument("--duration", type=float, default=0.2,
                    help="simulated seconds for solve_ivp, the RK4 peer and the short hydro run (default 0.2)")
    ap.add_argument("--control-duration", type=float, default=0.02,
                    help="simulated seconds for python-control, 0 to skip (default 0.02)")
    ap.add_argument("--methods", default="RK45,DOP853,LSODA", help="solve_ivp methods, comma-separated")
    ap.add_argument("--rtol", type=float, default=1e-8, help="relative tolerance (default 1e-8)")
    ap.add_argument("--hydro", default=str(ROOT / "target" / "release" / "hydro"))
    args = ap.parse_args()
    scenario = pathlib.Path(args.scenario)
    s = load(scenario)
    full = s["sim"]["duration_s"]
    ts = s["sim"]["ts_s"]
    peer = Peer(s)

    # The NumPy peer itself (Peer.run), timed, and the same loop through simulate() for the q trace and
    # the plant/controller split; the two must agree to the bit.
    t0 = time.perf_counter()
    peer_metrics = Peer(s).run(args.duration)
    peer_wall = time.perf_counter() - t0
    ref = simulate(peer, args.duration, rk4_step)
    if not np.array_equal(ref.max_e, peer_metrics["max_abs_e"]):
        raise AssertionError("simulate() with RK4 does not reproduce Peer.run")
    rows = [Row("numpy RK4 (dt = Ts)", args.duration, ref.wall, ref.plant_wall, ref.nfev, ref.max_e)]
    for method in args.methods.split(","):
        r = simulate(peer, args.duration, ivp_stepper(method, args.rtol))
        rows.append(Row(f"solve_ivp {method}", args.duration, r.wall, r.plant_wall, r.nfev, r.max_e,
                        np.abs(r.q - ref.q).max(0)))
    note = ""
    if args.control_duration > 0:
        try:
            note = control_mixed_timebase_error(ts)
        except ImportError:
            note = "not installed, skipped"
        else:
            r = simulate(peer, args.control_duration, control_stepper(peer, args.rtol))
            dq = np.abs(r.q - ref.q[: len(r.q)]).max(0)
            rows.append(Row("python-control RK45", args.control_duration, r.wall, r.plant_wall, None, r.max_e, dq))
    wall, max_e, rec = run_hydro(args.hydro, scenario, args.duration)
    every = s["sim"]["record_every"]
    rows.append(Row("hydro run (process)", args.duration, wall, None, None, max_e,
                    np.abs(rec[:, 1:] - ref.q[::every]).max(0)))
    hydro_full, _, _ = run_hydro(args.hydro, scenario, None)
    rows.append(Row("hydro run (process)", full, hydro_full))
    wall, _, _ = run_hydro(args.hydro, scenario, None, ("--adaptive-rtol", f"{args.rtol:g}"))
    rows.append(Row("hydro run adaptive DP45", full, wall))
    hydro_per_s = hydro_full / full

    print(f"Ts = {ts:g} s, zero-order hold; solve_ivp/python-control: one call per sample, rtol = {args.rtol:g}, "
          "atol = 1e-12 rad, 1e-12 rad/s, 1e-3 Pa")
    print(f"{'method':<24} {'sim s':>6} {'wall s':>9} {'wall/sim s':>11} {f'{full:g} s extrap.':>12} "
          f"{'x hydro':>8} {'plant %':>8} {'fev/sample':>10}")
    for row in rows:
        per_s = row.wall / row.duration
        plant = f"{100 * row.plant_wall / row.wall:.0f}" if row.plant_wall is not None else "-"
        fev = f"{row.nfev / round(row.duration / ts):.1f}" if row.nfev is not None else "-"
        print(f"{row.method:<24} {row.duration:>6g} {row.wall:>9.3f} {per_s:>11.3f} {per_s * full:>12.1f} "
              f"{per_s / hydro_per_s:>8.0f} {plant:>8} {fev:>10}")
    print(f"x hydro: wall per simulated second over hydro's full {full:g} s run ({hydro_per_s * 1e3:.2f} ms per s)")
    print("plant %: share of the wall in the plant steps (the rest is the NumPy controller, the same in every row)")
    print(f"Peer.run itself over {args.duration:g} s: {peer_wall:.3f} s wall (bit-identical max|e| to the RK4 row)")
    print(f"python-control feedback(continuous plant, discrete controller): {note}")
    print("\naccuracy over each short run: max|e| per joint (rad); max|q - q_numpy_rk4| per joint (rad)")
    for row in rows:
        if row.max_e is None:
            continue
        dq = "reference" if row.max_dq is None else f"{row.max_dq[0]:.2e} {row.max_dq[1]:.2e}"
        print(f"{row.method:<24} {row.duration:>6g}  max|e| {row.max_e[0]:.9e} {row.max_e[1]:.9e}  max|dq| {dq}")
    print(f"(hydro's max|dq| is over its {1 / (every * ts):g} Hz record)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
