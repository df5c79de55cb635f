"""Parity: the Python bindings reproduce the Rust runs bit for bit — the
`hydro run` CSV and metrics.json, hydro.Simulator stepped sample by sample
(the one sampling loop, hydro-sim's run::Simulator), and Controller.update
and Plant.step checked against the stepper's samples."""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest

import hydro
from conftest import cli_binary


def run_cli(out, kind: str):
    """`hydro run` of the paper scenario with controller `kind`, by the
    release binary (a separate process: nothing shared with this one but
    the source it was built from); its output directory."""
    exe = cli_binary()
    if exe is None:
        pytest.skip("target/release/hydro is not built (./test.sh builds it: cargo build --release --bin hydro)")
    subprocess.run([str(exe), "run", "--scenario", "paper", "--controller", kind, "--out", str(out)],
                   check=True, capture_output=True, timeout=600)
    return out


@pytest.fixture(scope="module")
def cli_runs(tmp_path_factory):
    """The CLI's output directory for each law (computed torque included:
    the CLI and Python read the one registry)."""
    return {kind: run_cli(tmp_path_factory.mktemp(f"cli-{kind}"), kind) for kind in hydro.LAWS}


@pytest.fixture(scope="module")
def cli_rise(cli_runs):
    return cli_runs["rise"]


def bits(a) -> np.ndarray:
    """The IEEE 754 bit patterns of `a` as float64: equal bits are the same
    number, unlike ``==`` (0.0 == -0.0, NaN != NaN)."""
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


def assert_csv_is_the_result(path, r) -> None:
    """The CSV at `path` holds `r`'s samples bit for bit (the CLI writes the
    shortest round-trip digits, so parsing them gives the bits back)."""
    text = path.read_text()
    header = text.splitlines()[0].split(",")
    assert header == ["t"] + [f"{s}_{j}" for s in hydro.SIGNALS[1:] for j in (1, 2)]
    csv = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    assert csv.shape == (r.t.size, 1 + 2 * len(hydro.SIGNALS[1:]))
    assert np.array_equal(bits(csv[:, 0]), bits(r.t)), "t"
    for i, name in enumerate(hydro.SIGNALS[1:]):
        assert np.array_equal(bits(csv[:, 1 + 2 * i : 3 + 2 * i]), bits(getattr(r, name))), name


@pytest.mark.parametrize("kind", hydro.LAWS)
def test_simulate_equals_the_cli_csv_to_the_last_bit(cli_runs, kind) -> None:
    # The reference is the CLI's file, not a second call of simulate: a
    # difference between the two front ends (scenario loading, defaults,
    # method, recording) fails here.
    assert_csv_is_the_result(cli_runs[kind] / f"{kind}.csv", hydro.simulate(hydro.Scenario.paper(), kind))


def test_the_csv_comparison_sees_one_bit(cli_rise, tmp_path) -> None:
    """The comparison above can fail: the CLI's CSV with one value one ulp
    off, or a zero's sign flipped, is not the result (``==`` would pass the
    zero)."""
    r = hydro.simulate(hydro.Scenario.paper(), "rise")
    lines = (cli_rise / "rise.csv").read_text().splitlines(keepends=True)
    row = lines[1].rstrip("\n").split(",")
    zero = next(c for c, v in enumerate(row) if float(v) == 0.0 and c > 0)
    flipped = row[zero][1:] if row[zero].startswith("-") else "-" + row[zero]
    for c, new in ((1, repr(float(np.nextafter(float(row[1]), np.inf)))), (zero, flipped)):
        bad = row.copy()
        bad[c] = new
        path = tmp_path / f"bad{c}.csv"
        path.write_text(lines[0] + ",".join(bad) + "\n" + "".join(lines[2:]))
        with pytest.raises(AssertionError):
            assert_csv_is_the_result(path, r)


def test_metrics_equal_metrics_json(cli_rise) -> None:
    r = hydro.simulate(hydro.Scenario.paper(), "rise")
    doc = json.loads((cli_rise / "metrics.json").read_text())
    assert doc["scenario"] == "paper_2dof"
    want = doc["controllers"]["rise"]
    assert set(want) == set(r.metrics)
    assert want["joints"] == r.metrics["joints"]  # every number, exactly


def stepped(s: hydro.Scenario, kind: str) -> hydro.SimulationResult:
    """The run stepped from Python one sample at a time, with the
    Controller and Plant bindings checked at every sample against the loop:
    Controller.update on the stepper's state and reference gives its
    command, and Plant.step from its state with that command (over the
    sample period, in the scenario's sub-steps) gives its next state, bit
    for bit."""
    c, p = hydro.Controller(s, kind), hydro.Plant(s)
    sim = hydro.Simulator(s, kind)
    n, ts, sub = p.n_joints, s.sim.ts_s, s.sim.substeps
    while True:
        t, x, ref = sim.t, sim.state, sim.reference()
        u = sim.sample()
        want = c.update(x[:n], x[n : 2 * n], x[2 * n : 3 * n], x[3 * n :], *ref, t, ts)
        assert np.array_equal(bits(u), bits(want)), t
        if not sim.step():
            break
        x = p.step(t, x, u, ts, substeps=sub)
        assert np.array_equal(bits(sim.state), bits(x)), t
    return sim.result()


@pytest.mark.parametrize("kind", hydro.CONTROLLERS)
@pytest.mark.parametrize("substeps", [1, 3])
def test_stepping_reproduces_the_bulk_simulation(short, kind, substeps) -> None:
    short.sim.substeps = substeps
    short.sim.record_every = 7
    short.sim.duration_s = 0.2
    bulk = hydro.simulate(short, kind)
    step = stepped(short, kind)
    for name in hydro.SIGNALS:
        assert np.array_equal(bits(step.signal(name)), bits(bulk.signal(name))), name
    assert {**step.metrics, "wall_s": 0} == {**bulk.metrics, "wall_s": 0}
    assert np.array_equal(bits(step.final_state), bits(bulk.final_state))
