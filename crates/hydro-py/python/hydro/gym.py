"""A Gymnasium environment of the hydraulic manipulator (the ``gym`` extra).

:class:`HydraulicArmEnv` steps :class:`hydro.Simulator`, the closed loop of
:func:`hydro.simulate` one control sample at a time (the sampling loop
exists once, in Rust): the controller period is the scenario's
``sim.ts_s``, each control sample integrates ``sim.substeps`` RK4 steps
with the command held, and one environment step is ``frame_skip`` control
samples with the action held (default 10: the agent acts at 1 kHz on the
paper scenario). The simulator runs PPF-RISE-NN at every sample: its
command is the plant's input in residual mode (plus the action), and is
replaced by the action otherwise.

Observation (float32, shape (6n,)), in this order:

=================  =========================================  ==========
slice              content                                    unit
=================  =========================================  ==========
``[0:n]``          joint angles q                             rad
``[n:2n]``         joint rates q̇                              rad/s
``[2n:3n]``        chamber-1 pressures P1 / P_s (normalised)  1
``[3n:4n]``        chamber-2 pressures P2 / P_s (normalised)  1
``[4n:5n]``        desired angles q_d                          rad
``[5n:6n]``        desired rates q̇_d                           rad/s
=================  =========================================  ==========

Pressures are divided by the supply pressure P_s, so they lie in [0, 1]
while the chambers stay between return and supply pressure.

Action (float32, shape (n,)): normalised valve commands in ``[-1, 1]``,
scaled by the valve limit (``valve_limit_v``) to volts, so ``1`` is the
full opening of every valve whatever the scenario; ``normalize_action=False``
makes the action the voltage itself, in ``[-limit, limit]``. With
``residual=True`` the action (scaled) is added to the PPF-RISE-NN command
computed at every control sample, and the sum is clipped to the limit, so a
zero action reproduces the paper's controller.

Reward: ``-‖e‖₂`` (rad), the Euclidean norm of the tracking error q − q_d at
the end of the step. An episode terminates when the plant state stops being
finite or ``max|e|`` exceeds ``max_error_rad``, and is truncated after
``max_steps`` steps: by default the scenario's whole run, ``sim.duration_s``
(20 s, 20,000 steps of 1 ms on the paper scenario: ``round(duration_s /
ts_s)`` control samples, ``frame_skip`` per step, rounded up).

Registered with Gymnasium as ``"hydro/HydraulicArm-v0"`` when this module
is imported, so either of::

    import hydro.gym
    env = gymnasium.make("hydro/HydraulicArm-v0", residual=True)

    env = gymnasium.make("hydro.gym:hydro/HydraulicArm-v0")  # imports hydro.gym

(the keyword arguments are those of :class:`HydraulicArmEnv`).
"""

from __future__ import annotations

from typing import Any, Optional, Union

import math
import os

import numpy as np

try:
    import gymnasium
    from gymnasium import spaces
except ImportError as e:  # pragma: no cover - depends on the environment
    raise ImportError("hydro.gym needs gymnasium: pip install 'hydro-rise[gym]'") from e

from hydro._hydro import Scenario, SimulationError, Simulator

__all__ = ["ENV_ID", "HydraulicArmEnv"]

#: The Gymnasium id of :class:`HydraulicArmEnv` (``gymnasium.make(ENV_ID)``).
ENV_ID = "hydro/HydraulicArm-v0"


class HydraulicArmEnv(gymnasium.Env):  # type: ignore[misc, unused-ignore]
    """The hydraulic manipulator as a Gymnasium environment.

    Args:
        scenario: the experiment, or the path of a scenario TOML file;
            default :meth:`hydro.Scenario.paper`. It is copied, so later
            changes to it do not affect the environment.
        residual: add the action to the PPF-RISE-NN command (residual
            reinforcement learning) instead of using it as the command.
        max_steps: steps per episode before truncation; default (``None``):
            the scenario's duration, ``ceil(round(sim.duration_s / sim.ts_s)
            / frame_skip)`` (20,000 on the paper scenario: 20 s).
        frame_skip: control samples (of ``sim.ts_s``) per environment step.
        max_error_rad: terminate when any ``|e|`` exceeds it.
        init_noise_rad: half-width of a uniform perturbation of q(0) drawn at
            each reset (keep it inside the prescribed envelope, Remark 1).
        render_mode: only ``None`` is supported.
        normalize_action: the action space is ``[-1, 1]`` per joint, scaled
            by ``valve_limit_v`` (default); ``False``: volts in
            ``[-limit, limit]``.

    Attributes:
        max_steps: the episode length (steps) in use.
        limit: the valve limit per joint (V).
        action_scale: volts per unit of action (``limit``, or 1 for raw volts).

    Raises:
        ConfigError: the scenario is invalid.
        ValueError: a bad argument.
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(
        self,
        scenario: Union[Scenario, str, "os.PathLike[str]", None] = None,
        residual: bool = False,
        max_steps: Optional[int] = None,
        frame_skip: int = 10,
        max_error_rad: float = 0.5,
        init_noise_rad: float = 0.0,
        render_mode: Optional[str] = None,
        normalize_action: bool = True,
    ) -> None:
        if render_mode is not None:
            raise ValueError(f"render_mode: only None is supported, got {render_mode!r}")
        if (max_steps is not None and max_steps < 1) or frame_skip < 1:
            raise ValueError("max_steps and frame_skip must be at least 1")
        if scenario is None:
            self.scenario = Scenario.paper()
        elif isinstance(scenario, Scenario):
            self.scenario = scenario.copy()
        else:
            self.scenario = Scenario.from_toml(scenario)
        self.residual = residual
        self.frame_skip = int(frame_skip)
        if max_steps is None:
            samples = round(float(self.scenario.sim.duration_s) / float(self.scenario.sim.ts_s))
            max_steps = max(1, math.ceil(samples / self.frame_skip))
        self.max_steps = int(max_steps)
        # The simulator's run covers the whole episode (a longer one than
        # the scenario's when max_steps asks for it).
        self._duration_s = max(
            float(self.scenario.sim.duration_s),
            self.max_steps * self.frame_skip * float(self.scenario.sim.ts_s),
        )
        self.max_error_rad = float(max_error_rad)
        self.init_noise_rad = float(init_noise_rad)
        self.render_mode = render_mode
        self._sim = Simulator(self.scenario, duration_s=self._duration_s)
        self.n = self._sim.n_joints
        self._sim_q0 = self._sim.state[: self.n]
        self.ts = float(self.scenario.sim.ts_s)
        self.supply_pa = float(self.scenario.hydraulics.supply.supply_pressure_pa)
        self.limit = np.asarray(self.scenario.valve_limit_v, dtype=np.float64)
        self.normalize_action = bool(normalize_action)
        if self.normalize_action:
            self.action_scale = self.limit.copy()
            self.action_space = spaces.Box(low=-1.0, high=1.0, shape=(self.n,), dtype=np.float32)
        else:
            self.action_scale = np.ones(self.n)
            self.action_space = spaces.Box(
                low=-self.limit.astype(np.float32), high=self.limit.astype(np.float32), dtype=np.float32
            )
        self.observation_space = spaces.Box(
            low=-np.inf, high=np.inf, shape=(6 * self.n,), dtype=np.float32
        )
        self._x = self._sim.state
        self._t = 0.0
        self._ref = self._sim.reference()[:2]
        self._steps = 0

    def _obs(self) -> np.ndarray:
        n = self.n
        qd, dqd = self._ref
        x = self._x
        return np.concatenate(
            [x[:n], x[n : 2 * n], x[2 * n : 3 * n] / self.supply_pa, x[3 * n :] / self.supply_pa, qd, dqd]
        ).astype(np.float32)

    def _error(self) -> np.ndarray:
        return self._x[: self.n] - self._ref[0]

    def reset(
        self, *, seed: Optional[int] = None, options: Optional[dict[str, Any]] = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Starts an episode at the scenario's initial state (perturbed by
        ``init_noise_rad``), t = 0, with a fresh controller.

        Args:
            seed: seeds ``self.np_random``.
            options: unused.

        Returns:
            The first observation and an info dict with ``t``.
        """
        super().reset(seed=seed)
        q0 = None
        if self.init_noise_rad > 0.0:
            q0 = self._sim_q0 + self.np_random.uniform(-self.init_noise_rad, self.init_noise_rad, self.n)
        self._sim = Simulator(self.scenario, q0=q0, duration_s=self._duration_s)
        self._x = self._sim.state
        self._t = 0.0
        self._ref = self._sim.reference()[:2]
        self._steps = 0
        return self._obs(), {"t": 0.0}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Holds the action over ``frame_skip`` control samples.

        Args:
            action: shape (n,): normalised commands in [-1, 1] (volts with
                ``normalize_action=False``), clipped to the action space.

        Returns:
            ``(observation, reward, terminated, truncated, info)``; info has
            ``t``, ``u`` (the last command applied, V) and ``e`` (rad).
        """
        a = np.asarray(action, dtype=np.float64).reshape(self.n) * self.action_scale
        a = np.clip(a, -self.limit, self.limit)
        n = self.n
        finite = True
        try:
            self._sim.step(a, residual=self.residual, samples=self.frame_skip)
            self._x = self._sim.state
            self._t = self._sim.t
            self._ref = self._sim.reference()[:2]
            u = self._sim.input
        except SimulationError as err:
            # The run ended at the non-finite state; the observation keeps
            # the last finite one.
            finite = False
            self._t = err.t
            u = a
        self._steps += 1
        e = self._error()
        reward = -float(np.linalg.norm(e)) if finite else -float(self.max_error_rad * np.sqrt(n))
        terminated = (not finite) or bool(np.max(np.abs(e)) > self.max_error_rad)
        truncated = self._steps >= self.max_steps
        info = {"t": self._t, "u": u, "e": e}
        return self._obs(), reward, terminated, truncated, info


# Importing this module registers the environment (once: a reload keeps the
# first registration).
if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="hydro.gym:HydraulicArmEnv")
