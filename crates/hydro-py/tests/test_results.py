"""Complete results (issue 13, item 4): the whole state and reference
recorded, the scenario carried, read-only arrays, python-control's names,
units."""

from __future__ import annotations

import numpy as np
import pytest

import hydro


def test_joint_and_desired_rates_are_recorded_so_the_state_trajectory_rebuilds(short) -> None:
    short.sim.record_every = 1
    short.sim.duration_s = 0.01
    r = hydro.simulate(short)
    p = hydro.Plant(short)
    ts = short.sim.ts_s
    # The recorded [q, dq, p1, p2] is the plant's state at each sample: one
    # plant step from sample k under the recorded u lands on sample k + 1
    # (the controller's u is held over the sample, substeps = 1).
    assert short.sim.substeps == 1
    x = r.states
    for k in range(0, r.t.size - 1, 17):
        np.testing.assert_array_equal(p.step(r.t[k], x[:, k], r.u[k], ts), x[:, k + 1])
    np.testing.assert_array_equal(x[:, -1], r.final_state)
    # The recorded reference is the scenario's trajectory and its derivatives.
    for k in (0, 33, r.t.size - 1):
        qd, dqd, ddqd, _ = p.reference(r.t[k])
        np.testing.assert_array_equal(r.qd[k], qd)
        np.testing.assert_array_equal(r.dqd[k], dqd)
        np.testing.assert_array_equal(r.ddqd[k], ddqd)


def test_result_carries_its_scenario_as_a_copy(short) -> None:
    short.gains.k1 = [11.0, 12.0]
    r = hydro.simulate(short)
    assert r.scenario == short and list(r.scenario.gains.k1) == [11.0, 12.0]
    short.gains.k1 = [1.0, 1.0]  # changing the caller's scenario changes nothing
    assert list(r.scenario.gains.k1) == [11.0, 12.0]
    s = r.scenario
    s.gains.k1 = [3.0, 3.0]  # nor does changing the copy the result hands out
    assert list(r.scenario.gains.k1) == [11.0, 12.0]
    np.testing.assert_array_equal(hydro.simulate(r.scenario).q, hydro.simulate(r.scenario).q)


def test_result_arrays_are_read_only(short) -> None:
    r = hydro.simulate(short)
    for name in ("final_state",) + hydro.SIGNALS:
        a = getattr(r, name)
        assert not a.flags.writeable, name
        with pytest.raises(ValueError, match="read-only"):
            a[0] = 1.0
    for alias in ("outputs", "inputs", "states"):
        assert not getattr(r, alias).flags.writeable, alias
    with pytest.raises(ValueError):
        r.q.flags.writeable = True  # it does not own its buffer's permission back


def test_python_control_aliases(short) -> None:
    r = hydro.simulate(short)
    k, n = r.t.size, 2
    assert r.time is r.t
    assert r.outputs.shape == (n, k) and np.shares_memory(r.outputs, r.q)
    np.testing.assert_array_equal(r.outputs, r.q.T)
    assert r.inputs.shape == (n, k)
    np.testing.assert_array_equal(r.inputs, r.u.T)
    assert r.states.shape == (4 * n, k)
    np.testing.assert_array_equal(r.states, np.vstack([r.q.T, r.dq.T, r.p1.T, r.p2.T]))


def test_units_name_every_column(short) -> None:
    r = hydro.simulate(short)
    units = r.units
    assert list(units) == ["t"] + [f"{s}_{j}" for s in hydro.SIGNALS[1:] for j in (1, 2)]
    assert (units["t"], units["q_1"], units["dq_2"], units["ddqd_1"], units["p1_1"]) == (
        "s", "rad", "rad/s", "rad/s²", "Pa")
    assert units["z3_1"] == "N"  # cylinders on the paper arm


def test_to_pandas_carries_units_and_is_a_writable_copy(short) -> None:
    pytest.importorskip("pandas")
    r = hydro.simulate(short)
    df = r.to_pandas()
    assert df.attrs["units"]["dq_1"] == "rad/s"
    df.iloc[0, 0] = 123.0
    assert r.q[0, 0] != 123.0


@pytest.mark.parametrize("controller", ["ppf-rise-nn", "rise-nn", "rise"])
def test_units_follow_the_controllers_error_transform(short, controller) -> None:
    r = hydro.simulate(short, controller)
    ppf = controller == "ppf-rise-nn"
    assert (r.units["z1_1"], r.units["z2_1"], r.units["rho_1"]) == (
        ("1", "1/s", "1/rad") if ppf else ("rad", "rad/s", "1"))
    if not ppf:  # the identity transform: z1 is the error itself, ρ = 1
        np.testing.assert_array_equal(r.z1, r.e)
        assert np.all(r.rho == 1.0)


def test_units_of_a_rotary_joint() -> None:
    s = hydro.Scenario.paper()
    s.sim.duration_s = 0.01
    rotary = [j.actuator == "rotary" for j in s.hydraulics.joints]
    r = hydro.simulate(s)
    for j, rot in enumerate(rotary):
        assert r.units[f"z3_{j + 1}"] == ("N·m" if rot else "N")
    assert any(rotary), "the paper arm's second joint is rotary"


def test_the_signal_attributes_and_the_stub_are_the_signal_table(short) -> None:
    # SimulationResult's signal properties are made from hydro-sim's
    # record::TABLE at import; the stub's marked block must list the same
    # names in the same order (stubtest then checks the stub against the
    # runtime class), so adding a signal to the table fails here until the
    # stub lists it.
    from pathlib import Path

    stub = (Path(hydro.__file__).parent / "_hydro.pyi").read_text()
    block = stub.split("# signals: begin\n", 1)[1].split("# signals: end\n", 1)[0]
    names = [line.split("def ", 1)[1].split("(", 1)[0] for line in block.splitlines() if "def " in line]
    assert tuple(names) == hydro.SIGNALS
    r = hydro.simulate(short)
    for name in hydro.SIGNALS:
        prop = getattr(hydro.SimulationResult, name)
        assert isinstance(prop, property) and prop.__doc__, name
        assert getattr(r, name) is r.signal(name)
    assert "(rad), shape (K, n)" in hydro.SimulationResult.q.__doc__
    assert hydro.SimulationResult.t.__doc__ == "Time (s), shape (K,)."
