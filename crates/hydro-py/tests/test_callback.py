"""hydro.simulate(s, controller=fn): a Python callable as the control law of
the closed loop (hydro-py callback.rs on hydro-sim's Simulator)."""

from __future__ import annotations

import numpy as np
import pytest

import hydro


def pd(kp: float, kd: float):
    """A PD law on the tracking error, in volts."""

    def law(t, q, dq, p1, p2, qd, dqd, ddqd):
        return -kp * (q - qd) - kd * (dq - dqd)

    return law


def test_a_callable_runs_the_loop_and_sees_every_sample(short) -> None:
    seen: list[tuple[float, tuple[int, ...]]] = []

    def law(t, q, dq, p1, p2, qd, dqd, ddqd):
        for a in (q, dq, p1, p2, qd, dqd, ddqd):
            assert a.shape == (2,) and a.dtype == np.float64
        seen.append((t, q.shape))
        return pd(200.0, 5.0)(t, q, dq, p1, p2, qd, dqd, ddqd)

    r = hydro.simulate(short, controller=law)
    k_end = round(short.sim.duration_s / short.sim.ts_s)
    assert len(seen) == k_end + 1
    np.testing.assert_allclose([t for t, _ in seen], np.arange(k_end + 1) * short.sim.ts_s, rtol=1e-12)
    assert r.controller == "python" and r.scenario_name == short.name
    assert len(r) == k_end // short.sim.record_every + 1
    # Recorded against the same reference as the built-in laws.
    np.testing.assert_array_equal(r.qd, hydro.simulate(short, "rise").qd)
    np.testing.assert_array_equal(r.e, r.q - r.qd)
    # The law tracks: the error shrinks from its initial value.
    assert np.abs(r.e[-50:]).max() < np.abs(r.e).max()
    assert set(r.metrics) == {"joints", "latch", "at_limits", "wall_s"}


def test_the_command_is_clipped_to_the_valve_limit(short) -> None:
    limit = np.asarray(short.valve_limit_v)
    r = hydro.simulate(short, controller=lambda t, *a: 10.0 * limit * np.array([1.0, -1.0]))
    np.testing.assert_array_equal(r.u, np.broadcast_to(limit * np.array([1.0, -1.0]), r.u.shape))
    for j in r.metrics["joints"]:
        assert j["saturated_s"] == pytest.approx(short.sim.duration_s, abs=short.sim.ts_s)


def test_an_exception_of_the_callable_stops_the_run_with_the_partial_result(short) -> None:
    class Boom(RuntimeError):
        pass

    def law(t, q, *rest):
        if t >= 0.1:
            raise Boom("at 0.1 s")
        return np.zeros(2)

    with pytest.raises(Boom) as info:
        hydro.simulate(short, controller=law)
    partial = info.value.partial
    assert isinstance(partial, hydro.SimulationResult) and partial.controller == "python"
    assert 0.09 < partial.t[-1] <= 0.1 + 1e-12


@pytest.mark.parametrize(
    "ret, match",
    [([0.0], "expected 2 numbers"), ("ab", "expected 2 numbers"), ([0.0, float("nan")], "not finite")],
)
def test_a_bad_command_is_a_value_error(short, ret, match) -> None:
    with pytest.raises(ValueError, match=match):
        hydro.simulate(short, controller=lambda *a: ret)


def test_a_controller_that_is_neither_a_name_nor_a_callable_is_a_type_error(short) -> None:
    with pytest.raises(TypeError, match="a controller name or a callable"):
        hydro.simulate(short, controller=3)  # type: ignore[arg-type]
