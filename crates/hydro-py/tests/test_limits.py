"""Resource limits from Python (issue 13, item 3; docs/limits.md): one test
per case, named after it; the old behaviour is in each docstring."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import threading
import time

import numpy as np
import pytest

import hydro


def measurement(plant: hydro.Plant, t: float = 0.0) -> list[np.ndarray]:
    x = plant.initial_state()
    n = plant.n_joints
    return [x[:n], x[n : 2 * n], x[2 * n : 3 * n], x[3 * n :], *plant.reference(t)]


def long(paper: hydro.Scenario, seconds: float = 200.0) -> hydro.Scenario:
    """The paper scenario run for `seconds` (several seconds of wall time)."""
    s = paper.copy()
    s.sim.duration_s = seconds
    s.sim.record_every = 100
    return s


def test_1e7_element_array_is_refused_at_once(paper) -> None:
    """Old: 26 s and 2 GB to be rejected (converted to TOML element by element first)."""
    big = np.zeros(10_000_000)
    for value in (big, big.tolist()):
        start = time.perf_counter()
        with pytest.raises(ValueError, match="more than the limit of 1024"):
            paper.gains.k1 = value
        assert time.perf_counter() - start < 1.0
    assert paper.gains.k1.shape == (2,)  # unchanged
    c, p = hydro.Controller(paper), hydro.Plant(paper)
    m = measurement(p)
    m[0] = big
    start = time.perf_counter()
    with pytest.raises(ValueError, match=r"expected shape \(2,\), got \(10000000,\)"):
        c.update(*m, 0.0, 1e-4)
    assert time.perf_counter() - start < 1.0


def test_1e7_element_array_in_toml_text_is_refused_at_once(paper) -> None:
    """Old: a 50 MB text with a 1e7-element array took 6 s and 2.5 GB to parse."""
    text = paper.to_toml()
    i = text.index("k1 = [")
    big = text[:i] + "k1 = [" + ", ".join(["0.0"] * 10_000_000) + text[text.index("]", i) :]
    start = time.perf_counter()
    with pytest.raises(hydro.ConfigError, match="more than the limit of 1048576 bytes"):
        hydro.Scenario.from_toml_str(big)
    assert time.perf_counter() - start < 1.0


def test_duration_1e6_with_record_every_1_is_refused(paper) -> None:
    """Old: "memory allocation of 80000000008 bytes failed", the interpreter aborted."""
    paper.sim.duration_s = 1e6
    paper.sim.record_every = 1
    with pytest.raises(hydro.ConfigError, match="raise record_every to at least") as e:
        hydro.simulate(paper)
    assert e.value.field == "sim.record_every"


def test_ctrl_c_interrupts_simulate_with_the_partial_result(paper) -> None:
    """Old: Ctrl-C was ignored until the run in Rust ended."""
    s = long(paper)
    timer = threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGINT))
    start = time.perf_counter()
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt) as e:
            hydro.simulate(s, "rise")
    finally:
        timer.cancel()
    elapsed = time.perf_counter() - start
    assert elapsed < 0.5 + 1.0, f"stopped {elapsed:.2f} s after start"
    partial = e.value.partial  # type: ignore[attr-defined]
    assert isinstance(partial, hydro.SimulationResult)
    assert 0 < len(partial) < s.sim.duration_s / s.sim.ts_s / s.sim.record_every
    assert partial.q.shape == (len(partial), 2) and np.all(np.isfinite(partial.q))
    # The interpreter is fine afterwards.
    again = paper.copy()
    again.sim.duration_s = 0.5
    assert len(hydro.simulate(again, "rise")) == 501


def test_ctrl_c_interrupts_simulate_many_with_the_partial_results(paper) -> None:
    """Old: Ctrl-C was ignored until every run of the batch ended."""
    batch = [long(paper)] * 4
    timer = threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGINT))
    start = time.perf_counter()
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt) as e:
            hydro.simulate_many(batch, "rise", threads=2)
    finally:
        timer.cancel()
    assert time.perf_counter() - start < 0.5 + 1.0
    partial = e.value.partial  # type: ignore[attr-defined]
    assert isinstance(partial, list) and len(partial) == 4
    started = [r for r in partial if r is not None]
    assert started and all(isinstance(r, hydro.SimulationResult) for r in started)
    assert all(len(r) < 200.0 / 1e-4 / 100 for r in started)


def test_ctrl_c_in_a_subprocess_ends_it_with_keyboard_interrupt() -> None:
    """Old: SIGINT to a script inside hydro.simulate did nothing until the run ended."""
    script = textwrap.dedent(
        """
        import hydro, sys
        s = hydro.Scenario.paper()
        s.sim.duration_s = 200.0
        s.sim.record_every = 100
        print("running", flush=True)
        try:
            hydro.simulate(s, "rise")
        except KeyboardInterrupt as e:
            print("interrupted", len(e.partial), flush=True)
            sys.exit(3)
        """
    )
    p = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    assert p.stdout is not None
    assert p.stdout.readline().strip() == "running"
    time.sleep(0.5)
    p.send_signal(signal.SIGINT)
    try:
        out, _ = p.communicate(timeout=10)
    finally:
        p.kill()
    assert p.returncode == 3, out
    assert out.startswith("interrupted ") and int(out.split()[1]) > 0


def test_dt_1e300_is_flagged_bad_dt(paper) -> None:
    """Old: accepted without a flag; the integrals jumped to ~1e300."""
    c, p = hydro.Controller(paper), hydro.Plant(paper)
    c.update(*measurement(p), 0.0, 1e-4)
    u = c.update(*measurement(p), 1e-4, 1e300)
    f = c.diagnostics["flags"]  # type: ignore[index]
    assert f["bad_dt"] and f["safe_command"] and not f["nonfinite_input"]
    np.testing.assert_array_equal(u, [0.0, 0.0])
    assert np.all(np.abs(c.state["rise2"]) < 1e9)


def test_negative_dt_is_flagged_bad_dt_not_nonfinite_input(paper) -> None:
    """Old: a negative dt was flagged nonfinite_input."""
    c, p = hydro.Controller(paper), hydro.Plant(paper)
    c.update(*measurement(p), 0.0, -1e-4)
    f = c.diagnostics["flags"]  # type: ignore[index]
    assert f["bad_dt"] and not f["nonfinite_input"]


def test_two_loops_on_one_controller_are_flagged_bad_time(paper) -> None:
    """Old: two loops advancing one state gave wrong results with no error."""
    shared, alone, p = hydro.Controller(paper), hydro.Controller(paper), hydro.Plant(paper)
    for k in range(20):
        t = k * 1e-4
        m = measurement(p, t)
        u1 = shared.update(*m, t, 1e-4)
        assert not shared.diagnostics["flags"]["bad_time"]  # type: ignore[index]
        u2 = shared.update(*m, t, 1e-4)  # the second loop, same sample
        assert shared.diagnostics["flags"]["bad_time"]  # type: ignore[index]
        np.testing.assert_array_equal(u2, [0.0, 0.0])
        np.testing.assert_array_equal(u1, alone.update(*m, t, 1e-4))
    shared.reset()
    shared.update(*measurement(p), 0.0, 1e-4)
    assert not shared.diagnostics["flags"]["bad_time"]  # type: ignore[index]


@pytest.mark.parametrize("name", ["evil\0name", "paper\u202eexe"])
def test_name_with_nul_or_rtl_override_is_refused(paper, name) -> None:
    """Old: accepted and printed raw."""
    paper.name = name
    with pytest.raises(hydro.ConfigError) as e:
        paper.validate()
    assert e.value.field == "name"


@pytest.mark.parametrize("rtol", [float("nan"), 0.0, 1e300, 1e-300])
def test_adaptive_rtol_nan_or_0_is_refused(rtol) -> None:
    # Old: NaN failed at run time as a collapsed step at t = 0; 0 and 1e300 ran.
    with pytest.raises(ValueError, match="adaptive_rtol"):
        hydro.simulate(hydro.Scenario.paper(), adaptive_rtol=rtol)
