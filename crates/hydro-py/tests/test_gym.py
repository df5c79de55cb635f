"""hydro.gym.HydraulicArmEnv: Gymnasium's checker, spaces, the residual mode
against the bulk simulation, termination and truncation."""

from __future__ import annotations

import numpy as np
import pytest

import hydro

gymnasium = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import check_env  # noqa: E402

from hydro.gym import ENV_ID, HydraulicArmEnv  # noqa: E402


# The action space is normalised (the checker's advice about a volts box
# is an error here); angles and rates have no physical bound (advice only).
@pytest.mark.filterwarnings("error:.*symmetric and normalized space")
@pytest.mark.filterwarnings("ignore:.*Box observation space m.* value is")
@pytest.mark.parametrize("residual", [False, True])
def test_passes_the_env_checker(residual) -> None:
    env = HydraulicArmEnv(residual=residual, max_steps=50, init_noise_rad=0.01)
    check_env(env, skip_render_check=True)


def test_spaces_and_observation_layout(paper) -> None:
    env = HydraulicArmEnv(paper, max_steps=5)
    assert env.observation_space.shape == (12,) and env.observation_space.dtype == np.float32
    assert env.action_space.shape == (2,)
    np.testing.assert_array_equal(env.action_space.high, [1.0, 1.0])  # × valve_limit_v
    obs, info = env.reset(seed=1)
    x = hydro.Plant(paper).initial_state()
    np.testing.assert_allclose(obs[:4], x[:4], rtol=1e-7)
    np.testing.assert_allclose(obs[4:8], x[4:] / paper.hydraulics.supply.supply_pressure_pa, rtol=1e-6)
    qd, dqd, _, _ = hydro.Plant(paper).reference(0.0)
    np.testing.assert_allclose(obs[8:], np.concatenate([qd, dqd]), rtol=1e-7)
    assert info == {"t": 0.0}
    for k in range(5):
        obs, reward, terminated, truncated, info = env.step(np.zeros(2, dtype=np.float32))
        assert reward <= 0.0 and not terminated
        assert truncated == (k == 4)
        assert info["t"] == pytest.approx((k + 1) * 10 * paper.sim.ts_s)


def test_zero_residual_is_the_paper_controller(short) -> None:
    short.sim.record_every = 10
    bulk = hydro.simulate(short, "ppf-rise-nn")
    env = HydraulicArmEnv(short, residual=True, frame_skip=10, max_steps=10_000)
    obs, _ = env.reset()
    qs = [obs[:2]]
    for _ in range(bulk.t.size - 1):
        obs, reward, terminated, truncated, info = env.step(np.zeros(2))
        assert not terminated
        qs.append(obs[:2])
    np.testing.assert_allclose(np.array(qs), bulk.q, rtol=0, atol=1e-6)  # float32 observation
    np.testing.assert_array_equal(env._x[:2], bulk.q[-1])  # the state itself: exact
    assert reward == pytest.approx(-np.linalg.norm(bulk.e[-1]), rel=1e-9)


def test_bad_actions_terminate_the_episode() -> None:
    env = HydraulicArmEnv(max_steps=10_000, max_error_rad=0.2)
    env.reset(seed=0)
    terminated = False
    for _ in range(2000):
        _, reward, terminated, _, info = env.step(np.array([10.0, -10.0]))
        if terminated:
            break
    assert terminated and np.max(np.abs(info["e"])) > 0.2
    assert np.isfinite(reward)


def test_seeded_resets_are_reproducible() -> None:
    env = HydraulicArmEnv(init_noise_rad=0.02)
    a, _ = env.reset(seed=7)
    b, _ = env.reset(seed=7)
    c, _ = env.reset(seed=8)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    with pytest.raises(ValueError):
        HydraulicArmEnv(render_mode="human")


# ---- issue 13: registered, normalised actions, documented episode length ----


@pytest.mark.filterwarnings("ignore:.*Box observation space m.* value is")
def test_gym_env_is_registered_for_gymnasium_make() -> None:
    assert ENV_ID == "hydro/HydraulicArm-v0" and ENV_ID in gymnasium.registry
    env = gymnasium.make(ENV_ID, max_steps=3, residual=True)
    assert isinstance(env.unwrapped, HydraulicArmEnv) and env.unwrapped.residual
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    # The "module:id" form imports hydro.gym itself.
    env2 = gymnasium.make("hydro.gym:" + ENV_ID, max_steps=3)
    assert isinstance(env2.unwrapped, HydraulicArmEnv)
    check_env(env2.unwrapped, skip_render_check=True)


def test_gym_action_box_is_normalised_to_the_valve_limit(paper) -> None:
    paper.valve_limit_v = [8.0, 6.0]
    env = HydraulicArmEnv(paper, max_steps=20)
    assert env.action_space.dtype == np.float32
    np.testing.assert_array_equal(env.action_space.low, [-1.0, -1.0])
    np.testing.assert_array_equal(env.action_space.high, [1.0, 1.0])
    raw = HydraulicArmEnv(paper, max_steps=20, normalize_action=False)
    np.testing.assert_array_equal(raw.action_space.high, [8.0, 6.0])
    env.reset(seed=0)
    raw.reset(seed=0)
    for a in ([0.5, -1.0], [1.0, 0.25], [-2.0, 3.0]):  # the last one clipped to the box
        obs, _, _, _, info = env.step(np.array(a, dtype=np.float32))
        obs_raw, _, _, _, info_raw = raw.step(np.array(a) * [8.0, 6.0])
        np.testing.assert_array_equal(obs, obs_raw)
        np.testing.assert_array_equal(info["u"], info_raw["u"])
    np.testing.assert_array_equal(info["u"], [-8.0, 6.0])


def test_gym_episode_length_is_the_scenario_duration(paper) -> None:
    assert HydraulicArmEnv(paper).max_steps == 20_000  # 20 s of 1 ms steps (it was 2,000: 2 s)
    paper.sim.duration_s = 0.05
    env = HydraulicArmEnv(paper)
    assert env.max_steps == 50  # 500 control samples, 10 per step
    env.reset()
    steps, truncated = 0, False
    while not truncated:
        _, _, terminated, truncated, info = env.step(np.zeros(2))
        assert not terminated
        steps += 1
    assert steps == 50 and info["t"] == pytest.approx(0.05)
    assert HydraulicArmEnv(paper, frame_skip=7).max_steps == 72  # rounded up
    assert HydraulicArmEnv(paper, max_steps=3).max_steps == 3


def test_gym_env_takes_a_scenario_path() -> None:
    from conftest import REPO

    env = HydraulicArmEnv(str(REPO / "scenarios" / "heavy_2dof.toml"), max_steps=2)
    assert env.scenario == hydro.Scenario.heavy()
