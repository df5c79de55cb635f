"""The closed loop of `numpy_peer.py` written for speed, once, for CPython and for Numba.

The same law and plant as `numpy_peer.py` (and `hydro run --scenario paper
--controller ppf-rise-nn --estimator nominal --clamp-alone --plant ideal`):
the 2-DOF arm of SPEC.md 1 on the ideal constant-βe plant (8), the first
version's PPF-RISE-NN law with the nominal-model acceleration inside α̇2,
no supervisor, a 10 kHz controller with zero-order hold and one RK4 step
at dt = Ts per sample. Written for speed in two ways:

- scalar `math` on Python floats, every 2-vector as two locals: for two
  joints this beats small NumPy arrays (each NumPy call costs about a
  microsecond, a float operation tens of nanoseconds); the scenario's
  parameters are closure constants, combined once (e.g. M = a + b cos q2);
- the same algorithm as hydro's controller: α̇2 by the analytic chain rule
  along (q̇, q̈̂, 1, ṙ1, Ŵ̇) (numpy_peer.py differentiates by complex step),
  and the grid network's Gaussians factored per axis, h = g_q g_q̇ g_q̈
  (9 exponentials per joint instead of 27 or 19, as hydro_core::rbf does);
  the disturbances, functions of t only, are evaluated once per RK4 node
  time (t, t + Ts/2, t + Ts). Per sample: 19 exp, 36 tanh, 52 sin/cos,
  27 sqrt, 2 log (controller 19, 12, 16, 7, 2; four plant evaluations 24
  tanh, 24 sin/cos, 20 sqrt; the disturbances 12 sin).

`make_loop(scenario, jit_helper, jit_loop)` builds the functions. With both
the identity it returns plain Python (give it lists as buffers); with
`numba.njit(inline="always")` and `numba.njit` the Numba port of the very
same source (give it NumPy arrays): `control`, `deriv` and `disturbances`
inlined into the one jitted `loop`, which runs the whole simulation in one
call (the closure constants become compile-time constants of the compiled
code).

The peer implements neither SPEC.md 2.6's clamp at the envelope's edge nor
its integrals held while the valve saturates (hydro's `--clamp-alone`):
`loop` returns max |λ|/δ and max |u|/limit over the run, which the caller
checks are below 1 (where both hold, the two laws are the same).
"""
from __future__ import annotations

import math
from collections.abc import Callable, MutableSequence
from typing import Any

Jit = Callable[..., Any]


def make_loop(s: dict, jit_helper: Jit, jit_loop: Jit) -> tuple[Callable, Callable, Callable, Callable,
                                                                 tuple[float, ...]]:
    """(control, deriv, disturbances, loop, x_init) for scenario `s`.

    control(t, x0..x7, w, zeta, st, first) -> (u1, u2, max |λ|/δ, max |u|/limit): the
        controller at sample time t (w: the 46 weights, zeta: a 27-float work buffer, st: 8 floats,
        rise1, rise2, z2(0), z3(0), all zero at the start, updated in place; first:
        t is the first sample, which sets z2(0) and z3(0)).
    deriv(x0..x7, u1, u2, tq1, tq2, dist1, dist2) -> 8-tuple: the plant's right-hand
        side, given the disturbances (72) (tq) and (73) (dist) at the current time.
    disturbances(t) -> (tq1, tq2, dist1, dist2).
    loop(K, every, w, zeta, st, out) -> (max |λ|/δ, max |u|/limit): K samples from
        x_init, q written to out every `every` samples (out[2 r], out[2 r + 1] at
        t = r·every·Ts).
    jit_helper wraps control, deriv and disturbances; jit_loop wraps loop.
    """
    a, hy, g, p, r = s["arm"], s["hydraulics"], s["gains"], s["ppf"], s["rbf"]
    fac = s["nominal"]["factor"]

    def arm_consts(f: float) -> tuple[float, ...]:
        L1, L2 = a["link_length_m"]
        Lc1, Lc2 = a["com_distance_m"]
        m1, m2 = (f * m for m in a["mass_kg"])
        I1, I2 = (f * i for i in a["inertia_kgm2"])
        mL = f * a["payload_kg"]
        gr = a["gravity_mps2"]
        return (I1 + I2 + m1 * Lc1**2 + m2 * (L1**2 + Lc2**2) + mL * (L1**2 + L2**2),  # M11 = m0 + m1 cos q2
                2 * (m2 * L1 * Lc2 + mL * L1 * L2),
                I2 + m2 * Lc2**2 + mL * L2**2,  # M12 = b0 + b1 cos q2, M22 = b0
                m2 * L1 * Lc2 + mL * L1 * L2,  # h = b1 sin q2 (Coriolis), the same as b1
                (m1 * Lc1 + m2 * L1 + mL * L1) * gr,  # G1 = gc1 cos q1 + G2
                (m2 * Lc2 + mL * L2) * gr)  # G2 = gc2 cos(q1 + q2)

    m0, m1, b0, b1, gc1, gc2 = arm_consts(1.0)
    nm0, nm1, nb0, nb1, ngc1, ngc2 = arm_consts(fac)
    fr = a["friction"]
    fa1, fa2, fa3 = fr["alpha1"], fr["alpha2"], fr["alpha3"]
    fb1, fb2, fb3 = fr["beta1"], fr["beta2"], fr["beta3"]
    # Friction (2) per joint: (α1, α2, α3) true and nominal, β shared.
    a1_1, a2_1, a3_1, a1_2, a2_2, a3_2 = fa1[0], fa2[0], fa3[0], fa1[1], fa2[1], fa3[1]
    na1_1, na2_1, na3_1 = fac * fa1[0], fac * fa2[0], fac * fa3[0]
    na1_2, na2_2, na3_2 = fac * fa1[1], fac * fa2[1], fac * fa3[1]
    fb1_1, fb2_1, fb3_1, fb1_2, fb2_2, fb3_2 = fb1[0], fb2[0], fb3[0], fb1[1], fb2[1], fb3[1]

    sup = hy["supply"]
    be, ps, pr = sup["bulk_modulus_pa"], sup["supply_pressure_pa"], sup["return_pressure_pa"]
    j1, j2 = hy["joints"]
    if not isinstance(j1["actuator"], dict) or "cylinder" not in j1["actuator"] or j2["actuator"] != "rotary":
        raise ValueError("the peer's plant is a cylinder on joint 1 and a rotary actuator on joint 2")
    cyl = j1["actuator"]["cylinder"]
    d1, d2, d0, th0 = cyl["d1_m"], cyl["d2_m"], cyl["d0_m"], cyl["theta0_rad"]
    dsq, d12, d12x2 = d1 * d1 + d2 * d2, d1 * d2, 2 * d1 * d2
    A1_1, A2_1 = j1["area_1"], j1["area_2"]
    A1_2, A2_2 = j2["area_1"], j2["area_2"]  # a rotary actuator's displacement D
    V01_1, V02_1, V01_2, V02_2 = (j1["dead_volume_1_m3"], j1["dead_volume_2_m3"],
                                  j2["dead_volume_1_m3"], j2["dead_volume_2_m3"])
    Ct_1, Ct_2 = j1["leakage"], j2["leakage"]
    kt_1, kt_2 = j1["valve_gain"], j2["valve_gain"]

    k1_1, k1_2 = g["k1"]
    k2_1, k2_2 = g["k2"]
    k3_1, k3_2 = g["k3"]
    ksr_1, ksr_2 = (g["ks"][i] + g["kr1"][i] for i in range(2))
    kr2_1, kr2_2 = g["kr2"]
    be1_1, be1_2 = g["beta1"]
    be2_1, be2_2 = g["beta2"]
    mu0, muinf, kappa = p["mu0"], p["mu_inf"], p["kappa"]
    dmu0 = mu0 - muinf
    dlo_1, dlo_2 = p["delta_low"]
    dup_1, dup_2 = p["delta_up"]
    zc_1, zc_2 = (0.5 * math.log(p["delta_low"][i] / p["delta_up"][i]) for i in range(2))
    dmin_1, dmin_2 = (min(p["delta_low"][i], p["delta_up"][i]) for i in range(2))

    gam_1, gam_2 = r["gamma"]
    wmin_1, wmin_2 = r["w_min"]
    wmax_1, wmax_2 = r["w_max"]
    wdm_1, wdm_2 = r["w_dot_max"]
    rj1, rj2 = r["grid"]
    if rj1["drop_corners"] or not rj2["drop_corners"]:
        raise ValueError("the peer's network is the paper's: 27 nodes on joint 1, 19 (no corners) on joint 2")

    def axes(j: dict) -> tuple[tuple[float, float, float], ...]:
        return tuple((c - h, c, c + h) for c, h in zip(j["centre"], j["half_span"]))

    (cq_1, cv_1, ca_1), (cq_2, cv_2, ca_2) = axes(rj1), axes(rj2)
    # 1/(2 b²), b the mean half-span (SPEC.md 2.3).
    kk_1, kk_2 = (1.0 / (2 * (sum(j["half_span"]) / 3) ** 2) for j in (rj1, rj2))
    lim_1, lim_2 = s["valve_limit_v"]
    t = s["trajectory"]
    tA_1, tA_2 = t["amplitude"]
    tW_1, tW_2 = t["omega_rad_s"]
    tP_1, tP_2 = t["phase_rad"]
    tO_1, tO_2 = t["offset"]
    d = s["disturbance"]
    (t1a_1, t1a_2), (t1w_1, t1w_2), (t1p_1, t1p_2), (t1o_1, t1o_2) = (
        d["tau1"][k] for k in ("amplitude", "omega_rad_s", "phase_rad", "offset"))
    (t2a_1, t2a_2), (t2w_1, t2w_2), (t2p_1, t2p_2), (t2o_1, t2o_2) = (
        d["tau2"][k] for k in ("amplitude", "omega_rad_s", "phase_rad", "offset"))
    s12_1, s12_2 = A1_1 + A2_1, A1_2 + A2_2
    ts = s["sim"]["ts_s"]
    h2, h6 = ts / 2, ts / 6

    # Initial state: q(0), q̇(0), P2(0) given, P1(0) from the static balance of the true arm (numpy_peer.py).
    q1_0, q2_0 = s["initial"]["q_rad"]
    dq1_0, dq2_0 = (float(v) for v in s["initial"]["dq_rad_s"])
    pb1_0, pb2_0 = s["initial"]["p2_pa"]
    ang0 = q1_0 + th0
    ja1_0 = d12 * math.sin(ang0) / math.sqrt(dsq - d12x2 * math.cos(ang0))
    g2_0 = gc2 * math.cos(q1_0 + q2_0)
    tq1 = gc1 * math.cos(q1_0) + g2_0 + t1a_1 * math.sin(t1p_1) + t1o_1
    tq2 = g2_0 + t1a_2 * math.sin(t1p_2) + t1o_2
    x_init = (q1_0, q2_0, dq1_0, dq2_0, (tq1 / ja1_0 + A2_1 * pb1_0) / A1_1, (tq2 + A2_2 * pb2_0) / A1_2, pb1_0, pb2_0)

    def disturbances(t: float) -> tuple[float, float, float, float]:
        """τ1 (72) and τ2 (73) / (A1 + A2) (SPEC.md 1.7) at time t."""
        return (t1a_1 * math.sin(t1w_1 * t + t1p_1) + t1o_1, t1a_2 * math.sin(t1w_2 * t + t1p_2) + t1o_2,
                (t2a_1 * math.sin(t2w_1 * t + t2p_1) + t2o_1) / s12_1,
                (t2a_2 * math.sin(t2w_2 * t + t2p_2) + t2o_2) / s12_2)

    def deriv(x0: float, x1: float, x2: float, x3: float, x4: float, x5: float, x6: float, x7: float,
              u1: float, u2: float, tq1: float, tq2: float, dist1: float, dist2: float) -> tuple[float, ...]:
        """SPEC.md 1 with (8)'s constant βe: (q1, q2, q̇1, q̇2, P11, P12, P21, P22)' = deriv(...)."""
        ang = x0 + th0
        ell = math.sqrt(dsq - d12x2 * math.cos(ang))
        ja = d12 * math.sin(ang) / ell
        xa = ell - d0
        c2 = math.cos(x1)
        hc = b1 * math.sin(x1)
        M11 = m0 + m1 * c2
        M12 = b0 + b1 * c2
        G2 = gc2 * math.cos(x0 + x1)
        r1 = (ja * (A1_1 * x4 - A2_1 * x6) - tq1 + hc * x3 * x2 + hc * (x2 + x3) * x3 - gc1 * math.cos(x0) - G2
              - a1_1 * (math.tanh(fb1_1 * x2) - math.tanh(fb2_1 * x2)) - a2_1 * math.tanh(fb3_1 * x2) - a3_1 * x2)
        r2 = (A1_2 * x5 - A2_2 * x7 - tq2 - hc * x2 * x2 - G2
              - a1_2 * (math.tanh(fb1_2 * x3) - math.tanh(fb2_2 * x3)) - a2_2 * math.tanh(fb3_2 * x3) - a3_2 * x3)
        det = M11 * b0 - M12 * M12
        # Valve flows: ssqrt(x) = sign(x) sqrt(|x|) of the chamber's pressure drop, side by sign(u).
        if u1 >= 0:
            e1, e2 = ps - x4, x6 - pr
        else:
            e1, e2 = x4 - pr, ps - x6
        f11 = kt_1 * u1 * math.copysign(math.sqrt(abs(e1)), e1)
        f21 = kt_1 * u1 * math.copysign(math.sqrt(abs(e2)), e2)
        if u2 >= 0:
            e1, e2 = ps - x5, x7 - pr
        else:
            e1, e2 = x5 - pr, ps - x7
        f12 = kt_2 * u2 * math.copysign(math.sqrt(abs(e1)), e1)
        f22 = kt_2 * u2 * math.copysign(math.sqrt(abs(e2)), e2)
        dxa = ja * x2
        leak1 = Ct_1 * (x4 - x6)
        leak2 = Ct_2 * (x5 - x7)
        return (x2, x3, (b0 * r1 - M12 * r2) / det, (M11 * r2 - M12 * r1) / det,
                be / (V01_1 + A1_1 * xa) * (f11 - A1_1 * dxa - leak1) + dist1,
                be / (V01_2 + A1_2 * x1) * (f12 - A1_2 * x3 - leak2) + dist2,
                be / (V02_1 - A2_1 * xa) * (-f21 + A2_1 * dxa + leak1) - dist1,
                be / (V02_2 - A2_2 * x1) * (-f22 + A2_2 * x3 + leak2) - dist2)

    def control(t: float, x0: float, x1: float, x2: float, x3: float, x4: float, x5: float, x6: float,
                x7: float, w: MutableSequence[float], zeta: MutableSequence[float],
                st: MutableSequence[float], first: bool) -> tuple[float, float, float, float]:
        """SPEC.md 2 at sample time t: (u1, u2, max |λ_i|/δ_i, max |u_i|/limit_i before the
        valve's clamp); advances st and w by forward Euler."""
        # Reference (71) and its derivatives.
        sn, cs = math.sin(tW_1 * t + tP_1), math.cos(tW_1 * t + tP_1)
        qd1, dqd1, ddqd1, dddqd1 = tA_1 * sn + tO_1, tA_1 * tW_1 * cs, -tA_1 * tW_1**2 * sn, -tA_1 * tW_1**3 * cs
        sn, cs = math.sin(tW_2 * t + tP_2), math.cos(tW_2 * t + tP_2)
        qd2, dqd2, ddqd2, dddqd2 = tA_2 * sn + tO_2, tA_2 * tW_2 * cs, -tA_2 * tW_2**2 * sn, -tA_2 * tW_2**3 * cs
        # Envelope (16) and its first two derivatives.
        ex = dmu0 * math.exp(-kappa * t)
        mu = ex + muinf
        dmu = -kappa * ex
        ddmu = -kappa * dmu
        # Cylinder geometry: x_a1, J_a1 and J̇_a1 along q̇1.
        ang = x0 + th0
        ca = math.cos(ang)
        ell = math.sqrt(dsq - d12x2 * ca)
        ja = d12 * math.sin(ang) / ell
        dja = x2 * (d12 * ca - ja * ja) / ell
        xa = ell - d0
        p31 = A1_1 * x4 - A2_1 * x6  # x3 (load pressure force / torque per J_a)
        p32 = A1_2 * x5 - A2_2 * x7
        # The nominal model's acceleration q̈̂ (SPEC.md 2.6, estimator "nominal").
        c2 = math.cos(x1)
        hc = nb1 * math.sin(x1)
        M11 = nm0 + nm1 * c2
        M12 = nb0 + nb1 * c2
        G2 = ngc2 * math.cos(x0 + x1)
        r1 = (ja * p31 + hc * x3 * x2 + hc * (x2 + x3) * x3 - ngc1 * math.cos(x0) - G2
              - na1_1 * (math.tanh(fb1_1 * x2) - math.tanh(fb2_1 * x2)) - na2_1 * math.tanh(fb3_1 * x2) - na3_1 * x2)
        r2 = (p32 - hc * x2 * x2 - G2
              - na1_2 * (math.tanh(fb1_2 * x3) - math.tanh(fb2_2 * x3)) - na2_2 * math.tanh(fb3_2 * x3) - na3_2 * x3)
        det = M11 * nb0 - M12 * M12
        ddq1 = (nb0 * r1 - M12 * r2) / det
        ddq2 = (M11 * r2 - M12 * r1) / det
        # B = nominal inverse dynamics at the reference, and its rate along it.
        c2 = math.cos(qd2)
        s2 = math.sin(qd2)
        M11 = nm0 + nm1 * c2
        M12 = nb0 + nb1 * c2
        dM11 = -nm1 * s2 * dqd2
        dM12 = -nb1 * s2 * dqd2
        hc = nb1 * s2
        dhc = nb1 * c2 * dqd2
        X = dqd2 * dqd1 + (dqd1 + dqd2) * dqd2
        dX = ddqd2 * dqd1 + dqd2 * ddqd1 + (ddqd1 + ddqd2) * dqd2 + (dqd1 + dqd2) * ddqd2
        G2 = ngc2 * math.cos(qd1 + qd2)
        dG2 = -ngc2 * math.sin(qd1 + qd2) * (dqd1 + dqd2)
        ta, tb, tc = math.tanh(fb1_1 * dqd1), math.tanh(fb2_1 * dqd1), math.tanh(fb3_1 * dqd1)
        B1 = (M11 * ddqd1 + M12 * ddqd2 - hc * X + ngc1 * math.cos(qd1) + G2
              + na1_1 * (ta - tb) + na2_1 * tc + na3_1 * dqd1)
        dB1 = (dM11 * ddqd1 + dM12 * ddqd2 + M11 * dddqd1 + M12 * dddqd2 - dhc * X - hc * dX
               - ngc1 * math.sin(qd1) * dqd1 + dG2
               + (na1_1 * (fb1_1 * (1 - ta * ta) - fb2_1 * (1 - tb * tb)) + na2_1 * fb3_1 * (1 - tc * tc) + na3_1)
               * ddqd1)
        ta, tb, tc = math.tanh(fb1_2 * dqd2), math.tanh(fb2_2 * dqd2), math.tanh(fb3_2 * dqd2)
        B2 = (M12 * ddqd1 + nb0 * ddqd2 + hc * dqd1 * dqd1 + G2
              + na1_2 * (ta - tb) + na2_2 * tc + na3_2 * dqd2)
        dB2 = (dM12 * ddqd1 + M12 * dddqd1 + nb0 * dddqd2 + dhc * dqd1 * dqd1 + 2 * hc * dqd1 * ddqd1 + dG2
               + (na1_2 * (fb1_2 * (1 - ta * ta) - fb2_2 * (1 - tb * tb)) + na2_2 * fb3_2 * (1 - tc * tc) + na3_2)
               * ddqd2)

        # Per joint: (20)-(24) and their rates, the network (29)-(36), α2 (25) and α̇2, z3, u (26)-(28).
        u1 = u2 = lam_max = u_max = 0.0
        for i in range(2):
            if i == 0:
                e, de, dde = x0 - qd1, x2 - dqd1, ddq1 - ddqd1
                dlo, dup, dmin, zc, k1, k2, k3, ksr, kr2, bt1, bt2 = (dlo_1, dup_1, dmin_1, zc_1, k1_1, k2_1,
                                                                      k3_1, ksr_1, kr2_1, be1_1, be2_1)
                gam, wmin, wmax, wdm, kk, off, n = gam_1, wmin_1, wmax_1, wdm_1, kk_1, 0, 27
                cq, cv, cac, chq, chv, cha, dhq, dhv, dha = cq_1, cv_1, ca_1, qd1, dqd1, ddqd1, dqd1, ddqd1, dddqd1
                B, dB, jai, djai, p3 = B1, dB1, ja, dja, p31
                A1, A2, V01, V02, Ct, kt, lim, xai, dqi, pa, pb = (A1_1, A2_1, V01_1, V02_1, Ct_1, kt_1, lim_1,
                                                                   xa, x2, x4, x6)
            else:
                e, de, dde = x1 - qd2, x3 - dqd2, ddq2 - ddqd2
                dlo, dup, dmin, zc, k1, k2, k3, ksr, kr2, bt1, bt2 = (dlo_2, dup_2, dmin_2, zc_2, k1_2, k2_2,
                                                                      k3_2, ksr_2, kr2_2, be1_2, be2_2)
                gam, wmin, wmax, wdm, kk, off, n = gam_2, wmin_2, wmax_2, wdm_2, kk_2, 27, 19
                cq, cv, cac, chq, chv, cha, dhq, dhv, dha = cq_2, cv_2, ca_2, qd2, dqd2, ddqd2, dqd2, ddqd2, dddqd2
                B, dB, jai, djai, p3 = B2, dB2, 1.0, 0.0, p32
                A1, A2, V01, V02, Ct, kt, lim, xai, dqi, pa, pb = (A1_2, A2_2, V01_2, V02_2, Ct_2, kt_2, lim_2,
                                                                   x1, x3, x5, x7)
            lam = e / mu
            lam_max = max(lam_max, abs(lam) / dmin)
            ap = lam + dlo
            am = lam - dup
            z1 = 0.5 * math.log(ap / -am) - zc
            gl = 0.5 * (1 / ap - 1 / am)
            rho = gl / mu
            sv = de - e * dmu / mu
            dz1 = rho * sv
            z2 = dz1 + k1 * z1
            drho = (0.5 * (1 / (am * am) - 1 / (ap * ap)) * sv / mu - rho * dmu) / mu
            dsv = dde - (de * dmu + e * ddmu - e * dmu * dmu / mu) / mu
            dz2 = drho * sv + rho * dsv + k1 * dz1
            if first:
                st[4 + i] = z2
            # The network: per-axis Gaussian factors and their log-rates, then the nodes of the 3x3x3 grid.
            dq_ = chq - cq[0]
            dv_ = chv - cv[0]
            da_ = cha - cac[0]
            gq0, lq0 = math.exp(-dq_ * dq_ * kk), -2 * kk * dq_ * dhq
            gv0, lv0 = math.exp(-dv_ * dv_ * kk), -2 * kk * dv_ * dhv
            ga0, la0 = math.exp(-da_ * da_ * kk), -2 * kk * da_ * dha
            dq_ = chq - cq[1]
            dv_ = chv - cv[1]
            da_ = cha - cac[1]
            gq1, lq1 = math.exp(-dq_ * dq_ * kk), -2 * kk * dq_ * dhq
            gv1, lv1 = math.exp(-dv_ * dv_ * kk), -2 * kk * dv_ * dhv
            ga1, la1 = math.exp(-da_ * da_ * kk), -2 * kk * da_ * dha
            dq_ = chq - cq[2]
            dv_ = chv - cv[2]
            da_ = cha - cac[2]
            gq2, lq2 = math.exp(-dq_ * dq_ * kk), -2 * kk * dq_ * dhq
            gv2, lv2 = math.exp(-dv_ * dv_ * kk), -2 * kk * dv_ * dhv
            ga2, la2 = math.exp(-da_ * da_ * kk), -2 * kk * da_ * dha
            gz = gam * z2
            dhat = dhat_w = zh = n2 = 0.0
            j = 0
            for ia in range(3):
                gq, lq = (gq0, lq0) if ia == 0 else ((gq1, lq1) if ia == 1 else (gq2, lq2))
                for ib in range(3):
                    gqv, lqv = ((gq * gv0, lq + lv0) if ib == 0 else
                                ((gq * gv1, lq + lv1) if ib == 1 else (gq * gv2, lq + lv2)))
                    for ic in range(3):
                        if n == 19 and ia != 1 and ib != 1 and ic != 1:
                            continue  # joint 2: no corners
                        hj, lj = ((gqv * ga0, lqv + la0) if ic == 0 else
                                  ((gqv * ga1, lqv + la1) if ic == 1 else (gqv * ga2, lqv + la2)))
                        wj = w[off + j]
                        zj = gz * hj
                        if (wj >= wmax and zj > 0) or (wj <= wmin and zj < 0):
                            zj = 0.0  # projection (35)
                        zeta[j] = zj
                        n2 += zj * zj
                        zh += zj * hj
                        dhat += wj * hj
                        dhat_w += wj * hj * lj
                        j += 1
            sat = 1.0
            nz = math.sqrt(n2)
            if nz > wdm:
                sat = wdm / nz  # rate bound (36)
            dhat_dot = dhat_w + sat * zh
            rise1 = st[i]
            rise1_rate = ksr * k2 * z2 + bt1 * (1.0 if z2 > 0 else (-1.0 if z2 < 0 else 0.0))
            S = rho * (B - dhat) - ksr * (z2 - st[4 + i]) - rise1
            den = rho * jai
            a2 = S / den
            a2dot = (drho * (B - dhat) + rho * (dB - dhat_dot) - ksr * dz2 - rise1_rate
                     - a2 * (drho * jai + rho * djai)) / den
            z3 = p3 - a2
            if first:
                st[6 + i] = z3
            v1 = V01 + A1 * xai
            v2 = V02 - A2 * xai
            num = (a2dot + be * jai * (A1 * A1 / v1 + A2 * A2 / v2) * dqi + be * Ct * (A1 / v1 + A2 / v2) * (pa - pb)
                   - k3 * z3 - kr2 * (z3 - st[6 + i]) - st[2 + i])
            if num >= 0:
                ra, rb = math.sqrt(max(ps - pa, 1.0)), math.sqrt(max(pb - pr, 1.0))
            else:
                ra, rb = math.sqrt(max(pa - pr, 1.0)), math.sqrt(max(ps - pb, 1.0))
            u = num / (be * kt * (A1 * ra / v1 + A2 * rb / v2))
            u_max = max(u_max, abs(u) / lim)
            u = min(max(u, -lim), lim)
            # Forward Euler on the integrals and the weights.
            st[i] = rise1 + ts * rise1_rate
            st[2 + i] += ts * (kr2 * k3 * z3 + bt2 * (1.0 if z3 > 0 else (-1.0 if z3 < 0 else 0.0)))
            sz = ts * sat
            for jj in range(n):
                w[off + jj] = min(max(w[off + jj] + sz * zeta[jj], wmin), wmax)
            if i == 0:
                u1 = u
            else:
                u2 = u
        return u1, u2, lam_max, u_max

    dist_j = jit_helper(disturbances)
    deriv_j = jit_helper(deriv)
    control_j = jit_helper(control)

    def loop(K: int, every: int, w: MutableSequence[float], zeta: MutableSequence[float],
             st: MutableSequence[float], out: MutableSequence[float]) -> tuple[float, float]:
        """K samples from x_init; q into out every `every` samples; returns max |λ|/δ and max |u|/limit."""
        x0, x1, x2, x3, x4, x5, x6, x7 = x_init
        worst_lam = worst_u = 0.0
        for k in range(K + 1):
            t = k * ts
            u1, u2, lm, um = control_j(t, x0, x1, x2, x3, x4, x5, x6, x7, w, zeta, st, k == 0)
            worst_lam = max(worst_lam, lm)
            worst_u = max(worst_u, um)
            if k % every == 0:
                out[2 * (k // every)] = x0
                out[2 * (k // every) + 1] = x1
            if k == K:
                break
            da, db, dc, dd = dist_j(t)
            a0, a1, a2, a3, a4, a5, a6, a7 = deriv_j(x0, x1, x2, x3, x4, x5, x6, x7, u1, u2, da, db, dc, dd)
            da, db, dc, dd = dist_j(t + h2)
            b0_, b1_, b2_, b3_, b4_, b5_, b6_, b7_ = deriv_j(
                x0 + h2 * a0, x1 + h2 * a1, x2 + h2 * a2, x3 + h2 * a3, x4 + h2 * a4, x5 + h2 * a5,
                x6 + h2 * a6, x7 + h2 * a7, u1, u2, da, db, dc, dd)
            c0, c1, c2, c3, c4, c5, c6, c7 = deriv_j(
                x0 + h2 * b0_, x1 + h2 * b1_, x2 + h2 * b2_, x3 + h2 * b3_, x4 + h2 * b4_, x5 + h2 * b5_,
                x6 + h2 * b6_, x7 + h2 * b7_, u1, u2, da, db, dc, dd)
            da, db, dc, dd = dist_j(t + ts)
            e0, e1, e2, e3, e4, e5, e6, e7 = deriv_j(
                x0 + ts * c0, x1 + ts * c1, x2 + ts * c2, x3 + ts * c3, x4 + ts * c4, x5 + ts * c5,
                x6 + ts * c6, x7 + ts * c7, u1, u2, da, db, dc, dd)
            x0 += h6 * (a0 + 2 * b0_ + 2 * c0 + e0)
            x1 += h6 * (a1 + 2 * b1_ + 2 * c1 + e1)
            x2 += h6 * (a2 + 2 * b2_ + 2 * c2 + e2)
            x3 += h6 * (a3 + 2 * b3_ + 2 * c3 + e3)
            x4 += h6 * (a4 + 2 * b4_ + 2 * c4 + e4)
            x5 += h6 * (a5 + 2 * b5_ + 2 * c5 + e5)
            x6 += h6 * (a6 + 2 * b6_ + 2 * c6 + e6)
            x7 += h6 * (a7 + 2 * b7_ + 2 * c7 + e7)
        return worst_lam, worst_u

    return control_j, deriv_j, dist_j, jit_loop(loop), x_init
