"""hydro.Plant (hydro-sim's hydraulic_arm and integrate modules, hydro-core's
planar arm): the state layout, RK4, and the rigid-body terms against an
independent derivation (sympy's Lagrangian mechanics)."""

from __future__ import annotations

import numpy as np
import pytest

import hydro

sympy = pytest.importorskip("sympy")


def test_initial_state_layout(paper) -> None:
    p = hydro.Plant(paper)
    assert p.n_joints == 2 and repr(p) == "<hydro.Plant: 2 joints>"
    x = p.initial_state()
    assert x.shape == (8,) and x.dtype == np.float64
    np.testing.assert_array_equal(x[:2], paper.initial.q_rad)
    np.testing.assert_array_equal(x[2:4], paper.initial.dq_rad_s)
    np.testing.assert_array_equal(x[6:], paper.initial.p2_pa)
    # P1(0) holds the arm static: q̈(0) = 0 with u = 0 (up to τ1(0) = 0 and Tf(0) = 0).
    dx = p.derivative(0.0, x, np.zeros(2))
    np.testing.assert_allclose(dx[2:4], 0.0, atol=1e-9)
    np.testing.assert_array_equal(dx[:2], x[2:4])  # d/dt q = q̇


def test_step_is_one_classical_rk4_step(paper) -> None:
    p = hydro.Plant(paper)
    rng = np.random.default_rng(0)
    x = p.initial_state() + np.concatenate([rng.normal(0, 0.01, 4), rng.normal(0, 1e4, 4)])
    u, t, h = np.array([1.5, -2.0]), 0.3, 1e-4
    f = lambda t, x: p.derivative(t, x, u)  # noqa: E731
    k1 = f(t, x)
    k2 = f(t + h / 2, x + k1 * (h / 2))
    k3 = f(t + h / 2, x + k2 * (h / 2))
    k4 = f(t + h, x + k3 * h)
    want = x + k1 * (h / 6) + k2 * (h / 3) + k3 * (h / 3) + k4 * (h / 6)
    # The step takes stages 2-4's sines and cosines by angle addition about
    # stage 1 (hydro-sim's HydraulicArm::rk4_step, within 4 eps absolute):
    # the classical RK4 of `derivative` to within 2e-15 of the step's scale,
    # the bound of hydro-sim's own test (measured here: 5.2e-18 on q̇, 3.5x
    # inside it); bit for bit in the f64-libm build.
    scale = np.abs(x) + 6 * h * np.abs(k1)
    np.testing.assert_array_less(np.abs(p.step(t, x, u, h) - want), 2e-15 * scale + 1e-300)


def test_substeps_are_single_steps_sharing_their_sines(paper) -> None:
    p = hydro.Plant(paper)
    x, u, t, h = p.initial_state(), np.array([0.8, -0.5]), 3.7, 1e-4
    np.testing.assert_array_equal(p.step(t, x, u, h, substeps=1), p.step(t, x, u, h))
    one = x
    for j in range(10):
        one = p.step(t + j * h, one, u, h)
    # The sub-steps share one walk of the disturbances' sines and one anchor
    # of the free air and the angles (hydro-sim's rk4_steps_match_single_steps,
    # same bound: 1e-12 of |x| + 1 rad, rad/s or MPa).
    unit = np.array([1.0] * 4 + [1e6] * 4)
    np.testing.assert_array_less(np.abs(p.step(t, x, u, 10 * h, substeps=10) - one), 1e-12 * (np.abs(one) + unit))
    with pytest.raises(ValueError, match="substeps: must be at least 1"):
        p.step(t, x, u, h, substeps=0)
    with pytest.raises(OverflowError):
        p.step(t, x, u, h, substeps=-1)


def test_reference_is_the_scenario_trajectory(paper) -> None:
    p = hydro.Plant(paper)
    tr = paper.trajectory
    a, w, ph, off = tr.amplitude, tr.omega_rad_s, tr.phase_rad, tr.offset
    for t in (0.0, 0.7, 13.1):
        q, dq, ddq, dddq = p.reference(t)
        np.testing.assert_allclose(q, a * np.sin(w * t + ph) + off, rtol=1e-15)
        np.testing.assert_allclose(dq, a * w * np.cos(w * t + ph), rtol=1e-14, atol=1e-15)
        np.testing.assert_allclose(ddq, -a * w**2 * np.sin(w * t + ph), rtol=1e-14, atol=1e-15)
        np.testing.assert_allclose(dddq, -a * w**3 * np.cos(w * t + ph), rtol=1e-14, atol=1e-15)


def test_friction_is_law_2(paper) -> None:
    p, f = hydro.Plant(paper), paper.arm.friction
    for v in (np.array([0.0, 0.0]), np.array([0.01, -0.2]), np.array([-3.0, 2.0])):
        want = (f.alpha1 * (np.tanh(f.beta1 * v) - np.tanh(f.beta2 * v))
                + f.alpha2 * np.tanh(f.beta3 * v) + f.alpha3 * v)
        np.testing.assert_allclose(p.friction(v), want, rtol=1e-14, atol=1e-14)


class Lagrangian:
    """The 2-link planar arm with a tip payload, derived independently:
    M from the kinetic energy, C from the Christoffel symbols, G from the
    potential energy (q1 from the horizontal, q2 relative, gravity along −y)."""

    def __init__(self, arm: hydro.ScenarioTable) -> None:
        sp = sympy
        q1, q2, dq1, dq2 = sp.symbols("q1 q2 dq1 dq2", real=True)
        (l1, l2), (c1, c2) = arm.link_length_m, arm.com_distance_m
        (m1, m2), (i1, i2) = arm.mass_kg, arm.inertia_kgm2
        ml, g = arm.payload_kg, arm.gravity_mps2
        q, dq = sp.Matrix([q1, q2]), sp.Matrix([dq1, dq2])
        pos = {
            "c1": sp.Matrix([c1 * sp.cos(q1), c1 * sp.sin(q1)]),
            "c2": sp.Matrix([l1 * sp.cos(q1) + c2 * sp.cos(q1 + q2), l1 * sp.sin(q1) + c2 * sp.sin(q1 + q2)]),
            "tip": sp.Matrix([l1 * sp.cos(q1) + l2 * sp.cos(q1 + q2), l1 * sp.sin(q1) + l2 * sp.sin(q1 + q2)]),
        }
        vel = {k: v.jacobian(q) * dq for k, v in pos.items()}
        kinetic = (m1 * vel["c1"].dot(vel["c1"]) + m2 * vel["c2"].dot(vel["c2"]) + ml * vel["tip"].dot(vel["tip"])
                   + i1 * dq1**2 + i2 * (dq1 + dq2) ** 2) / 2
        potential = g * (m1 * pos["c1"][1] + m2 * pos["c2"][1] + ml * pos["tip"][1])
        M = sp.hessian(kinetic, dq).applyfunc(sp.simplify)
        C = sp.zeros(2, 2)
        for k in range(2):
            for j in range(2):
                C[k, j] = sum(
                    (M[k, j].diff(q[i]) + M[k, i].diff(q[j]) - M[i, j].diff(q[k])) * dq[i] / 2 for i in range(2)
                )
        G = sp.Matrix([potential]).jacobian(q).T
        Mdot = M.diff(q1) * dq1 + M.diff(q2) * dq2
        args = (q1, q2, dq1, dq2)
        self.M = sp.lambdify(args, M, "numpy")
        self.C = sp.lambdify(args, C, "numpy")
        self.G = sp.lambdify(args, G, "numpy")
        self.Mdot = sp.lambdify(args, Mdot, "numpy")
        self.symbols, self.exprs = (q, dq), (M, C, G)


@pytest.fixture(scope="module", params=["paper", "heavy"])
def arm_and_model(request) -> tuple[hydro.Plant, Lagrangian]:
    s = getattr(hydro.Scenario, request.param)()
    return hydro.Plant(s), Lagrangian(s.arm)


def random_states(n: int = 25):
    rng = np.random.default_rng(42)
    for _ in range(n):
        yield rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3.0, 3.0, 2)


def test_rigid_body_terms_match_the_lagrangian(arm_and_model) -> None:
    plant, lag = arm_and_model
    for q, dq in random_states():
        args = (*q, *dq)
        M = plant.mass_matrix(q)
        assert M.shape == (2, 2) and M.flags.c_contiguous
        np.testing.assert_allclose(M, lag.M(*args), rtol=1e-12, atol=1e-10)
        np.testing.assert_allclose(plant.coriolis(q, dq), lag.C(*args), rtol=1e-12, atol=1e-10)
        np.testing.assert_allclose(plant.gravity(q), np.ravel(lag.G(*args)), rtol=1e-12, atol=1e-10)


def test_properties_1_and_2(arm_and_model) -> None:
    plant, lag = arm_and_model
    for q, dq in random_states():
        M, C = plant.mass_matrix(q), plant.coriolis(q, dq)
        np.testing.assert_allclose(M, M.T, rtol=0, atol=4e-16 * np.abs(M).max())
        assert np.all(np.linalg.eigvalsh(M) > 0)  # Property 1
        # Property 2 with the exact Ṁ, and with a central difference of M along q̇.
        S = lag.Mdot(*q, *dq) - 2 * C
        np.testing.assert_allclose(S, -S.T, atol=1e-10)
        h = 1e-6
        mdot_fd = (plant.mass_matrix(q + h * dq) - plant.mass_matrix(q - h * dq)) / (2 * h)
        S_fd = mdot_fd - 2 * C
        np.testing.assert_allclose(S_fd, -S_fd.T, atol=1e-6 * max(1.0, np.abs(M).max()))


def test_equations_of_motion_match_sympy_mechanics(arm_and_model) -> None:
    """M q̈ + C q̇ + G against sympy.physics.mechanics' own Lagrange equations."""
    me = pytest.importorskip("sympy.physics.mechanics")
    sp = sympy
    plant, lag = arm_and_model
    # Rebuild the same arm with mechanics' particles and rigid bodies.
    q1, q2 = me.dynamicsymbols("q1 q2")
    dq1, dq2 = me.dynamicsymbols("q1 q2", 1)
    frame_n = me.ReferenceFrame("N")
    frame_a = frame_n.orientnew("A", "Axis", [q1, frame_n.z])
    frame_b = frame_n.orientnew("B", "Axis", [q1 + q2, frame_n.z])
    origin = me.Point("O")
    origin.set_vel(frame_n, 0)
    (l1, l2), (c1, c2), (m1, m2), (i1, i2), ml, g = arm_params(plant)
    joint2 = origin.locatenew("J2", l1 * frame_a.x)
    com1 = origin.locatenew("C1", c1 * frame_a.x)
    com2 = joint2.locatenew("C2", c2 * frame_b.x)
    tip = joint2.locatenew("T", l2 * frame_b.x)
    joint2.v2pt_theory(origin, frame_n, frame_a)
    com1.v2pt_theory(origin, frame_n, frame_a)
    com2.v2pt_theory(joint2, frame_n, frame_b)
    tip.v2pt_theory(joint2, frame_n, frame_b)
    body1 = me.RigidBody("L1", com1, frame_a, m1, (me.inertia(frame_a, 0, 0, i1), com1))
    body2 = me.RigidBody("L2", com2, frame_b, m2, (me.inertia(frame_b, 0, 0, i2), com2))
    load = me.Particle("P", tip, ml)
    for body, point, mass in ((body1, com1, m1), (body2, com2, m2), (load, tip, ml)):
        body.potential_energy = mass * g * point.pos_from(origin).dot(frame_n.y)
    lm = me.LagrangesMethod(me.Lagrangian(frame_n, body1, body2, load), [q1, q2])
    lm.form_lagranges_equations()
    mm = sp.lambdify((q1, q2), lm.mass_matrix, "numpy")
    rhs = sp.lambdify((q1, q2, dq1, dq2), lm.forcing, "numpy")  # = −(C q̇ + G)
    for q, dq in random_states(10):
        np.testing.assert_allclose(plant.mass_matrix(q), mm(*q), rtol=1e-12, atol=1e-10)
        want = -np.ravel(rhs(*q, *dq))
        have = plant.coriolis(q, dq) @ dq + plant.gravity(q)
        np.testing.assert_allclose(have, want, rtol=1e-11, atol=1e-9)


def arm_params(plant: hydro.Plant):
    """The arm parameters of the scenario a plant was built from (the
    fixture's plant is paper or heavy: identify it by its mass matrix)."""
    for s in (hydro.Scenario.paper(), hydro.Scenario.heavy()):
        if np.array_equal(hydro.Plant(s).mass_matrix([0.3, 0.4]), plant.mass_matrix([0.3, 0.4])):
            a = s.arm
            return (a.link_length_m, a.com_distance_m, a.mass_kg, a.inertia_kgm2, a.payload_kg, a.gravity_mps2)
    raise AssertionError("unknown plant")
