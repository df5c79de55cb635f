"""Errors (hydro-py's error module): every bad input raises a documented
Python exception, never a Rust panic or a crash."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest

import hydro


def test_exception_hierarchy() -> None:
    assert issubclass(hydro.ConfigError, ValueError)
    assert issubclass(hydro.SimulationError, RuntimeError)
    assert hydro.ConfigError.__module__ == "hydro"


@pytest.mark.parametrize(
    ("path", "value", "field"),
    [
        (("ppf", "mu_inf"), -0.05, "ppf.mu_inf"),
        (("ppf", "mu_inf"), float("nan"), "ppf.mu_inf"),
        (("ppf", "mu0"), 0.01, "ppf"),  # mu0 must exceed mu_inf
        (("gains", "beta2"), [0.1, -0.1], "gains.beta2"),
        (("arm", "mass_kg"), [8.0, float("inf")], "arm.mass_kg"),
        (("valve_limit_v",), [10.0, 0.0], "valve_limit_v"),
        (("sim", "ts_s"), 0.0, "sim.ts_s"),
        (("initial", "q_rad"), [1.5, 0.1], "initial.q_rad"),  # Remark 1
    ],
)
def test_invalid_fields_raise_config_error_naming_the_field(paper, path, value, field) -> None:
    table = getattr(paper, path[0]) if len(path) == 2 else paper
    setattr(table, path[-1], value)  # stored: checked on use
    for use in (
        paper.validate,
        lambda: hydro.simulate(paper),
        lambda: hydro.Controller(paper),
        lambda: hydro.Plant(paper),
        lambda: hydro.simulate_many([paper]),
    ):
        with pytest.raises(hydro.ConfigError) as info:
            use()
        assert info.value.field.startswith(field), (info.value.field, field)
        assert field.split(".")[0] in str(info.value)
        assert info.value.reason


def test_joint_table_errors_name_the_joint(paper) -> None:
    paper.hydraulics.joints[1].valve_gain = -1.0
    with pytest.raises(hydro.ConfigError, match=r"hydraulics\.joints\[1\]\.valve_gain"):
        paper.validate()


def test_unsupported_joint_count(paper) -> None:
    # The joint count is the length of arm.link_length_m: 4 is refused at once
    # (every per-joint value of a scenario has one length, checked on assignment).
    before = paper.to_toml()
    with pytest.raises(hydro.ConfigError) as info:
        paper.arm.link_length_m = [0.7, 0.5, 0.4, 0.3]
    assert info.value.field == "arm.link_length_m"
    assert "supported joint counts are 1, 2, 3 and 6" in info.value.reason
    assert paper.to_toml() == before
    text = before.replace("link_length_m = [0.7, 0.55]", "link_length_m = [0.7, 0.5, 0.4, 0.3]")
    assert text != before
    with pytest.raises(hydro.ConfigError) as info:
        hydro.Scenario.from_toml_str(text)
    assert info.value.field == "arm.link_length_m"


@pytest.mark.parametrize(
    ("path", "value", "field"),
    [
        (("sim", "substeps"), 2.5, "sim.substeps"),
        (("gains", "k1"), "fast", "gains.k1"),
        (("gains", "k1"), ["a", "b"], "gains.k1"),
        (("gains", "k1"), [5.0, 5.0, 5.0], "gains.k1"),  # one value per joint
        (("gains", "k9"), [1.0, 1.0], "gains.k9"),
        (("hydraulics", "joints"), 3.0, "hydraulics.joints"),
    ],
)
def test_ill_typed_assignments_are_rejected_at_once(paper, path, value, field) -> None:
    before = paper.to_toml()
    with pytest.raises(hydro.ConfigError) as info:
        setattr(getattr(paper, path[0]), path[1], value)
    assert info.value.field == field
    assert paper.to_toml() == before  # nothing changed


def test_unknown_attributes_and_unstorable_values(paper) -> None:
    with pytest.raises(AttributeError, match="k9"):
        paper.gains.k9  # noqa: B018
    with pytest.raises(TypeError):
        paper.gains.k1 = object()
    with pytest.raises(TypeError):
        paper.gains.k1 = np.array([1 + 2j, 3j])
    with pytest.raises(IndexError):
        paper.hydraulics.joints[2]  # noqa: B018


def test_file_errors(tmp_path) -> None:
    with pytest.raises(FileNotFoundError) as missing:
        hydro.Scenario.from_toml(tmp_path / "missing.toml")
    assert missing.value.filename == str(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text(hydro.Scenario.paper().to_toml().replace("mu0 = 0.8", "mu0 = -0.8"))
    with pytest.raises(hydro.ConfigError, match="ppf.mu0") as info:
        hydro.Scenario.from_toml(bad)
    assert info.value.file == str(bad)
    with pytest.raises(hydro.ConfigError, match="unknown field"):
        hydro.Scenario.from_toml_str(hydro.Scenario.paper().to_toml() + "\n[extra]\nx = 1\n")


def test_unknown_controller_kind(paper) -> None:
    for call in (
        lambda: hydro.simulate(paper, "pid"),
        lambda: hydro.Controller(paper, controller="pid"),
        lambda: hydro.simulate_many([paper], controller="pid"),
    ):
        with pytest.raises(ValueError, match="unknown controller `pid`") as info:
            call()
        assert not isinstance(info.value, hydro.ConfigError)
    # simulate runs every law of the registry, and says so.
    with pytest.raises(ValueError, match=", ".join(hydro.LAWS)):
        hydro.simulate(paper, "pid")


def test_bad_arguments(paper) -> None:
    with pytest.raises(ValueError, match="adaptive_rtol"):
        hydro.simulate(paper, adaptive_rtol=-1e-6)
    with pytest.raises(ValueError, match="threads"):
        hydro.simulate_many([paper], threads=0)
    with pytest.raises(TypeError, match=r"scenarios\[1\]: expected a Scenario or the path"):
        hydro.simulate_many([paper, 42])  # type: ignore[list-item]
    with pytest.raises(TypeError):
        hydro.simulate(42)  # type: ignore[arg-type]
    p = hydro.Plant(paper)
    x, u = p.initial_state(), np.zeros(2)
    with pytest.raises(ValueError, match="dt: must be finite"):
        p.step(0.0, x, u, float("nan"))


ARGS = ("q", "dq", "p1", "p2", "qd", "dqd", "ddqd", "dddqd")


@pytest.mark.parametrize("arg", ARGS)
def test_controller_shape_and_dtype_errors(paper, arg) -> None:
    c = hydro.Controller(paper)
    good = {a: np.zeros(2) for a in ARGS}
    for bad, shape in ((np.zeros(3), "(3,)"), (np.zeros((2, 1)), "(2, 1)"), (1.0, "()"), ([], "(0,)")):
        with pytest.raises(ValueError, match=rf"{arg}: expected shape \(2,\), got {re_escape(shape)}"):
            c.update(**{**good, arg: bad}, t=0.0, dt=1e-4)
    for bad in (["a", "b"], [None, None], "ab", {"q": 1}):
        with pytest.raises(TypeError, match=arg):
            c.update(**{**good, arg: bad}, t=0.0, dt=1e-4)
    with pytest.raises(TypeError):
        c.update(**good, t="now", dt=1e-4)  # type: ignore[arg-type]


def re_escape(s: str) -> str:
    import re

    return re.escape(s)


def test_plant_shape_errors(paper) -> None:
    p = hydro.Plant(paper)
    x = p.initial_state()
    with pytest.raises(ValueError, match=r"x: expected shape \(8,\), got \(6,\)"):
        p.derivative(0.0, x[:6], np.zeros(2))
    with pytest.raises(ValueError, match=r"u: expected shape \(2,\), got \(1,\)"):
        p.step(0.0, x, [1.0], 1e-4)
    with pytest.raises(ValueError, match=r"q: expected shape \(2,\)"):
        p.mass_matrix(np.zeros(3))
    with pytest.raises(ValueError, match=r"dq: expected shape \(2,\)"):
        p.coriolis(np.zeros(2), np.zeros((2, 2)))
    with pytest.raises(TypeError, match="dq"):
        p.friction(["x", "y"])


def test_a_plant_step_too_coarse_for_the_stops_is_refused(paper) -> None:
    paper.sim.ts_s = 0.01
    with pytest.raises(hydro.ConfigError, match=r"physics\.stop_stiffness\[0\].*sim\.substeps"):
        hydro.simulate(paper, "rise")


def test_simulation_error_carries_time_and_partial_run(paper) -> None:
    # RK4 at 100 Hz is unstable on the stiff pressure dynamics: the state blows
    # up (on the ideal plant: the physical one refuses a step that coarse).
    paper.physics.model = "ideal"
    paper.sim.ts_s = 0.01
    paper.sim.duration_s = 2.0
    paper.sim.record_every = 1
    with pytest.raises(hydro.SimulationError, match="non-finite") as info:
        hydro.simulate(paper, "rise")
    e = info.value
    assert 0.0 < e.t < 2.0 and e.step == round(e.t / 0.01)
    assert isinstance(e.partial, hydro.SimulationResult)
    assert e.partial.t.size == e.step and e.partial.q.shape == (e.step, 2)
    assert e.partial.t[-1] < e.t
    out = hydro.simulate_many([hydro.Scenario.paper(), paper], controller="rise", return_exceptions=True)
    assert isinstance(out[0], hydro.SimulationResult) and out[0].t.size == 20001
    assert isinstance(out[1], hydro.SimulationError) and out[1].t == e.t


def test_no_input_prints_a_rust_panic() -> None:
    code = textwrap.dedent(
        """
        import numpy as np, hydro
        s = hydro.Scenario.paper()
        c, p = hydro.Controller(s), hydro.Plant(s)
        junk = [np.full(2, np.nan), np.full(2, np.inf), np.full(2, -1e308), np.zeros(2), [1, 2]]
        for v in junk:
            for t, dt in ((0.0, 1e-4), (np.nan, 1e-4), (0.0, -1.0), (1e300, np.inf)):
                u = c.update(v, v, v, v, v, v, v, v, t, dt)
                assert np.all(np.isfinite(u)), u
                p.derivative(t, np.concatenate([v, v, v, v]), v)
                p.mass_matrix(v); p.coriolis(v, v); p.gravity(v); p.friction(v); p.reference(t)
        for bad in ("", "x", None, [[1]], np.zeros((2, 2)), object()):
            for call in (lambda: c.update(bad, *[np.zeros(2)] * 7, 0.0, 1e-4),
                         lambda: p.step(0.0, bad, np.zeros(2), 1e-4)):
                try:
                    call()
                except (TypeError, ValueError):
                    pass
        try:
            s.arm.link_length_m = []  # 0 joints: refused at once
        except hydro.ConfigError:
            pass
        s.arm.mass_kg = [np.nan, -1.0]
        for make in (hydro.Plant, hydro.Controller, hydro.simulate):
            try:
                make(s)
            except hydro.ConfigError:
                pass
        print("ok")
        """
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "ok"
    assert "panicked" not in proc.stderr and "RUST_BACKTRACE" not in proc.stderr


def test_check_gains_reports_the_theorems_conditions():
    r = hydro.check_gains(hydro.Scenario.paper())
    # The paper's gains: step-1 margin about 3 (SPEC.md 2.7a) and Λ feasible
    # with Lyapunov weights for SPEC's ϖ = ς5 ≈ 126 < k2² kr1 (a lower bound
    # of what Lemma 2 needs: with ρ in h's bound, ς5 ≈ 1.3e4 and Λ fails),
    # but β1, β2 far below (51)-(52), so the report lists failures.
    assert abs(r["step1"]["margin_true"] - 3.0) < 0.1
    assert r["step1"]["holds"] is True
    assert all(lam["holds"] and lam["basis"] == "lower-bound" for lam in r["lambda"])
    assert not any(lam["holds_with_rho"] for lam in r["lambda"])
    assert abs(r["lemma2"][0]["varsigma5"] - 126.0) < 1.0
    assert [c["basis"] for c in r["condition_52"]] == ["estimate", "estimate"]
    assert r["estimator"] == "observer"
    assert r["failures"] and all(isinstance(f, str) for f in r["failures"])
    assert "step-1 margin" in r["text"]
    # The suggested gains were run: the valve check is part of the report.
    v = r["suggestion"]["valve"]
    assert v["finite"] is True and len(v["max_abs_u"]) == 2
    quick = hydro.check_gains(hydro.Scenario.paper(), simulate=False)
    assert [c["basis"] for c in quick["condition_52"]] == ["lower-bound", "lower-bound"]
    assert quick["suggestion"]["valve"] is None


def test_check_gains_rejects_bad_options():
    with pytest.raises(hydro.ConfigError) as e:
        hydro.check_gains(hydro.Scenario.paper(), envelope_margin=1.5)
    assert "envelope_margin" in str(e.value)


def test_an_assignment_that_breaks_another_key_names_that_key(paper) -> None:
    """Review of the schema: a new joint count was blamed on the key just
    set (`arm.link_length_m: expected 3 values, got 2`, for the 3 given)."""
    with pytest.raises(hydro.ConfigError) as info:
        paper.arm.link_length_m = [0.7, 0.55, 0.5]
    assert info.value.field != "arm.link_length_m"
    assert "n = 3, the length of `arm.link_length_m`" in info.value.reason
    assert "after the assignment to `arm.link_length_m`" in info.value.reason
    # A variant's table refuses unknown keys from Python as from a file.
    with pytest.raises(hydro.ConfigError) as info:
        paper.ppf.edge = {"relaxed": {"margin": 0.2, "margn": 0.1}}
    assert info.value.field.startswith("ppf.edge") and "margn" in info.value.reason
