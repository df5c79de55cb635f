"""hydro.simulate / simulate_many / SimulationResult (hydro-sim's run,
record, metrics and study modules)."""

from __future__ import annotations

import threading

import numpy as np
import pytest

import hydro


def test_result_arrays_have_the_documented_shapes(short) -> None:
    r = hydro.simulate(short)
    k = round(0.5 / short.sim.ts_s) // short.sim.record_every + 1
    assert len(r) == k and r.t.shape == (k,) and r.t.dtype == np.float64
    np.testing.assert_allclose(r.t, np.arange(k) * short.sim.ts_s * short.sim.record_every, rtol=1e-12)
    known = ("t", "q", "dq", "qd", "dqd", "ddqd", "e", "env_lo", "env_hi", "u", "p1", "p2",
             "delta_hat", "delta", "rho", "z1", "z2", "z3")
    assert hydro.SIGNALS[0] == "t"  # then any further signal, in table order
    assert tuple(s for s in hydro.SIGNALS if s in known) == known
    assert r.t is r.signal("t")
    for name in hydro.SIGNALS[1:]:
        a = getattr(r, name)
        assert a is r.signal(name)
        assert a.shape == (k, 2) and a.dtype == np.float64 and a.flags.c_contiguous, name
        assert np.all(np.isfinite(a)), name
    np.testing.assert_array_equal(r.e, r.q - r.qd)
    assert r.final_state.shape == (8,)
    assert (r.controller, r.scenario_name, r.n_joints) == ("ppf-rise-nn", "paper_2dof", 2)
    assert r.scenario == short
    assert r.adaptive_steps == (0, 0) and r.wall_s > 0
    assert repr(r) == f"<hydro.SimulationResult ppf-rise-nn on 'paper_2dof': {k} samples, 2 joints>"
    with pytest.raises(KeyError):
        r.signal("w")


def test_metrics_are_the_metrics_json_entry(short) -> None:
    r = hydro.simulate(short, "rise-nn")
    assert set(r.metrics) == {"joints", "latch", "at_limits", "wall_s"}
    assert r.metrics["at_limits"] is False and r.at_limits is False
    assert r.metrics["latch"] is None  # the supervisor never stopped this run
    assert r.metrics["wall_s"] == r.wall_s
    assert len(r.metrics["joints"]) == 2
    j = r.metrics["joints"][0]
    assert j["max_abs_e"] == pytest.approx(np.abs(r.e[:, 0]).max(), rel=0.05)
    assert j["max_abs_u"] >= np.abs(r.u[:, 0]).max()
    assert j["envelope_violations"] == 0 and j["first_violation_s"] is None
    assert hydro.simulate(short, "rise").metrics["joints"][0]["nn_rms_err"] is None


def test_a_run_at_a_physical_limit_says_so() -> None:
    # Started at 4 rad/s on joint 1, the arm outruns its valve: a chamber of
    # joint 1 drains to the cavitation floor (measured 67 ms there on the
    # physical plant; the ideal plant goes down to -4.2 MPa).
    s = hydro.Scenario.paper()
    s.sim.duration_s = 1.0
    s.initial.dq_rad_s = [4.0, -3.0]
    floor = 1000.0 - 101325.0  # vapour - atmospheric pressure, gauge
    r = hydro.simulate(s, "ppf-rise-nn")
    j = r.metrics["joints"][0]
    assert r.at_limits and r.metrics["at_limits"]
    assert j["cavitation_s"] > 0.01 and j["p_min_pa"] >= floor
    assert {"relief_s", "end_stop_s", "outside_range_s", "max_penetration"} <= set(j)
    s.physics.model = "ideal"
    ideal = hydro.simulate(s, "ppf-rise-nn")
    assert ideal.at_limits and ideal.metrics["joints"][0]["p_min_pa"] < -1e6


@pytest.mark.parametrize("kind", hydro.CONTROLLERS)
def test_controllers_track_inside_the_envelope(kind) -> None:
    s = hydro.Scenario.paper()
    s.sim.duration_s = 2.0
    r = hydro.simulate(s, kind)
    if kind == "ppf-rise-nn":
        assert np.all((r.e > r.env_lo) & (r.e < r.env_hi))
    assert np.abs(r.e[r.t > 1.0]).max() < 0.1


def test_adaptive_integration(short) -> None:
    short.sim.duration_s = 0.1
    rk4 = hydro.simulate(short, "rise")
    dp = hydro.simulate(short, "rise", adaptive_rtol=1e-8)
    accepted, rejected = dp.adaptive_steps
    assert accepted > 0 and rejected >= 0
    np.testing.assert_allclose(dp.q, rk4.q, atol=1e-8)


def test_the_gil_is_released(short) -> None:
    short.sim.duration_s = 1.0
    done = threading.Event()
    worker = threading.Thread(target=lambda: (hydro.simulate(short), done.set()))
    spins = 0
    worker.start()
    while not done.is_set():
        spins += 1  # runs only while the simulation does not hold the GIL
    worker.join()
    assert spins > 10_000


def test_simulate_many_equals_simulate_one_by_one(short) -> None:
    batch = []
    for k, gain in enumerate([4.0, 5.0, 6.0, 7.0, 8.0]):
        s = short.copy()
        s.gains.k1 = [gain, gain]
        s.name = f"k1={gain}"
        batch.append(s)
    many = hydro.simulate_many(batch, controller="rise-nn", threads=2)
    one = hydro.simulate_many(batch, controller="rise-nn", threads=1)
    assert [r.scenario_name for r in many] == [s.name for s in batch]
    assert [r.scenario for r in many] == batch
    for s, a, b in zip(batch, many, one):
        single = hydro.simulate(s, "rise-nn")
        for name in hydro.SIGNALS:
            np.testing.assert_array_equal(getattr(a, name), getattr(single, name))
            np.testing.assert_array_equal(getattr(b, name), getattr(single, name))
    assert hydro.simulate_many([]) == []
    assert len(hydro.simulate_many(iter(batch[:2]), threads=8)) == 2


def test_simulate_many_reports_failures_in_order(short) -> None:
    bad = short.copy()
    bad.ppf.mu_inf = -1.0
    with pytest.raises(hydro.ConfigError, match="ppf.mu_inf"):
        hydro.simulate_many([short, bad, short])
    out = hydro.simulate_many([short, bad, short], return_exceptions=True)
    assert isinstance(out[0], hydro.SimulationResult) and isinstance(out[2], hydro.SimulationResult)
    assert isinstance(out[1], hydro.ConfigError) and out[1].field == "ppf.mu_inf"


def test_to_pandas_has_the_csv_columns(short) -> None:
    pd = pytest.importorskip("pandas")
    r = hydro.simulate(short)
    df = r.to_pandas()
    assert isinstance(df, pd.DataFrame) and df.index.name == "t"
    assert list(df.columns) == [f"{s}_{j}" for s in hydro.SIGNALS[1:] for j in (1, 2)]
    np.testing.assert_array_equal(df["e_2"].to_numpy(), r.e[:, 1])
    np.testing.assert_array_equal(df.index.to_numpy(), r.t)
    assert df.attrs["units"] == r.units


def test_plot_draws_the_paper_figures(short, tmp_path) -> None:
    pytest.importorskip("matplotlib")
    import matplotlib.pyplot as plt

    r = hydro.simulate(short)
    figs = r.plot(out_dir=tmp_path)
    assert set(figs) == {"fig3_tracking", "fig4_errors_joint1", "fig5_errors_joint2", "fig6_nn",
                         "fig7_inputs", "fig8_rho", "fig9_z1"}
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(f"{k}.png" for k in figs)
    assert figs["fig3_tracking"].axes[0].get_lines()[1].get_ydata().shape == r.t.shape
    plt.close("all")
    from hydro.plot import paper_figures

    runs = {k: hydro.simulate(short, k) for k in ("rise", "rise-nn")}
    figs = paper_figures(runs)
    assert "fig8_rho" not in figs and "fig6_nn" in figs
    assert len(figs["fig7_inputs"].axes[0].get_lines()) == 2
    plt.close("all")
    with pytest.raises(ValueError):
        paper_figures({})
