#!/usr/bin/env python3
"""A NumPy peer of `hydro run --scenario paper --controller ppf-rise-nn`.

The closed loop the way a Python user would write it today: the 2-DOF
hydraulic arm of SPEC.md section 1 and the PPF-RISE-NN controller of
section 2, written from the specification with NumPy, a 10 kHz sampled
controller with zero-order hold and RK4 at dt = Ts, read from the same
scenario file. It doubles as an independent cross-check of hydro: the
time derivative of the virtual control, alpha2_dot, is computed here by
complex-step differentiation of alpha2 along the closed-loop direction
(exact to rounding), not by hydro's analytic chain rule.

It implements the first version's law: the nominal-model acceleration
inside alpha2_dot and SPEC.md 2.6's clamp at the envelope's edge, without
the supervisor, on the paper's plant (8) (constant bulk modulus, no
relief valves or end stops). hydro is therefore run with `--estimator
nominal --clamp-alone --plant ideal`, the same equations (its default adds
the acceleration observer, the edge parts of issues 10 and 11 and the
physical plant of issue 12).

Usage:
    python scripts/numpy_peer.py [--duration 20] [--hydro target/release/hydro]

Prints the peer's metrics, hydro's, their relative difference, both wall
times and the ratio (both measured in this run, on this machine).
"""
from __future__ import annotations

import argparse
import json
import math
import pathlib
import subprocess
import sys
import tempfile
import time

try:
    import tomllib
except ModuleNotFoundError:  # Python < 3.11
    import tomli as tomllib  # type: ignore

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent


def load(path: pathlib.Path) -> dict:
    with open(path, "rb") as f:
        return tomllib.load(f)


class Arm:
    """2-link planar arm (65)-(70), complex-safe (for the complex step)."""

    def __init__(self, a: dict, factor: float = 1.0):
        self.L1, self.L2 = a["link_length_m"]
        self.Lc1, self.Lc2 = a["com_distance_m"]
        self.m1, self.m2 = (factor * m for m in a["mass_kg"])
        self.I1, self.I2 = (factor * i for i in a["inertia_kgm2"])
        self.mL = factor * a["payload_kg"]
        self.g = a["gravity_mps2"]
        fr = a["friction"]
        self.a1 = factor * np.array(fr["alpha1"])
        self.a2 = factor * np.array(fr["alpha2"])
        self.a3 = factor * np.array(fr["alpha3"])
        self.b1, self.b2, self.b3 = (np.array(fr[k]) for k in ("beta1", "beta2", "beta3"))

    def M(self, q):
        c2 = np.cos(q[1])
        m11 = (self.I1 + self.I2 + self.m1 * self.Lc1**2
               + self.m2 * (self.L1**2 + self.Lc2**2 + 2 * self.L1 * self.Lc2 * c2)
               + self.mL * (self.L1**2 + self.L2**2 + 2 * self.L1 * self.L2 * c2))
        m12 = self.I2 + self.m2 * (self.Lc2**2 + self.L1 * self.Lc2 * c2) + self.mL * (self.L2**2 + self.L1 * self.L2 * c2)
        m22 = self.I2 + self.m2 * self.Lc2**2 + self.mL * self.L2**2
        return np.array([[m11, m12], [m12, m22]])

    def Cdq(self, q, dq):
        h = (self.m2 * self.L1 * self.Lc2 + self.mL * self.L1 * self.L2) * np.sin(q[1])
        return np.array([-h * dq[1] * dq[0] - h * (dq[0] + dq[1]) * dq[1], h * dq[0] * dq[0]])

    def G(self, q):
        g2 = (self.m2 * self.Lc2 + self.mL * self.L2) * self.g * np.cos(q[0] + q[1])
        return np.array([(self.m1 * self.Lc1 + self.m2 * self.L1 + self.mL * self.L1) * self.g * np.cos(q[0]) + g2, g2])

    def Tf(self, dq):
        return (self.a1 * (np.tanh(self.b1 * dq) - np.tanh(self.b2 * dq))
                + self.a2 * np.tanh(self.b3 * dq) + self.a3 * dq)

    def inv(self, q, dq, ddq):
        return self.M(q) @ ddq + self.Cdq(q, dq) + self.G(q) + self.Tf(dq)


def solve2(M, b):
    det = M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0]
    return np.array([(M[1, 1] * b[0] - M[0, 1] * b[1]) / det, (M[0, 0] * b[1] - M[1, 0] * b[0]) / det])


class Hydraulics:
    def __init__(self, h: dict):
        sup = h["supply"]
        self.be, self.ps, self.pr = sup["bulk_modulus_pa"], sup["supply_pressure_pa"], sup["return_pressure_pa"]
        j1, j2 = h["joints"]
        assert "cylinder" in j1["actuator"] and j2["actuator"] == "rotary"
        cyl = j1["actuator"]["cylinder"]
        self.d1, self.d2, self.d0, self.th0 = cyl["d1_m"], cyl["d2_m"], cyl["d0_m"], cyl["theta0_rad"]
        self.A1 = np.array([j1["area_1"], j2["area_1"]])  # a rotary actuator's area is its displacement
        self.A2 = np.array([j1["area_2"], j2["area_2"]])
        self.V01 = np.array([j1["dead_volume_1_m3"], j2["dead_volume_1_m3"]])
        self.V02 = np.array([j1["dead_volume_2_m3"], j2["dead_volume_2_m3"]])
        self.Ct = np.array([j1["leakage"], j2["leakage"]])
        self.kt = np.array([j1["valve_gain"], j2["valve_gain"]])

    def xa_ja(self, q):
        ang = q[0] + self.th0
        ell = np.sqrt(self.d1**2 + self.d2**2 - 2 * self.d1 * self.d2 * np.cos(ang))
        return np.array([ell - self.d0, q[1]]), np.array([self.d1 * self.d2 * np.sin(ang) / ell, 1.0 + 0 * q[1]])

    def volumes(self, q):
        xa, _ = self.xa_ja(q)
        return self.V01 + self.A1 * xa, self.V02 - self.A2 * xa


def ssqrt(x):
    return np.sign(x) * np.sqrt(np.abs(x))


class Peer:
    def __init__(self, s: dict):
        self.s = s
        self.arm = Arm(s["arm"])
        self.nom = Arm(s["arm"], s["nominal"]["factor"])
        self.hy = Hydraulics(s["hydraulics"])
        g = s["gains"]
        self.k1, self.k2, self.k3 = (np.array(g[k]) for k in ("k1", "k2", "k3"))
        self.ksr = np.array(g["ks"]) + np.array(g["kr1"])
        self.kr2, self.beta1, self.beta2 = (np.array(g[k]) for k in ("kr2", "beta1", "beta2"))
        p = s["ppf"]
        self.mu0, self.muinf, self.kappa = p["mu0"], p["mu_inf"], p["kappa"]
        self.dlo, self.dup = np.array(p["delta_low"]), np.array(p["delta_up"])
        r = s["rbf"]
        self.gamma, self.wmin, self.wmax, self.wdm = (np.array(r[k]) for k in ("gamma", "w_min", "w_max", "w_dot_max"))
        self.centres, self.widths = [], []
        for j in r["grid"]:
            c, hs = np.array(j["centre"]), np.array(j["half_span"])
            nodes = [c + np.array([a, b, d]) * hs for a in (-1, 0, 1) for b in (-1, 0, 1) for d in (-1, 0, 1)
                     if not (j["drop_corners"] and a and b and d)]
            self.centres.append(np.array(nodes))
            self.widths.append(hs.mean())
        self.limit = np.array(s["valve_limit_v"])
        t = s["trajectory"]
        self.A, self.W, self.P, self.O = (np.array(t[k]) for k in ("amplitude", "omega_rad_s", "phase_rad", "offset"))
        d = s["disturbance"]
        self.tau1 = [np.array(d["tau1"][k]) for k in ("amplitude", "omega_rad_s", "phase_rad", "offset")]
        self.tau2 = [np.array(d["tau2"][k]) for k in ("amplitude", "omega_rad_s", "phase_rad", "offset")]

    # --- signals -----------------------------------------------------------
    def ref(self, t):
        arg = self.W * t + self.P
        s, c = np.sin(arg), np.cos(arg)
        return (self.A * s + self.O, self.A * self.W * c, -self.A * self.W**2 * s, -self.A * self.W**3 * c)

    @staticmethod
    def sine(p, t):
        a, w, ph, off = p
        return a * np.sin(w * t + ph) + off

    def mu(self, t):
        return (self.mu0 - self.muinf) * np.exp(-self.kappa * t) + self.muinf

    # --- plant (SPEC.md 1) --------------------------------------------------
    def deriv(self, t, x, u):
        q, dq, p1, p2 = x[0:2], x[2:4], x[4:6], x[6:8]
        hy = self.hy
        _, ja = hy.xa_ja(q)
        torque = ja * (hy.A1 * p1 - hy.A2 * p2) - self.sine(self.tau1, t)
        ddq = solve2(self.arm.M(q), torque - self.arm.Cdq(q, dq) - self.arm.G(q) - self.arm.Tf(dq))
        v1, v2 = hy.volumes(q)
        pos = u >= 0
        q1 = hy.kt * u * np.where(pos, ssqrt(hy.ps - p1), ssqrt(p1 - hy.pr))
        q2 = hy.kt * u * np.where(pos, ssqrt(p2 - hy.pr), ssqrt(hy.ps - p2))
        dxa = ja * dq
        leak = hy.Ct * (p1 - p2)
        dist = self.sine(self.tau2, t) / (hy.A1 + hy.A2)
        dp1 = hy.be / v1 * (q1 - hy.A1 * dxa - leak) + dist
        dp2 = hy.be / v2 * (-q2 + hy.A2 * dxa + leak) - dist
        return np.concatenate([dq, ddq, dp1, dp2])

    # --- controller (SPEC.md 2) ---------------------------------------------
    def activations(self, i, chi):
        d = chi[None, :] - self.centres[i]
        return np.exp(-(d * d).sum(1) / (2 * self.widths[i] ** 2))

    def z_terms(self, q, dq, t):
        """z1, z2 (complex-safe) from (20)-(24): the alpha2 ingredients that depend on q, dq, t."""
        qd, dqd, _, _ = self.ref(t)
        e, de = q - qd, dq - dqd
        mu = self.mu(t)
        dmu = -self.kappa * (self.mu0 - self.muinf) * np.exp(-self.kappa * t)
        lam = e / mu
        z1 = 0.5 * np.log((lam + self.dlo) / (self.dup - lam)) - 0.5 * np.log(self.dlo / self.dup)
        rho = (1.0 / (2 * mu)) * (1.0 / (lam + self.dlo) - 1.0 / (lam - self.dup))
        dz1 = rho * (de - e * dmu / mu)
        z2 = dz1 + self.k1 * z1
        return z1, z2, rho

    def alpha2(self, q, dq, t, rise1, w, z2_0):
        qd, dqd, ddqd, dddqd = self.ref(t)
        _, z2, rho = self.z_terms(q, dq, t)
        B = self.nom.inv(qd, dqd, ddqd)
        dhat = np.array([w[i] @ self.activations(i, np.array([qd[i], dqd[i], ddqd[i]])) for i in range(2)])
        S = rho * (B - dhat) - self.ksr * (z2 - z2_0) - rise1
        _, ja = self.hy.xa_ja(q)
        return S / (rho * ja)

    def update(self, st, y, t, dt):
        q, dq, p1, p2 = y
        hy = self.hy
        qd, dqd, ddqd, dddqd = self.ref(t)
        x3 = hy.A1 * p1 - hy.A2 * p2
        _, ja = hy.xa_ja(q)
        ddq_hat = solve2(self.nom.M(q), ja * x3 - self.nom.Cdq(q, dq) - self.nom.G(q) - self.nom.Tf(dq))
        z1, z2, rho = self.z_terms(q, dq, t)
        if st["z2_0"] is None:
            st["z2_0"] = z2.copy()
        # weight rate (34)-(36)
        wrate = []
        for i in range(2):
            h = self.activations(i, np.array([qd[i], dqd[i], ddqd[i]]))
            zeta = self.gamma[i] * h * z2[i]
            w = st["w"][i]
            zeta[(w >= self.wmax[i]) & (zeta > 0)] = 0.0
            zeta[(w <= self.wmin[i]) & (zeta < 0)] = 0.0
            n = np.linalg.norm(zeta)
            if n > self.wdm[i]:
                zeta *= self.wdm[i] / n
            wrate.append(zeta)
        rise1_rate = self.ksr * self.k2 * z2 + self.beta1 * np.sign(z2)
        a2 = self.alpha2(q, dq, t, st["rise1"], st["w"], st["z2_0"])
        # alpha2_dot by complex step along (dq, ddq_hat, 1, rise1_rate, wrate)
        hc = 1e-30
        a2c = self.alpha2(q + 1j * hc * dq, dq + 1j * hc * ddq_hat, t + 1j * hc,
                          st["rise1"] + 1j * hc * rise1_rate,
                          [st["w"][i] + 1j * hc * wrate[i] for i in range(2)], st["z2_0"])
        a2dot = a2c.imag / hc
        z3 = x3 - a2
        if st["z3_0"] is None:
            st["z3_0"] = z3.copy()
        v1, v2 = hy.volumes(q)
        be = hy.be
        phi2 = be * ja * (hy.A1**2 / v1 + hy.A2**2 / v2) * dq
        phi3 = be * hy.Ct * (hy.A1 / v1 + hy.A2 / v2) * (p1 - p2)
        num = a2dot + phi2 + phi3 - self.k3 * z3 - self.kr2 * (z3 - st["z3_0"]) - st["rise2"]
        root = lambda x: np.sqrt(np.maximum(x, 1.0))
        pos = num >= 0
        r1 = np.where(pos, root(hy.ps - p1), root(p1 - hy.pr))
        r2 = np.where(pos, root(p2 - hy.pr), root(hy.ps - p2))
        phi1 = be * hy.kt * (hy.A1 * r1 / v1 + hy.A2 * r2 / v2)
        u = np.clip(num / phi1, -self.limit, self.limit)
        # advance (forward Euler), clamp weights
        st["rise1"] = st["rise1"] + dt * rise1_rate
        st["rise2"] = st["rise2"] + dt * (self.kr2 * self.k3 * z3 + self.beta2 * np.sign(z3))
        st["w"] = [np.clip(st["w"][i] + dt * wrate[i], self.wmin[i], self.wmax[i]) for i in range(2)]
        return u

    def run(self, duration=None):
        s = self.s
        ts = s["sim"]["ts_s"]
        T = duration if duration is not None else s["sim"]["duration_s"]
        K = int(round(T / ts))
        q0 = np.array(s["initial"]["q_rad"])
        p2 = np.array(s["initial"]["p2_pa"])
        hy = self.hy
        _, ja0 = hy.xa_ja(q0)
        torque = self.arm.G(q0) + self.sine(self.tau1, 0.0)
        p1 = (torque / ja0 + hy.A2 * p2) / hy.A1
        x = np.concatenate([q0, np.array(s["initial"]["dq_rad_s"], float), p1, p2])
        st = {"rise1": np.zeros(2), "rise2": np.zeros(2), "w": [np.zeros(len(c)) for c in self.centres],
              "z2_0": None, "z3_0": None}
        max_e = np.zeros(2)
        max_e_late = np.zeros(2)
        sum_e2_late = np.zeros(2)
        n_late = 0
        for k in range(K + 1):
            t = k * ts
            y = (x[0:2], x[2:4], x[4:6], x[6:8])
            u = self.update(st, y, t, ts)
            e = x[0:2] - self.ref(t)[0]
            max_e = np.maximum(max_e, np.abs(e))
            if t >= T / 2 - 1e-9 * ts:
                max_e_late = np.maximum(max_e_late, np.abs(e))
                sum_e2_late += e * e
                n_late += 1
            if k == K:
                break
            k1 = self.deriv(t, x, u)
            k2 = self.deriv(t + ts / 2, x + ts / 2 * k1, u)
            k3 = self.deriv(t + ts / 2, x + ts / 2 * k2, u)
            k4 = self.deriv(t + ts, x + ts * k3, u)
            x = x + ts / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return {"max_abs_e": max_e, "max_abs_e_late": max_e_late, "rms_e_late": np.sqrt(sum_e2_late / n_late)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default=str(ROOT / "scenarios" / "paper_2dof.toml"))
    ap.add_argument("--duration", type=float, default=None, help="seconds of simulated time (default: the scenario's)")
    ap.add_argument("--hydro", default=str(ROOT / "target" / "release" / "hydro"))
    args = ap.parse_args()
    s = load(pathlib.Path(args.scenario))
    scen = pathlib.Path(args.scenario)
    if args.duration is not None:
        s["sim"]["duration_s"] = args.duration
        import tomllib as _  # noqa: F401  (written back below for hydro)
    with tempfile.TemporaryDirectory() as tmp:
        if args.duration is not None:
            text = scen.read_text().replace("duration_s = 20.0", f"duration_s = {args.duration}")
            scen = pathlib.Path(tmp) / "scenario.toml"
            scen.write_text(text)
        t0 = time.perf_counter()
        subprocess.run([args.hydro, "run", "--scenario", str(scen), "--controller", "ppf-rise-nn",
                        "--estimator", "nominal", "--clamp-alone", "--plant", "ideal", "--out", tmp],
                       check=True, stdout=subprocess.DEVNULL)
        hydro_wall = time.perf_counter() - t0
        hm = json.loads((pathlib.Path(tmp) / "metrics.json").read_text())["controllers"]["ppf-rise-nn"]["joints"]
    t0 = time.perf_counter()
    pm = Peer(s).run()
    peer_wall = time.perf_counter() - t0
    print(f"{'metric':<16} {'joint':>5} {'numpy peer':>12} {'hydro':>12} {'rel. diff':>10}")
    worst = 0.0
    for key in ("max_abs_e", "max_abs_e_late", "rms_e_late"):
        for j in range(2):
            a, b = pm[key][j], hm[j][key]
            d = abs(a / b - 1)
            worst = max(worst, d) if key != "rms_e_late" else worst
            print(f"{key:<16} {j + 1:>5} {a:>12.6e} {b:>12.6e} {100 * d:>9.4f}%")
    print(f"wall: numpy peer {peer_wall:.2f} s, hydro run (process, incl. CSV) {hydro_wall:.3f} s, ratio {peer_wall / hydro_wall:.0f}x")
    print(f"worst relative difference of max|e|: {100 * worst:.4f} % ({'within' if worst < 0.01 else 'OUTSIDE'} 1 %)")
    return 0 if worst < 0.01 else 1


if __name__ == "__main__":
    sys.exit(main())
