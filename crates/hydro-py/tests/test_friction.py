"""Issue 13, item 5: the friction list, one test per case, named after it.

Each test fails on the behaviour before the fix (noted in its docstring).
The Gym cases are in test_gym.py (``test_gym_*``).
"""

from __future__ import annotations

import errno
import os
import re
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import hydro
from conftest import REPO

PAPER_TOML = REPO / "scenarios" / "paper_2dof.toml"


# ---- Scenario.excavator() ----


def test_scenario_excavator_exists_in_python() -> None:
    """Was: AttributeError (only paper() and heavy())."""
    s = hydro.Scenario.excavator()
    assert s.n_joints == 3 and s.name == "excavator_3dof"
    assert s == hydro.Scenario.from_toml(REPO / "scenarios" / "excavator_3dof.toml")
    assert "excavator" in dir(s)
    c, p = hydro.Controller(s), hydro.Plant(s)
    assert c.n_joints == p.n_joints == 3


def test_shipped_scenarios_by_name_equal_their_files() -> None:
    names = hydro.Scenario.shipped_names()
    assert names[:3] == ["paper", "heavy", "excavator"]
    files = {p.stem: p for p in (REPO / "scenarios").glob("*.toml")}
    for name in names:
        s = hydro.Scenario.shipped(name)
        assert s == hydro.Scenario.from_toml(files[s.name]), name
    assert hydro.Scenario.shipped("paper") == hydro.Scenario.paper()
    with pytest.raises(ValueError, match="no shipped scenario `nope` \\(shipped: paper, heavy"):
        hydro.Scenario.shipped("nope")


# ---- controller= in Controller, as in simulate ----


def test_controller_takes_the_controller_keyword_like_simulate() -> None:
    """Was: Controller(s, controller=...) a TypeError (the keyword was kind=)."""
    s = hydro.Scenario.paper()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        c = hydro.Controller(s, controller="rise")
        assert hydro.Controller(s, "rise-nn").controller == "rise-nn"  # positional, as before
    assert c.controller == c.kind == "rise" and repr(c) == "<hydro.Controller rise: 2 joints>"
    assert hydro.Controller(s).controller == "ppf-rise-nn"


def test_controller_kind_keyword_still_works_with_a_deprecation_warning() -> None:
    s = hydro.Scenario.paper()
    with pytest.warns(DeprecationWarning, match="use controller="):
        c = hydro.Controller(s, kind="rise")
    assert c.controller == "rise"
    with pytest.raises(TypeError, match="controller="):
        hydro.Controller(s, controller="rise", kind="rise")


# ---- a TOML path wherever a scenario goes ----


@pytest.mark.parametrize("as_path", [str, Path], ids=["str", "PathLike"])
def test_plant_simulate_simulate_many_check_gains_take_a_toml_path(as_path) -> None:
    """Was: only Controller took a path; Plant and simulate raised TypeError."""
    path = as_path(PAPER_TOML)
    paper = hydro.Scenario.paper()
    x = hydro.Plant(paper).initial_state()
    np.testing.assert_array_equal(hydro.Plant(path).initial_state(), x)
    short = hydro.Scenario.paper()
    short.sim.duration_s = 0.01
    tmp = REPO / "target" / f"friction-{os.getpid()}.toml"
    tmp.parent.mkdir(exist_ok=True)
    tmp.write_text(short.to_toml())
    try:
        r = hydro.simulate(as_path(tmp), "rise")
        np.testing.assert_array_equal(r.q, hydro.simulate(short, "rise").q)
        many = hydro.simulate_many([short, as_path(tmp)], controller="rise", threads=1)
        np.testing.assert_array_equal(many[0].q, many[1].q)
    finally:
        tmp.unlink()
    report = hydro.check_gains(path, samples=11, simulate=False)
    assert report["text"] == hydro.check_gains(paper, samples=11, simulate=False)["text"]
    assert hydro.Controller(path).n_joints == 2
    for call in (hydro.Plant, hydro.simulate, hydro.check_gains, hydro.Controller):
        with pytest.raises(TypeError, match="expected a Scenario or the path"):
            call(3.5)  # type: ignore[arg-type]


# ---- a missing file is FileNotFoundError ----


@pytest.mark.parametrize(
    "call",
    [
        hydro.Scenario.from_toml,
        hydro.Controller,
        hydro.Plant,
        hydro.simulate,
        hydro.check_gains,
        lambda p: hydro.simulate_many([p]),
    ],
    ids=["from_toml", "Controller", "Plant", "simulate", "check_gains", "simulate_many"],
)
def test_missing_file_raises_file_not_found_error(tmp_path, call) -> None:
    """Was: ConfigError with field "(file)"."""
    missing = tmp_path / "missing.toml"
    with pytest.raises(FileNotFoundError) as info:
        call(missing)
    assert not isinstance(info.value, hydro.ConfigError)
    assert info.value.errno == errno.ENOENT and info.value.filename == str(missing)
    assert info.value.strerror == os.strerror(errno.ENOENT)


def test_other_io_errors_are_os_errors(tmp_path) -> None:
    with pytest.raises(IsADirectoryError) as info:
        hydro.Scenario.from_toml(tmp_path)
    assert info.value.errno == errno.EISDIR and info.value.filename == str(tmp_path)
    if os.geteuid() != 0:  # root reads anything
        locked = tmp_path / "locked.toml"
        locked.write_text(hydro.Scenario.paper().to_toml())
        locked.chmod(0)
        with pytest.raises(PermissionError):
            hydro.Plant(locked)
    # A file that opens but does not parse is still a ConfigError.
    bad = tmp_path / "bad.toml"
    bad.write_text("[gains\n")
    with pytest.raises(hydro.ConfigError):
        hydro.Scenario.from_toml(bad)
    # simulate_many's return_exceptions puts the OSError in its place.
    out = hydro.simulate_many([tmp_path / "missing.toml"], return_exceptions=True)
    assert len(out) == 1 and isinstance(out[0], FileNotFoundError)


# ---- TOML error fields carry their table prefix ----


def test_toml_error_fields_carry_their_table_prefix() -> None:
    """Was: ``foo``, not ``gains.foo`` (and ``kappa`` for a missing ``ppf.kappa``)."""
    text = hydro.Scenario.paper().to_toml()
    cases = [
        (text.replace("[gains]", "[gains]\nfoo = 1.0"), "gains.foo"),
        (text.replace("kappa = 2.0\n", ""), "ppf.kappa"),
        (text.replace("k1 = [", 'k1 = ["a", '), "gains.k1"),
    ]
    for toml, field in cases:
        assert toml != text
        with pytest.raises(hydro.ConfigError) as info:
            hydro.Scenario.from_toml_str(toml)
        assert info.value.field == field, info.value
        assert f"field `{field}`" in str(info.value) and "line" in info.value.reason
    # A whole table assigned from Python names the key inside it.
    s = hydro.Scenario.paper()
    gains = s.gains.to_dict()
    with pytest.raises(hydro.ConfigError) as info:
        s.gains = {**gains, "foo": 1.0}
    assert info.value.field == "gains.foo"
    del gains["k2"]
    with pytest.raises(hydro.ConfigError) as info:
        s.gains = gains
    assert info.value.field == "gains.k2"
    joints = s.hydraulics.joints.to_list()
    joints[1]["bogus"] = 1.0
    with pytest.raises(hydro.ConfigError) as info:
        s.hydraulics.joints = joints
    assert info.value.field == "hydraulics.joints[1].bogus"


# ---- mu_inf > mu0 names mu_inf ----


def test_mu_inf_above_mu0_names_mu_inf() -> None:
    """Was: ``field `ppf.mu0`: lower bound must be below upper bound``."""
    s = hydro.Scenario.paper()
    s.ppf.mu_inf = 0.9  # above mu0 = 0.8
    with pytest.raises(hydro.ConfigError) as info:
        s.validate()
    assert info.value.field == "ppf.mu_inf"
    assert "ppf.mu0" in info.value.reason


# ---- threads=-1 is a ValueError ----


def test_simulate_many_negative_threads_is_a_value_error(short) -> None:
    """Was: OverflowError ("can't convert negative int to unsigned")."""
    for bad in (-1, 0, -(2**70)):
        with pytest.raises(ValueError, match="threads: must be at least 1") as info:
            hydro.simulate_many([short], threads=bad)
        assert not isinstance(info.value, OverflowError)
    with pytest.raises(TypeError, match="threads: expected an integer"):
        hydro.simulate_many([short], threads=1.5)  # type: ignore[arg-type]
    short.sim.duration_s = 0.01
    assert len(hydro.simulate_many([short], threads=2**70)) == 1  # capped at the batch
    assert len(hydro.simulate_many([short], threads=np.int64(1))) == 1


# ---- lists as fast as arrays (correctness only here: no timed assertions) ----


def test_list_arguments_give_the_array_results() -> None:
    s = hydro.Scenario.paper()
    p = hydro.Plant(s)
    x = p.initial_state()
    ref = p.reference(0.3)
    arrays = [*x.reshape(4, 2), *ref]
    a, b, c = hydro.Controller(s), hydro.Controller(s), hydro.Controller(s)
    for k in range(3):
        t = k * 1e-4
        u = a.update(*arrays, t, 1e-4)
        np.testing.assert_array_equal(b.update(*[v.tolist() for v in arrays], t, 1e-4), u)
        np.testing.assert_array_equal(c.update(*[tuple(v.tolist()) for v in arrays], t, 1e-4), u)
    u = np.array([1.5, -2.0])
    np.testing.assert_array_equal(p.step(0.0, x.tolist(), [1.5, -2], 1e-4), p.step(0.0, x, u, 1e-4))
    np.testing.assert_array_equal(p.gravity([1, True]), p.gravity(np.array([1.0, 1.0])))
    # Mixed items (NumPy scalars, ints beyond f64) take NumPy's path.
    np.testing.assert_array_equal(p.gravity([np.float32(0.5), 1]), p.gravity([0.5, 1.0]))
    # The errors are NumPy's path's, as before.
    with pytest.raises(ValueError, match=r"q: expected shape \(2,\), got \(3,\)"):
        p.gravity([0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"got \(2, 1\)"):
        p.gravity([[0.0], [0.0]])
    with pytest.raises(TypeError, match="q: expected a float64-convertible array"):
        p.gravity(["a", "b"])
    with pytest.raises(TypeError):
        p.gravity([10**400, 0])
    with pytest.raises(TypeError):
        p.gravity([1 + 2j, 0.0])


# ---- the README's Python examples pass mypy --strict and run ----


def _readme_python_blocks() -> list[str]:
    blocks = []
    for readme in (REPO / "README.md", REPO / "crates" / "hydro-py" / "README.md"):
        blocks += re.findall(r"^```python\n(.*?)^```", readme.read_text(), re.S | re.M)
    return blocks


def test_readme_python_examples_pass_mypy_strict_and_run(tmp_path) -> None:
    """Was: the step-by-step example failed ``mypy --strict`` (star-unpacked
    arrays before ``t=``/``dt=``: "Too many arguments for update")."""
    pytest.importorskip("mypy")
    blocks = _readme_python_blocks()
    assert blocks, "no ```python blocks in the READMEs"
    script = tmp_path / "readme_example.py"
    script.write_text("\n\n".join(blocks))
    checked = subprocess.run(
        [sys.executable, "-m", "mypy", "--strict", "--no-incremental", str(script)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert checked.returncode == 0, checked.stdout + checked.stderr
    env = {**os.environ, "MPLBACKEND": "Agg"}
    ran = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, cwd=tmp_path, env=env)
    assert ran.returncode == 0, ran.stderr


# ---- plots: titles only if asked, figsize, axes, clean legends, closed figures ----


@pytest.fixture(scope="module")
def runs() -> dict[str, hydro.SimulationResult]:
    s = hydro.Scenario.paper()
    s.sim.duration_s = 0.2
    return {k: hydro.simulate(s, k) for k in hydro.CONTROLLERS}


def test_plots_have_no_fig_n_titles_unless_asked(runs) -> None:
    """Was: every figure had a "Fig. N: ..." suptitle."""
    pytest.importorskip("matplotlib")
    from hydro.plot import paper_figures

    figs = paper_figures(runs, close=True)
    for stem, fig in figs.items():
        assert fig._suptitle is None or not fig._suptitle.get_text(), stem
        assert not any(ax.get_title().startswith("Fig.") for ax in fig.axes), stem
    titled = paper_figures(runs, titles=True, close=True)
    for stem, fig in titled.items():
        assert fig._suptitle.get_text().startswith("Fig. "), stem


def test_plots_take_figsize_and_axes(runs) -> None:
    """Was: a fixed size, and no way to draw into one's own axes."""
    pytest.importorskip("matplotlib")
    import matplotlib.pyplot as plt
    from hydro.plot import paper_figures

    figs = paper_figures({"rise": runs["rise"]}, figsize=(4.0, 3.0), close=True)
    for fig in figs.values():
        np.testing.assert_allclose(fig.get_size_inches(), [4.0, 3.0])
    mine, axes = plt.subplots(1, 2)
    try:
        figs = runs["ppf-rise-nn"].plot(axes={"fig3_tracking": axes}, close=True)
        assert figs["fig3_tracking"] is mine
        assert len(axes[0].get_lines()) == 2 and len(axes[1].get_lines()) == 2
        assert plt.fignum_exists(mine.number)  # the caller's figure is not closed
        with pytest.raises(ValueError, match="expected 2 axes"):
            paper_figures(runs, axes={"fig3_tracking": axes[:1]})
        opened = len(plt.get_fignums())
        with pytest.raises(KeyError, match="no figure tracking.*fig3_tracking"):
            paper_figures(runs, axes={"tracking": axes})  # a misspelt stem
        assert len(plt.get_fignums()) == opened  # refused before drawing
    finally:
        plt.close("all")


def test_plot_legends_have_no_duplicated_entries(runs) -> None:
    """Was: Fig. 6's true Δd of each run were identical grey dashed entries,
    and the envelope's two bounds looked the same."""
    pytest.importorskip("matplotlib")
    from hydro.plot import paper_figures

    figs = paper_figures(runs, close=True)
    legends = 0
    for stem, fig in figs.items():
        for ax in fig.axes:
            legend = ax.get_legend()
            if legend is None:
                continue
            legends += 1
            labels = [t.get_text() for t in legend.get_texts()]
            assert len(labels) == len(set(labels)), (stem, labels)
            styles = [(h.get_color(), h.get_linestyle(), h.get_alpha()) for h in legend.legend_handles]
            assert len(styles) == len(set(styles)), (stem, labels, styles)
    assert legends >= 10


def test_plots_close_the_figures_they_saved_no_open_figure_warning(runs, tmp_path) -> None:
    """Was: seven open pyplot figures per call, matplotlib's "More than 20
    figures have been opened" RuntimeWarning on the third call."""
    pytest.importorskip("matplotlib")
    import matplotlib.pyplot as plt
    from hydro.plot import paper_figures

    plt.close("all")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for k in range(3):  # 7 figures each: the warning came at the 21st
            figs = paper_figures(runs, out_dir=tmp_path / str(k), fmt="svg")
            assert len(list((tmp_path / str(k)).iterdir())) == len(figs) == 7
        runs["rise"].plot(out_dir=tmp_path / "r", fmt="svg")
        for _ in range(3):
            paper_figures(runs, close=True)
    assert plt.get_fignums() == []
    # Saved and closed figures stay usable.
    figs["fig7_inputs"].savefig(tmp_path / "again.png")
    # Without out_dir (nor close=True) they stay open, for plt.show().
    figs = paper_figures({"rise": runs["rise"]})
    assert len(plt.get_fignums()) == len(figs)
    plt.close("all")
