"""hydro.Controller (hydro-core's backstepping and signals modules): one
control step from Python, its diagnostics, the fault policy and reset."""

from __future__ import annotations

import numpy as np
import pytest

import hydro


def measurement(plant: hydro.Plant, t: float = 0.0) -> list[np.ndarray]:
    x = plant.initial_state()
    n = plant.n_joints
    return [x[:n], x[n : 2 * n], x[2 * n : 3 * n], x[3 * n :], *plant.reference(t)]


@pytest.mark.parametrize("kind", hydro.CONTROLLERS)
def test_update_returns_a_finite_command_within_the_limit(paper, kind) -> None:
    c, p = hydro.Controller(paper, controller=kind), hydro.Plant(paper)
    assert c.controller == c.kind == kind and c.n_joints == 2
    assert repr(c) == f"<hydro.Controller {kind}: 2 joints>"
    u = c.update(*measurement(p), 0.0, paper.sim.ts_s)
    assert isinstance(u, np.ndarray) and u.dtype == np.float64 and u.shape == (2,)
    assert np.all(np.isfinite(u)) and np.all(np.abs(u) <= paper.valve_limit_v)


def test_diagnostics_follow_the_last_update(paper) -> None:
    c, p = hydro.Controller(paper), hydro.Plant(paper)
    assert c.diagnostics is None
    m = measurement(p)
    u = c.update(*m, 0.0, 1e-4)
    d = c.diagnostics
    assert d is not None
    for key in ("e", "z1", "z2", "z3", "rho", "delta_hat", "x3", "alpha2", "alpha2_dot",
                "ddq_hat", "alpha2_dot_slope", "rise1", "rise2", "u_a", "u_s", "u_rise", "u_unsat"):
        assert d[key].shape == (2,) and d[key].dtype == np.float64, key
    np.testing.assert_array_equal(d["e"], m[0] - m[4])
    np.testing.assert_allclose(d["u_a"] + d["u_s"] + d["u_rise"], d["u_unsat"], rtol=1e-12)
    np.testing.assert_array_equal(u, np.clip(d["u_unsat"], -10.0, 10.0))
    assert d["mu"] == pytest.approx(paper.ppf.mu0)  # μ(0) = μ0 (16)
    f = d["flags"]
    assert f["nominal"] and not f["safe_command"] and not f["nonfinite_input"]
    assert set(f) == {"envelope_violated", "edge_relaxed", "saturated", "pressure_out_of_range",
                      "phi1_floored", "overflow_held", "nonfinite_input", "bad_dt", "bad_time",
                      "nonfinite_internal",
                      "implausible_input", "model_singular", "acceleration_missing",
                      "remark1_violated", "latched", "nominal", "safe_command"}
    assert f["latched"] is None
    for key in ("envelope_violated", "edge_relaxed", "saturated", "pressure_out_of_range",
                "phi1_floored", "overflow_held"):
        assert f[key].dtype == np.bool_ and f[key].shape == (2,) and not f[key].any(), key


def test_nan_measurement_gives_the_safe_command_and_a_flag(paper) -> None:
    c, p = hydro.Controller(paper), hydro.Plant(paper)
    m = measurement(p)
    m[2] = np.array([np.nan, 5e6])
    u = c.update(*m, 0.0, 1e-4)
    np.testing.assert_array_equal(u, [0.0, 0.0])
    f = c.diagnostics["flags"]  # type: ignore[index]
    assert f["nonfinite_input"] and f["safe_command"] and not f["nominal"]
    assert not c.state["latched"]  # no state advanced
    u = c.update(*measurement(p), float("nan"), 1e-4)
    assert np.all(np.isfinite(u)) and c.diagnostics["flags"]["nonfinite_input"]  # type: ignore[index]


def test_error_outside_the_envelope_is_relaxed_or_clamped(paper) -> None:
    for clamp in (False, True):
        s = paper.copy()
        if clamp:
            s.ppf.edge = "clamp"  # SPEC.md 2.6's clamp (the default is "relaxed")
        c, p = hydro.Controller(s), hydro.Plant(s)
        m = measurement(p)
        m[0] = m[4] + np.array([0.5, 0.0])  # e1 = 0.5 rad > δ̄ μ0 = 0.16 rad
        u = c.update(*m, 0.0, 1e-4)
        d = c.diagnostics
        assert d is not None
        f = d["flags"]
        assert np.all(np.isfinite(u))
        assert f["envelope_violated"].tolist() == [True, False]
        assert f["remark1_violated"] and not f["nominal"]
        assert f["edge_relaxed"].tolist() == [not clamp, False]
        # Clamped: ρ ≈ 1/(2 μ ε δ) ≈ 3e9; relaxed: at most (1/k + 1/k)/μ0 = 62.5
        # (k = m δ = 0.2 · 0.2).
        assert (d["rho"][0] > 1e9) == clamp
        assert d["rho"][0] <= 62.5 or clamp


def test_the_supervisor_latches_until_reset(paper) -> None:
    c, p = hydro.Controller(paper), hydro.Plant(paper)
    m = measurement(p)
    c.update(*m, 0.0, 1e-4)
    # Hold the error outside the envelope (e1 = 0.5 rad, far beyond its
    # 0.16 rad bound) without progress: stuck after 0.5 s.
    m[0] = m[4] + np.array([0.5, 0.0])
    latched_at = None
    for k in range(1, 8000):
        c.update(*m, k * 1e-4, 1e-4)
        if c.diagnostics["flags"]["latched"] is not None:
            latched_at = k * 1e-4
            break
    assert latched_at is not None and 0.49 <= latched_at <= 0.52, latched_at
    assert c.diagnostics["flags"]["latched"] == ("stuck", 0)
    assert c.state["latch"][:2] == ("stuck", 0)
    # Latched: the safe command (the default closes the valve), even for a
    # nominal measurement; nothing advances.
    rise = c.state["rise1"].copy()
    good = measurement(p)
    u = c.update(*good, 1.0, 1e-4)
    assert c.diagnostics["flags"]["latched"] == ("stuck", 0)
    np.testing.assert_array_equal(c.state["rise1"], rise)
    np.testing.assert_array_equal(u, np.zeros(2))
    c.reset()
    assert c.state["latch"] is None
    c.update(*good, 0.0, 1e-4)
    assert c.diagnostics["flags"]["latched"] is None


def test_the_hold_safe_mode_pulls_back_within_its_limit(paper) -> None:
    s = paper.copy()
    # hydro_core's SafeMode::hold_for_envelope: kp = half the valve limit per
    # initial half-width 0.2 · 0.8 rad, kd = 0.1 s · kp, within half the valve.
    s.supervisor.safe_mode = {
        "hold-position": {"kp_v_per_rad": [31.25, 31.25], "kd_v_s_per_rad": [3.125, 3.125], "limit_v": [5.0, 5.0]}
    }
    c, p = hydro.Controller(s), hydro.Plant(s)
    m = measurement(p)
    m[0] = m[4] + np.array([0.5, 0.0])  # stuck outside: latches after 0.5 s
    for k in range(8000):
        c.update(*m, k * 1e-4, 1e-4)
    assert c.diagnostics["flags"]["latched"] == ("stuck", 0)
    q_hold = np.array(c.state["latch"][3])
    m[0] = q_hold + np.array([0.01, 0.0])  # 10 mrad past the hold position
    u = c.update(*m, 1.0, 1e-4)
    assert -5.0 <= u[0] < 0.0 and u[1] == 0.0  # back towards it, within half the valve


def test_accepts_any_numeric_array_like(paper) -> None:
    c, p = hydro.Controller(paper), hydro.Plant(paper)
    m = measurement(p)
    u_ref = c.update(*m, 0.0, 1e-4)
    for convert in (list, tuple, np.ascontiguousarray):
        c.reset()
        np.testing.assert_array_equal(c.update(*[convert(a) for a in m], 0.0, 1e-4), u_ref)
    c.reset()
    single = [a.astype(np.float32) for a in m]
    u32 = c.update(*single, 0.0, 1e-4)
    c.reset()
    np.testing.assert_array_equal(u32, c.update(*[a.astype(np.float64) for a in single], 0.0, 1e-4))
    c.reset()
    strided = [np.repeat(a, 2)[::2] for a in m]  # non-contiguous views
    np.testing.assert_array_equal(c.update(*strided, 0.0, 1e-4), u_ref)
    c.reset()
    assert c.update([1, 0], [0, 0], [5_000_000, 4_000_000], [2_000_000, 3_000_000],
                    [1, 0], [0, 0], [0, 0], [0, 0], 0, 1e-4).shape == (2,)


def test_reset_restarts_the_run(short) -> None:
    c, p = hydro.Controller(short), hydro.Plant(short)
    ts = short.sim.ts_s

    def run() -> np.ndarray:
        x, us = p.initial_state(), []
        for k in range(200):
            t = k * ts
            u = c.update(x[:2], x[2:4], x[4:6], x[6:], *p.reference(t), t, ts)
            us.append(u)
            x = p.step(t, x, u, ts)
        return np.array(us)

    first = run()
    assert c.state["latched"] and np.any(c.state["w_hat"] != 0.0)
    c.reset()
    assert c.diagnostics is None and not c.state["latched"]
    assert not np.any(c.state["w_hat"]) and not np.any(c.state["rise1"])
    np.testing.assert_array_equal(run(), first)


def test_state_snapshot(paper) -> None:
    c = hydro.Controller(paper)
    s = c.state
    assert s["w_hat"].shape == (27, 2)
    assert s["rise1"].shape == s["rise2"].shape == s["z2_0"].shape == (2,)


def test_baselines_use_the_identity_transform(paper) -> None:
    c, p = hydro.Controller(paper, "rise"), hydro.Plant(paper)
    c.update(*measurement(p), 0.0, 1e-4)
    d = c.diagnostics
    np.testing.assert_array_equal(d["rho"], [1.0, 1.0])  # type: ignore[index]
    np.testing.assert_array_equal(d["z1"], d["e"])  # type: ignore[index]
    np.testing.assert_array_equal(d["delta_hat"], [0.0, 0.0])  # type: ignore[index]


def test_controller_from_a_configuration_file(tmp_path):
    path = tmp_path / "scenario.toml"
    path.write_text(hydro.Scenario.paper().to_toml())
    from_file = hydro.Controller(str(path), controller="rise")
    from_obj = hydro.Controller(hydro.Scenario.paper(), controller="rise")
    p = hydro.Plant(hydro.Scenario.paper())
    x = p.initial_state()
    args = (*x.reshape(4, 2), *p.reference(0.0))
    assert np.array_equal(from_file.update(*args, 0.0, 1e-4), from_obj.update(*args, 0.0, 1e-4))
    with pytest.raises(TypeError, match="Scenario or the path"):
        hydro.Controller(42)
    with pytest.raises(FileNotFoundError):
        hydro.Controller(str(tmp_path / "missing.toml"))
