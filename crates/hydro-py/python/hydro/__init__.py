"""hydro: prescribed-performance RISE-NN control of hydraulic manipulators.

Python bindings of the Rust reproduction of Deng, Zhou, Zhou and Yao,
"Neural Network-Based Adaptive Asymptotic Prescribed Performance Tracking
Control of Hydraulic Manipulators", IEEE TSMC: Systems, 2022.

- :class:`Scenario`: a closed-loop experiment (the TOML file's tables and
  keys as attributes); :meth:`Scenario.paper`, :meth:`Scenario.heavy` and
  :meth:`Scenario.excavator` are the shipped ones. Every function that
  takes a scenario also takes the path of a scenario TOML file.
- :func:`simulate` / :func:`simulate_many`: bulk runs in Rust, returning
  :class:`SimulationResult` objects of NumPy arrays (time first).
- :class:`Controller` and :class:`Plant`: the controller and the plant step
  by step, for users who own the loop or the plant.
- :func:`check_gains`: the Theorem's conditions (SPEC.md 2.7) for a
  scenario's gains, the report of ``hydro check-gains``.
- :mod:`hydro.gym`: a Gymnasium environment, registered as
  ``"hydro/HydraulicArm-v0"`` on import (needs the ``gym`` extra);
  :mod:`hydro.plot`: the paper's figures (needs the ``plot`` extra).

Example:
    >>> import hydro
    >>> r = hydro.simulate(hydro.Scenario.paper())
    >>> r.e.shape == (r.t.size, 2)
    True
"""

from hydro._hydro import (
    CONTROLLERS,
    LAWS,
    SIGNALS,
    ConfigError,
    Controller,
    Plant,
    Scenario,
    ScenarioTable,
    ScenarioTableList,
    SimulationError,
    SimulationResult,
    Simulator,
    __version__,
    check_gains,
    simulate,
    simulate_many,
)

__all__ = [
    "CONTROLLERS",
    "LAWS",
    "SIGNALS",
    "ConfigError",
    "Controller",
    "Plant",
    "Scenario",
    "ScenarioTable",
    "ScenarioTableList",
    "SimulationError",
    "SimulationResult",
    "Simulator",
    "__version__",
    "check_gains",
    "simulate",
    "simulate_many",
]
