"""Pickling and copying of every object that holds data, checkpoints of the
controller, and errors that cross process boundaries (issue 13, item 2)."""

from __future__ import annotations

import copy
import pickle
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

import hydro


def _short(duration_s: float = 0.05) -> hydro.Scenario:
    s = hydro.Scenario.paper()
    s.sim.duration_s = duration_s
    return s


def _failing() -> hydro.Scenario:
    """A scenario whose run stops early: RK4 at 100 Hz is unstable on the
    stiff pressure dynamics of the ideal plant (test_errors.py)."""
    s = _short(2.0)
    s.physics.model = "ideal"
    s.sim.ts_s = 0.01
    s.sim.record_every = 1
    return s


def _same_result(a: hydro.SimulationResult, b: hydro.SimulationResult, rerun: bool = False) -> None:
    """Equal results; `rerun`: two runs of one scenario, whose wall times differ."""
    for name in hydro.SIGNALS:
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), name
    if rerun:
        assert {**a.metrics, "wall_s": 0} == {**b.metrics, "wall_s": 0}
    else:
        assert a.metrics == b.metrics
    assert a.scenario == b.scenario
    assert (a.controller, a.n_joints, a.adaptive_steps, a.at_limits) == (
        b.controller,
        b.n_joints,
        b.adaptive_steps,
        b.at_limits,
    )
    assert np.array_equal(a.final_state, b.final_state, equal_nan=True)


def test_simulation_result_pickles_with_its_arrays_metrics_and_scenario() -> None:
    r = hydro.simulate(_short())
    back = pickle.loads(pickle.dumps(r))
    _same_result(r, back)
    assert not back.q.flags.writeable and not back.t.flags.writeable


def test_simulation_result_state_with_a_wrong_shape_is_refused() -> None:
    r = hydro.simulate(_short())
    ctor, (state,) = r.__reduce__()
    state = dict(state)
    state["q"] = np.zeros((3, 2))
    with pytest.raises(ValueError, match="`q` has shape"):
        ctor(state)
    del state["q"]
    with pytest.raises(ValueError, match="missing `q`"):
        ctor(state)


def test_simulation_result_copies_are_the_same_immutable_object() -> None:
    r = hydro.simulate(_short())
    assert copy.copy(r) is r and copy.deepcopy(r) is r


def test_simulation_error_pickles_with_its_partial_result() -> None:
    with pytest.raises(hydro.SimulationError) as info:
        hydro.simulate(_failing())
    err = info.value
    back = pickle.loads(pickle.dumps(err))
    assert type(back) is hydro.SimulationError
    assert (back.t, back.step, str(back)) == (err.t, err.step, str(err))
    _same_result(err.partial, back.partial)


def test_config_error_pickles_with_its_field() -> None:
    s = _short()
    s.gains.k1 = [-1.0, 1.0]
    with pytest.raises(hydro.ConfigError) as info:
        hydro.simulate(s)
    back = pickle.loads(pickle.dumps(info.value))
    assert type(back) is hydro.ConfigError
    assert (back.field, back.reason, back.file) == (
        info.value.field,
        info.value.reason,
        info.value.file,
    )


def _loop(c: hydro.Controller, p: hydro.Plant, x: np.ndarray, k0: int, k1: int) -> np.ndarray:
    ts = 1e-4
    for k in range(k0, k1):
        t = k * ts
        u = c.update(*x.reshape(4, -1), *p.reference(t), t=t, dt=ts)
        x = p.step(t, x, u, ts)
    return x


def test_controller_checkpoint_restore_continues_bit_for_bit() -> None:
    s = _short()
    c, p = hydro.Controller(s), hydro.Plant(s)
    x = _loop(c, p, p.initial_state(), 0, 200)
    ck = c.checkpoint()
    assert ck["format"] == "hydro.Controller/2" and ck["n_joints"] == 2
    x_ref = _loop(c, p, x, 200, 400)
    state_ref, diag_ref = c.state, c.diagnostics
    c.restore(ck)
    x_again = _loop(c, p, x, 200, 400)
    assert np.array_equal(x_ref, x_again)
    for key, value in c.state.items():
        assert np.array_equal(np.asarray(value, dtype=object), np.asarray(state_ref[key], dtype=object)), key
    assert diag_ref is not None and np.array_equal(c.diagnostics["u_unsat"], diag_ref["u_unsat"])


def test_controller_restore_refuses_another_kind_or_size_and_stays_unchanged() -> None:
    s = _short()
    c = hydro.Controller(s)
    ck = hydro.Controller(s, "rise").checkpoint()
    before = c.checkpoint()
    with pytest.raises(ValueError, match="of a `rise` controller"):
        c.restore(ck)
    bad = c.checkpoint()
    bad["state"]["rise1"] = [0.0, 0.0, 0.0]
    with pytest.raises(ValueError, match="2-joint"):
        c.restore(bad)
    with pytest.raises(ValueError, match="format"):
        c.restore({"format": "x"})
    assert c.checkpoint() == before


def test_controller_restore_refuses_old_flag_layout_and_unnamed_bits() -> None:
    s = _short()
    c, p = hydro.Controller(s), hydro.Plant(s)
    _loop(c, p, p.initial_state(), 0, 20)
    before = c.checkpoint()
    assert before["diagnostics"] is not None
    # Format 1 held the flags as 14 named booleans.
    old = copy.deepcopy(before)
    old["format"] = "hydro.Controller/1"
    with pytest.raises(ValueError, match="format `hydro.Controller/1`"):
        c.restore(old)
    # serde of bitflags reads "0x100" as a bit no flag defines: refused.
    flags = before["diagnostics"]["flags"]
    for key, value in (("step", "0x100"), ("joint", [flags["joint"][0], "0x80"])):
        bad = copy.deepcopy(before)
        bad["diagnostics"]["flags"][key] = value
        with pytest.raises(ValueError, match="no flag defines"):
            c.restore(bad)
    assert c.checkpoint() == before


def test_controller_pickles_and_deepcopies_with_its_state() -> None:
    s = _short()
    c, p = hydro.Controller(s), hydro.Plant(s)
    x = _loop(c, p, p.initial_state(), 0, 150)
    for other in (pickle.loads(pickle.dumps(c)), copy.deepcopy(c), copy.copy(c)):
        assert other.kind == c.kind
        assert np.array_equal(_loop(other, p, x, 150, 300), _loop(copy.deepcopy(c), p, x, 150, 300))
    # The copies are independent: stepping one leaves the original alone.
    before = c.checkpoint()
    _loop(copy.deepcopy(c), p, x, 150, 160)
    assert c.checkpoint() == before


def test_plant_pickles_and_deepcopies() -> None:
    s = hydro.Scenario.heavy()
    p = hydro.Plant(s)
    x0, u = p.initial_state(), np.array([0.5, -0.5])
    for other in (pickle.loads(pickle.dumps(p)), copy.deepcopy(p)):
        assert np.array_equal(other.step(0.0, x0, u, 1e-4), p.step(0.0, x0, u, 1e-4))


def test_scenario_pickles_and_deepcopies() -> None:
    s = _short()
    s.gains.k1 = [7.0, 8.0]
    for other in (pickle.loads(pickle.dumps(s)), copy.deepcopy(s)):
        assert other == s and other is not s


def _run(s: hydro.Scenario) -> hydro.SimulationResult:
    return hydro.simulate(s)


def test_process_pool_maps_simulate_and_reraises_simulation_error() -> None:
    batch = [_short(0.02), _short(0.03)]
    with ProcessPoolExecutor(max_workers=2) as pool:
        results = list(pool.map(hydro.simulate, batch))
        with pytest.raises(hydro.SimulationError) as info:
            pool.submit(_run, _failing()).result()
    for s, r in zip(batch, results):
        _same_result(r, hydro.simulate(s), rerun=True)
    assert info.value.partial.t.size > 0


def test_dask_local_cluster_maps_simulate_and_reraises_simulation_error() -> None:
    distributed = pytest.importorskip("distributed")
    batch = [_short(0.02), _short(0.03)]
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster, distributed.Client(cluster) as client:
        results = client.gather(client.map(hydro.simulate, batch))
        failed = client.submit(hydro.simulate, _failing())
        with pytest.raises(hydro.SimulationError) as info:
            failed.result()
    for s, r in zip(batch, results):
        _same_result(r, hydro.simulate(s), rerun=True)
    assert info.value.partial.t.size > 0


def test_gym_env_deepcopies_and_pickles_mid_episode() -> None:
    gym = pytest.importorskip("hydro.gym")
    env = gym.HydraulicArmEnv(residual=True, init_noise_rad=1e-3)
    env.reset(seed=3)
    zero = np.zeros(env.action_space.shape, dtype=env.action_space.dtype)
    for _ in range(5):
        env.step(zero)
    copies = [copy.deepcopy(env), pickle.loads(pickle.dumps(env))]
    want = [env.step(zero)[0] for _ in range(3)]
    want_reset = env.reset()[0]  # the generator's state travels with the copy
    for other in copies:
        assert all(np.array_equal(other.step(zero)[0], w) for w in want)
        assert np.array_equal(other.reset()[0], want_reset)


def test_unpickled_result_arrays_cannot_be_made_writable() -> None:
    back = pickle.loads(pickle.dumps(hydro.simulate(_short())))
    for name in ("t", "q", "final_state"):
        a = getattr(back, name)
        with pytest.raises(ValueError):
            a.setflags(write=True)


def test_result_metrics_are_a_copy_so_copies_stay_independent() -> None:
    r = hydro.simulate(_short())
    d = copy.deepcopy(r)
    d.metrics["wall_s"] = "changed"
    m = r.metrics
    m["joints"][0]["max_abs_e"] = -1.0
    assert r.metrics["wall_s"] == r.wall_s and r.metrics["joints"][0]["max_abs_e"] > 0


def test_simulation_result_state_of_strings_or_bad_types_is_refused_by_key() -> None:
    r = hydro.simulate(_short())
    _, (state,) = r.__reduce__()
    for key, value, match in (
        ("q", np.full(r.q.shape, "1.0"), "`q` has dtype"),
        ("wall_s", "1", "`wall_s` must be a float"),
        ("metrics", "garbage", "`metrics` is not a dict"),
        ("controller", "pid", "unknown controller"),
    ):
        bad = dict(state)
        bad[key] = value
        with pytest.raises((ValueError, TypeError), match=match):
            hydro.SimulationResult._from_state(bad)


def test_controller_restore_refuses_a_non_finite_state() -> None:
    s = _short()
    c, p = hydro.Controller(s), hydro.Plant(s)
    _loop(c, p, p.initial_state(), 0, 50)
    before = c.checkpoint()
    for path, value, field in (
        (("rise1",), [float("nan"), 0.0], "state.rise1"),
        (("w_hat",), [float("inf")] + [0.0] * 53, "state.w_hat"),
        (("supervisor", "last_dt"), -1.0, "state.supervisor.last_dt"),
        (("supervisor", "next_exit"), [99, 0], "state.supervisor.next_exit"),
        (("supervisor", "outside_share"), [2.0, 0.0], "state.supervisor.outside_share"),
        (("supervisor", "latch"), {"reason": {"Saturation": {"joint": 99}}, "t": 0.0,
                                   "q_hold": [0.0, 0.0]}, "state.supervisor.latch"),
    ):
        bad = copy.deepcopy(before)
        node = bad["state"]
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value
        with pytest.raises(ValueError, match=field.replace(".", r"\.")):
            c.restore(bad)
        assert c.checkpoint() == before


def test_controller_restore_refuses_unknown_keys_and_accepts_numpy_arrays() -> None:
    s = _short()
    c = hydro.Controller(s)
    ck = c.checkpoint()
    typo = copy.deepcopy(ck)
    typo["state"]["rise_1"] = typo["state"].pop("rise1")
    with pytest.raises(ValueError, match="rise_1"):
        c.restore(typo)
    with pytest.raises(ValueError, match="unknown key `extra`"):
        c.restore({**ck, "extra": 1})
    with pytest.raises(TypeError, match="`n_joints` must be an int"):
        c.restore({**ck, "n_joints": "2"})
    arrays = copy.deepcopy(ck)
    arrays["state"]["rise1"] = np.array([0.25, -0.5])
    c.restore(arrays)
    assert list(c.state["rise1"]) == [0.25, -0.5]


def test_scenario_table_views_refuse_pickling_with_a_pointer_to_the_scenario() -> None:
    s = hydro.Scenario.paper()
    for view in (s.gains, s.hydraulics.joints, s.hydraulics.joints[0]):
        with pytest.raises(TypeError, match="live view of a Scenario"):
            pickle.dumps(view)
        with pytest.raises(TypeError, match="live view of a Scenario"):
            copy.deepcopy(view)
