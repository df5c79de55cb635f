"""The acceleration estimate inside α̇2 (hydro-core's acceleration module):
selected per scenario, validated by name, a measured acceleration through
Controller.update(ddq=...), the oracle in simulation, and the α̇2-error
metrics of every run."""

from __future__ import annotations

import numpy as np
import pytest

import hydro


def measurement(plant: hydro.Plant, t: float = 0.0) -> list[np.ndarray]:
    x = plant.initial_state()
    n = plant.n_joints
    return [x[:n], x[n : 2 * n], x[2 * n : 3 * n], x[3 * n :], *plant.reference(t)]


def test_shipped_scenarios_declare_the_observer(paper) -> None:
    assert paper.acceleration.keys() == ["observer"]
    np.testing.assert_array_equal(paper.acceleration.observer.bandwidth_rad_s, [300.0, 300.0])


@pytest.mark.parametrize(
    ("value", "field"),
    [
        ("magic", "acceleration"),
        ({"observer": {"bandwidth_rad_s": [300.0, 0.0]}}, "acceleration.observer.bandwidth_rad_s"),
        (
            {"observer": {"bandwidth_rad_s": [300.0, float("nan")]}},
            "acceleration.observer.bandwidth_rad_s",
        ),
        ({"observer": {"bandwidth_rad_s": [300.0]}}, "acceleration.observer.bandwidth_rad_s"),
        ({"observer": {}}, "acceleration.observer"),
    ],
)
def test_bad_estimator_settings_are_rejected_by_name(paper, value, field) -> None:
    with pytest.raises((hydro.ConfigError, ValueError, TypeError)) as e:
        paper.acceleration = value
        paper.validate()
    assert field in str(e.value)


def test_an_estimator_is_a_name_or_the_observer_with_its_bandwidths(paper) -> None:
    # Was: `estimator = "nominal"` beside a bandwidth was refused at validation;
    # the core type cannot hold both, so the estimator is one value.
    paper.acceleration = "nominal"
    assert paper.acceleration == "nominal"
    paper.validate()
    paper.acceleration = {"observer": {"bandwidth_rad_s": [200.0, 100.0]}}
    np.testing.assert_array_equal(paper.acceleration.observer.bandwidth_rad_s, [200.0, 100.0])
    paper.validate()
    # The oracle is the core's `measured` estimator (the plant's true q̈).
    paper.acceleration = "measured"
    paper.validate()


def test_metrics_carry_the_alpha2_dot_error(short) -> None:
    errors = {}
    for kind in ("observer", "nominal", "measured"):
        if kind != "observer":
            short.acceleration = kind
        j = hydro.simulate(short).metrics["joints"]
        for m in j:
            for key in ("alpha2_dot_rms", "alpha2_dot_err_rms", "alpha2_dot_err_max", "z3_rms"):
                assert np.isfinite(m[key]) and m[key] >= 0.0, (kind, key)
        errors[kind] = [m["alpha2_dot_err_rms"] for m in j]
    # The oracle's α̇2 is the true one; the observer's error is far below
    # the nominal model's (about 200x on the paper scenario).
    assert errors["measured"] == [0.0, 0.0]
    assert all(o < 0.05 * n for o, n in zip(errors["observer"], errors["nominal"]))


def test_a_measured_acceleration_replaces_the_estimate(paper) -> None:
    c, p = hydro.Controller(paper), hydro.Plant(paper)
    m = measurement(p)
    c.update(*m, 0.0, 1e-4)
    d0 = c.diagnostics
    c.reset()
    a = d0["ddq_hat"] + np.array([3.0, -2.0])
    c.update(*m, 0.0, 1e-4, ddq=a)
    d1 = c.diagnostics
    np.testing.assert_array_equal(d1["ddq_hat"], a)
    # α̇2 is affine in the acceleration with the reported slope.
    np.testing.assert_allclose(
        d1["alpha2_dot"], d0["alpha2_dot"] + d0["alpha2_dot_slope"] * (a - d0["ddq_hat"]), rtol=1e-9
    )
    with pytest.raises(ValueError, match=r"\(2,\)"):
        c.update(*m, 1e-4, 1e-4, ddq=[1.0])


def test_the_oracle_needs_an_acceleration_in_a_user_loop(paper) -> None:
    paper.acceleration = "measured"
    c, p = hydro.Controller(paper), hydro.Plant(paper)
    c.update(*measurement(p), 0.0, 1e-4)
    flags = c.diagnostics["flags"]
    assert flags["acceleration_missing"] is True and flags["nominal"] is False
    c.update(*measurement(p), 1e-4, 1e-4, ddq=np.zeros(2))
    assert c.diagnostics["flags"]["acceleration_missing"] is False


def test_observer_state_is_in_the_snapshot(paper) -> None:
    c, p = hydro.Controller(paper), hydro.Plant(paper)
    assert c.state["observer_primed"] is False
    c.update(*measurement(p), 0.0, 1e-4)
    s = c.state
    assert s["observer_primed"] is True
    assert s["observer_v_hat"].shape == (2,) and s["observer_d_hat"].shape == (2,)
