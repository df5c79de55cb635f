"""hydro.Scenario (hydro-sim's scenario module): loading, attribute access
mirroring the TOML tables, mutation through views, serialisation."""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

import hydro
from conftest import REPO


def test_shipped_scenarios_load_from_any_directory(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    p, h = hydro.Scenario.paper(), hydro.Scenario.heavy()
    assert (p.name, h.name) == ("paper_2dof", "heavy_2dof")
    assert p.n_joints == h.n_joints == 2
    p.validate()
    h.validate()


def test_shipped_files_equal_the_embedded_scenarios() -> None:
    path = REPO / "scenarios" / "paper_2dof.toml"
    if not path.is_file():
        pytest.skip("not run from a repository checkout")
    assert hydro.Scenario.from_toml(path) == hydro.Scenario.paper()
    assert hydro.Scenario.from_toml(str(REPO / "scenarios" / "heavy_2dof.toml")) == hydro.Scenario.heavy()


def test_attributes_mirror_the_toml_tables(paper) -> None:
    assert paper.ppf.mu0 == 0.8
    assert paper.ppf.mu_inf == 0.05
    assert paper.ppf.kappa == 2.0
    assert paper["ppf"]["kappa"] == 2.0
    assert paper.sim.substeps == 1 and isinstance(paper.sim.substeps, int)
    assert paper.hydraulics.joints[0].actuator.cylinder.d1_m == 0.15
    assert paper.hydraulics.joints[-1].actuator == "rotary"
    assert paper.hydraulics.supply.supply_pressure_pa == 10e6
    assert paper.rbf.grid[1].drop_corners is True
    assert paper.valve_limit_v.tolist() == [10.0, 10.0]
    assert paper.ppf.edge.relaxed.margin == 0.2
    assert paper.supervisor.q_min_rad.tolist() == [0.4, -0.6]
    assert "gains" in paper and "k1" in paper.gains
    assert set(paper.gains.keys()) == {"k1", "k2", "k3", "ks", "kr1", "kr2", "beta1", "beta2"}
    assert "k1" in dir(paper.gains) and "ppf" in dir(paper)
    assert paper.gains.path == "gains"
    assert paper.hydraulics.joints[1].path == "hydraulics.joints[1]"
    assert paper.hydraulics.joints[0].actuator.cylinder.path == "hydraulics.joints[0].actuator.cylinder"


def test_per_joint_arrays_are_read_only_float64_arrays(paper) -> None:
    k1 = paper.gains.k1
    assert isinstance(k1, np.ndarray) and k1.dtype == np.float64 and k1.shape == (2,)
    np.testing.assert_array_equal(k1, [5.0, 5.0])
    with pytest.raises(ValueError, match="read-only"):
        k1[0] = 7.0  # would otherwise change a silent copy
    np.testing.assert_array_equal(paper.rbf.grid[0].half_span, [0.4, 0.48, 0.576])


def test_assignment_through_views_changes_the_scenario(paper) -> None:
    paper.gains.k1 = [6, 7]
    gains = paper.gains
    gains.k2 = np.array([11.0, 12.0])
    paper.ppf.mu_inf = 0.04
    joint = paper.hydraulics.joints[0]
    joint.valve_gain = np.float64(6e-9)
    paper.ppf.edge.relaxed.margin = 0.25  # through a variant's table
    paper.hydraulics.joints[-1].leakage = 3e-13
    paper.rbf.grid[0].centre = (1.1, 0.0, 0.0)
    paper["sim"]["record_every"] = 5
    back = hydro.Scenario.from_toml_str(paper.to_toml())
    np.testing.assert_array_equal(back.gains.k1, [6.0, 7.0])
    np.testing.assert_array_equal(back.gains.k2, [11.0, 12.0])
    assert back.ppf.mu_inf == 0.04
    assert back.hydraulics.joints[0].valve_gain == 6e-9
    assert back.ppf.edge.relaxed.margin == 0.25
    assert back.hydraulics.joints[1].leakage == 3e-13
    np.testing.assert_array_equal(back.rbf.grid[0].centre, [1.1, 0.0, 0.0])
    assert back.sim.record_every == 5
    assert back == paper
    paper.validate()


def test_views_are_live_and_never_copies(paper) -> None:
    gains, joints = paper.gains, paper.hydraulics.joints
    paper.gains.k3 = [21, 22]
    np.testing.assert_array_equal(gains.k3, [21.0, 22.0])
    joints[0].valve_gain = 7e-9
    assert paper.hydraulics.joints[0].valve_gain == 7e-9
    assert [j.actuator == "rotary" for j in joints] == [False, True]
    assert joints[0].actuator.keys() == ["cylinder"]
    assert len(joints) == 2


def test_a_read_does_not_reserialise_the_scenario(paper) -> None:
    """Issue 14: a read walks the scenario's parsed document to its key (the
    document is built once per change); it used to serialise the whole
    scenario on every attribute access (50-150 us a read, several times
    `to_toml`)."""
    import timeit

    assert paper.sim.ts_s == 1e-4  # the first read builds the document
    read = min(timeit.repeat(lambda: paper.sim.ts_s, number=200, repeat=5))
    whole = min(timeit.repeat(paper.to_toml, number=200, repeat=5))
    assert read < whole / 2, (read, whole)
    paper.sim.ts_s = 2e-4  # and a change is seen by the next read
    assert paper.sim.ts_s == 2e-4


def test_a_whole_table_can_be_replaced(paper) -> None:
    rotary = paper.hydraulics.joints[1].to_dict()
    paper.hydraulics.joints[0] = rotary
    assert paper.hydraulics.joints[0].actuator == "rotary"
    paper.ppf = {"mu0": 0.9, "mu_inf": 0.05, "kappa": 1.0, "delta_low": [0.2, 0.2], "delta_up": [0.3, 0.3]}
    assert paper.ppf.mu0 == 0.9
    assert paper.ppf.edge.relaxed.margin == 0.2  # the default edge
    other = hydro.Scenario.heavy()
    paper.gains = other.gains  # a view of another scenario: its value is copied in
    assert paper.gains == other.gains
    other.gains.k1 = [1, 1]
    assert paper.gains != other.gains


def test_stale_views_fail_loudly(paper) -> None:
    cylinder = paper.hydraulics.joints[0].actuator.cylinder
    paper.hydraulics.joints[0].actuator = "rotary"
    with pytest.raises(AttributeError, match=r"hydraulics\.joints\[0\]\.actuator\.cylinder"):
        cylinder.d1_m  # noqa: B018
    observer = paper.acceleration.observer
    paper.acceleration = "nominal"
    with pytest.raises(AttributeError, match=r"acceleration\.observer"):
        observer.bandwidth_rad_s  # noqa: B018


def test_optional_keys_can_be_removed_and_added(paper) -> None:
    del paper.physics.relief_override
    assert "relief_override" not in paper.physics
    paper.validate()  # the default override, 0.1
    paper.physics.relief_override = 0.2
    assert paper.physics.relief_override == 0.2
    del paper.supervisor.max_exits
    assert paper.supervisor.max_exits == 8  # a key with a default reads as its value
    with pytest.raises(hydro.ConfigError) as info:
        del paper.supervisor.q_min_rad  # the joint range is required
    assert info.value.field == "supervisor.q_min_rad"


def test_to_dict_is_plain_data(paper) -> None:
    d = paper.to_dict()
    assert d["gains"]["k1"] == [5.0, 5.0]
    assert isinstance(d["hydraulics"]["joints"], list)
    d["gains"]["k1"] = [9.0, 9.0]
    assert paper.gains.k1[0] == 5.0
    assert paper.gains == paper.to_dict()["gains"]
    assert paper.hydraulics.joints == paper.to_dict()["hydraulics"]["joints"]


def test_pickle_copy_and_equality(paper) -> None:
    paper.ppf.kappa = 1.5
    for other in (pickle.loads(pickle.dumps(paper)), copy.copy(paper), copy.deepcopy(paper), paper.copy()):
        assert other == paper and other is not paper
        other.ppf.kappa = 3.0
        assert paper.ppf.kappa == 1.5
    assert paper == paper and paper != hydro.Scenario.heavy() and paper != "paper"
    assert paper.gains == paper.gains and paper.hydraulics.joints == paper.hydraulics.joints
    paper.gains = paper.gains  # reads, then writes the same lock: no deadlock
    assert repr(paper) == "<hydro.Scenario 'paper_2dof': 2 joints>"
    assert repr(paper.ppf).startswith("ScenarioTable('ppf', {")


def test_from_toml_round_trip(paper, tmp_path) -> None:
    paper.name = "mine"
    path = tmp_path / "mine.toml"
    path.write_text(paper.to_toml())
    back = hydro.Scenario.from_toml(path)
    assert back == paper and back.name == "mine"


def test_changes_reach_the_simulation(short) -> None:
    short.sim.record_every = 50
    r = hydro.simulate(short, "rise")
    assert r.t.shape == (5000 // 50 + 1,)
    short.trajectory.offset = [1.0, 0.25]
    assert hydro.simulate(short, "rise").qd[0, 1] == pytest.approx(0.25)
