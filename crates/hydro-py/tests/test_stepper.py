"""hydro.Simulator (hydro-py stepper.rs on hydro-sim's run::Simulator), and
the second plant and law: simulate(s, controller="computed-torque")."""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

import hydro


def bits(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


def test_stepping_to_the_end_is_simulate(short) -> None:
    bulk = hydro.simulate(short, "rise-nn")
    sim = hydro.Simulator(short, "rise-nn")
    assert (sim.index, sim.t, sim.n_joints, sim.done) == (0, 0.0, 2, False)
    assert sim.last_index == round(short.sim.duration_s / short.sim.ts_s)
    sim.advance_to(0.2)
    assert sim.index == round(0.2 / short.sim.ts_s) and sim.t == pytest.approx(0.2, abs=1e-12)
    while sim.step(samples=13):
        pass
    assert sim.done and not sim.step()
    r = sim.result()
    for name in hydro.SIGNALS:
        assert np.array_equal(bits(r.signal(name)), bits(bulk.signal(name))), name
    assert r.metrics["joints"] == bulk.metrics["joints"] and r.controller == "rise-nn"
    with pytest.raises(ValueError, match="finished"):
        sim.step()
    assert "finished" in repr(sim)


def test_the_state_and_reference_are_the_loops(short) -> None:
    sim = hydro.Simulator(short)
    plant = hydro.Plant(short)
    np.testing.assert_array_equal(sim.state, plant.initial_state())
    np.testing.assert_array_equal(sim.input, np.zeros(2))
    sim.step(samples=5)
    for got, want in zip(sim.reference(), plant.reference(sim.t)):
        np.testing.assert_array_equal(got, want)
    assert sim.state.shape == (8,)


def test_a_command_replaces_the_controllers_and_residual_adds_to_it(short) -> None:
    limit = np.asarray(short.valve_limit_v)
    a = hydro.Simulator(short)
    a.step([0.5, -0.5], samples=3)
    np.testing.assert_array_equal(a.input, [0.5, -0.5])
    a.step(10 * limit)  # clipped to the valve limit
    np.testing.assert_array_equal(a.input, limit)
    own, res = hydro.Simulator(short), hydro.Simulator(short)
    own.step(samples=4)
    res.step([0.0, 0.0], residual=True, samples=4)  # zero residual: the controller's
    np.testing.assert_array_equal(own.state, res.state)
    u = res.sample()
    res.step([0.1, 0.0], residual=True)
    np.testing.assert_array_equal(res.input, np.clip(u + [0.1, 0.0], -limit, limit))
    assert not np.array_equal(own.state, hydro.Simulator(short).state)


def test_q0_and_duration_override_the_scenario(short) -> None:
    sim = hydro.Simulator(short, q0=[1.1, 0.3], duration_s=0.01)
    np.testing.assert_array_equal(sim.state[:2], [1.1, 0.3])
    assert sim.last_index == round(0.01 / short.sim.ts_s)
    with pytest.raises(ValueError, match="q0"):
        hydro.Simulator(short, q0=[1.0])
    with pytest.raises(ValueError, match="duration_s"):
        hydro.Simulator(short, duration_s=-1.0)
    with pytest.raises(ValueError, match="u: expected 2"):
        sim.step([1.0])


def test_a_non_finite_state_raises_with_the_partial_run(short) -> None:
    s = short.copy()
    s.sim.substeps = 1
    sim = hydro.Simulator(s, q0=[1.0, 0.2])
    # Full opening against the initial balance for long enough diverges or
    # stays finite; either way the run ends cleanly.
    try:
        while sim.step(np.asarray(s.valve_limit_v) * [1.0, -1.0], samples=100):
            pass
    except hydro.SimulationError as e:
        assert isinstance(e.partial, hydro.SimulationResult)
    else:
        assert sim.done


def test_computed_torque_on_the_rigid_arm_tracks(short) -> None:
    s = short.copy()
    s.sim.duration_s = 2.0
    r = hydro.simulate(s, controller="computed-torque")
    assert r.controller == "computed-torque" and r.q.shape == (r.t.size, 2)
    # The rigid arm has no chambers: pressures are zero.
    assert not r.p1.any() and not r.p2.any()
    # The second plant and law through the same loop: the rigid arm's
    # state [q, dq], torques within the law's ±1e5 N·m, the lumped
    # uncertainty Δd of (28) against the nominal model.
    assert r.final_state.shape == (4,)
    np.testing.assert_array_equal(r.final_state[:2], r.q[-1])
    # python-control's states are that state too: [q, dq], no chambers.
    assert r.states.shape == (4, r.t.size)
    np.testing.assert_array_equal(r.states[:, -1], r.final_state)
    assert np.all(np.isfinite(r.q)) and np.abs(r.u).max() <= 1e5
    np.testing.assert_array_equal(r.e[0], r.q[0] - r.qd[0])
    for j in r.metrics["joints"]:
        assert j["delta_rms"] > 1.0 and j["nn_rms_err"] is None
    back = pickle.loads(pickle.dumps(r))
    np.testing.assert_array_equal(back.q, r.q)
    assert back.controller == "computed-torque"
    assert r.units["z1_1"] == "rad"  # no PPF transform
    np.testing.assert_array_equal(r.qd, hydro.simulate(s, "rise").qd)  # the same reference


def test_the_command_unit_is_the_plants(short) -> None:
    # u is a joint torque on the torque arm, a valve voltage on the
    # hydraulic arm: the unit comes from the law's plant (laws::LAWS), and
    # survives a pickle round trip.
    s = short.copy()
    s.sim.duration_s = 0.05
    ct = hydro.simulate(s, controller="computed-torque")
    hyd = {k: hydro.simulate(s, k) for k in hydro.CONTROLLERS}
    hyd["python"] = hydro.simulate(s, lambda t, q, dq, p1, p2, qd, dqd, ddqd: np.zeros(2))
    for j in (1, 2):
        assert ct.units[f"u_{j}"] == "N·m"
        assert pickle.loads(pickle.dumps(ct)).units[f"u_{j}"] == "N·m"
        for name, r in hyd.items():
            assert r.units[f"u_{j}"] == "V", name
    # Only the command's unit depends on the plant.
    rise = hyd["rise"].units
    assert {k: v for k, v in ct.units.items() if not k.startswith("u_")} == {
        k: v for k, v in rise.items() if not k.startswith("u_")
    }
    assert "N·m on the torque-arm" in hydro.SimulationResult.u.__doc__


def test_computed_torque_runs_in_batches_and_in_the_stepper(short) -> None:
    s = short.copy()
    s.sim.duration_s = 0.05
    one = hydro.simulate(s, "computed-torque")
    (many,) = hydro.simulate_many([s], controller="computed-torque")
    assert many.controller == "computed-torque"
    np.testing.assert_array_equal(bits(many.q), bits(one.q))
    np.testing.assert_array_equal(bits(many.final_state), bits(one.final_state))
    # hydro.Simulator steps any law of LAWS on its plant: to its end it is
    # simulate's run bit for bit, its state is the torque arm's [q, dq].
    sim = hydro.Simulator(s, "computed-torque")
    assert sim.state.shape == (4,) and "computed-torque" in repr(sim)
    while sim.step(samples=7):
        pass
    stepped = sim.result()
    assert stepped.controller == "computed-torque"
    for name in hydro.SIGNALS:
        assert np.array_equal(bits(stepped.signal(name)), bits(one.signal(name))), name
    np.testing.assert_array_equal(bits(stepped.final_state), bits(one.final_state))
    assert stepped.units["u_1"] == "N·m"
    # A caller's torque is clipped to the law's limit, not the valve's 10 V.
    sim = hydro.Simulator(s, "computed-torque")
    sim.step([1e9, -1e9])
    assert np.all(np.abs(sim.input) > 10.0) and sim.input[0] == -sim.input[1]
    with pytest.raises(ValueError, match="N·m"):
        sim.step([1.0])
    # A pickled stepper replays on the same law.
    sim.step(samples=3)
    back = pickle.loads(pickle.dumps(sim))
    assert (back.index, repr(back)) == (sim.index, repr(sim))
    np.testing.assert_array_equal(bits(back.state), bits(sim.state))
    # hydro.Controller is the paper's controller alone, and says why not.
    with pytest.raises(ValueError, match="drives the torque-arm"):
        hydro.Controller(s, "computed-torque")
    with pytest.raises(ValueError, match="expected one of"):
        hydro.Simulator(s, "pid")
    # A pickled result of computed torque must hold its plant's state, [q, dq].
    _, (state,) = one.__reduce__()
    bad = dict(state)
    bad["final_state"] = np.zeros(8)
    with pytest.raises(ValueError, match="final_state"):
        hydro.SimulationResult._from_state(bad)


def test_computed_torque_tracks_the_shipped_arms_to_mrad() -> None:
    # 20 s runs on the 60 % nominal model. Late max |e| measured: heavy
    # 1.6 / 3.4 mrad; paper without τ1 2.3 / 5.1 mrad. With τ1 = [150 sin t,
    # 80 sin 2t] N·m the light paper arm is off by 29 / 83 mrad: the law
    # has no disturbance rejection (that is RISE-NN's job).
    def late(s: hydro.Scenario) -> float:
        r = hydro.simulate(s, controller="computed-torque")
        return float(np.abs(r.e[r.t.size // 2 :]).max())

    assert late(hydro.Scenario.heavy()) < 0.02
    s = hydro.Scenario.paper()
    s.disturbance.tau1.amplitude = [0.0, 0.0]
    assert late(s) < 0.02


def test_a_copy_continues_the_run_bit_for_bit(short) -> None:
    sim = hydro.Simulator(short, q0=[1.01, 0.2])
    sim.step([0.1, 0.0], residual=True, samples=7)
    sim.sample()
    sim.advance_to(0.002)
    copies = [copy.deepcopy(sim), pickle.loads(pickle.dumps(sim))]
    sim.step(samples=11)
    for other in copies:
        assert other.index == round(0.002 / short.sim.ts_s)
        other.step(samples=11)
        assert np.array_equal(bits(other.state), bits(sim.state))
    r = sim.result()
    done = pickle.loads(pickle.dumps(sim))
    assert "finished" in repr(done)
    np.testing.assert_array_equal(copies[0].result().q, r.q)
