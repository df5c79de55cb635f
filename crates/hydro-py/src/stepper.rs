//! `hydro.Simulator`: the closed loop of `hydro run` one sample at a time,
//! for the Gym environment and for callers that act between samples: any
//! law of `hydro_sim::laws::LAWS` on its plant, through hydro-sim's
//! [`Stepping`] (the entry's `start`, the loop every run uses).

use hydro_sim::laws::Entry;
use hydro_sim::scenario::Scenario;
use hydro_sim::stepping::{StepError, Stepping};
use numpy::PyArray1;
use pyo3::prelude::*;

use crate::error::{Error, Result};
use crate::scenario::scenario_arg;
use crate::sim::SimulationResult;

/// A stepped run and what its errors name.
struct Run {
    inner: Box<dyn Stepping>,
    scenario: Scenario,
    law: &'static Entry,
}

impl Run {
    /// `r`, with a [`StepError`] as the bindings' error.
    fn map<T>(&self, r: std::result::Result<T, StepError>) -> Result<T> {
        r.map_err(|e| match e {
            StepError::Failed(failure) => Error::Simulation {
                failure,
                scenario: Box::new(self.scenario.clone()),
                controller: self.law.name.to_string(),
            },
            StepError::Finished => {
                Error::Value("the run has finished (result() was called, or it failed)".into())
            }
            StepError::Command(m) => Error::Value(m),
        })
    }

    fn clock(&mut self) -> Result<hydro_sim::stepping::Clock> {
        let c = self.inner.clock();
        self.map(c)
    }
}

/// The closed loop of :func:`hydro.simulate` one control sample at a time:
/// the same loop (hydro-sim's ``run::Simulator``), so stepping a scenario
/// to its end gives ``simulate``'s result bit for bit.
///
/// At sample k (time t_k = k·``sim.ts_s``) the controller computes u_k
/// from the measurement and the reference, the metrics and the record take
/// the sample, and :meth:`step` integrates the plant over [t_k, t_k+1) with
/// the command held (``sim.substeps`` RK4 steps): u_k, or the caller's.
///
/// Args:
///     scenario (Scenario | str | os.PathLike): the experiment.
///     controller (str): a law of :data:`LAWS` (default ``"ppf-rise-nn"``),
///         on its plant: the paper's three on the hydraulic arm,
///         ``"computed-torque"`` on the torque arm.
///     q0 (Sequence[float] | None): initial joint angles (rad) instead of
///         the scenario's (the pressures keep the scenario's static balance).
///     duration_s (float | None): the run's length instead of ``sim.duration_s``.
///
/// Raises:
///     ConfigError: the scenario is invalid, or a bad ``q0`` (field
///         ``q0``) or ``duration_s`` (field ``sim.duration_s``).
///     ValueError: ``controller`` names no law of :data:`LAWS`.
///
/// Example:
///     >>> sim = hydro.Simulator(hydro.Scenario.paper(), duration_s=0.01)
///     >>> while sim.step():
///     ...     pass
///     >>> sim.result().q.shape[1]
///     2
#[pyclass(name = "Simulator", module = "hydro._hydro")]
pub struct PySimulator {
    run: Run,
    /// The constructor's arguments (q0, duration_s; the scenario and the
    /// law are the run's).
    args: (Option<Vec<f64>>, Option<f64>),
    /// Every call that advanced the run, in order: a copy (deepcopy,
    /// pickle) is the constructor and this replayed, the same loop on the
    /// same inputs, so it continues bit for bit.
    log: Vec<Call>,
}

/// A call that changed a [`PySimulator`]'s run.
#[derive(Debug, Clone, PartialEq, IntoPyObject, FromPyObject)]
enum Call {
    /// `step(u, residual, samples)`.
    Step(Option<Vec<f64>>, bool, u64),
    /// `sample()` (a `True`, so that it is not a bare `None`; before
    /// `AdvanceTo`, as a float never reads as a bool but a bool reads as
    /// a float).
    Sample(bool),
    /// `advance_to(t)`.
    AdvanceTo(f64),
    /// `result()`.
    Finish(String),
}

impl PySimulator {
    fn build(
        s: &Scenario,
        law: &'static Entry,
        q0: Option<Vec<f64>>,
        duration_s: Option<f64>,
    ) -> Result<Self> {
        let inner = (law.start)(s, q0.as_deref(), duration_s)?;
        Ok(Self {
            run: Run {
                inner,
                scenario: s.clone(),
                law,
            },
            args: (q0, duration_s),
            log: Vec::new(),
        })
    }

    fn apply(&mut self, py: Python<'_>, call: &Call) -> Result<()> {
        match call {
            Call::Step(u, residual, samples) => {
                let r = self.run.inner.step(u.as_deref(), *residual, *samples);
                self.run.map(r)?;
            }
            Call::AdvanceTo(t) => {
                let r = self.run.inner.advance_to(*t);
                self.run.map(r)?;
            }
            Call::Sample(_) => {
                let r = self.run.inner.sample();
                self.run.map(r)?;
            }
            Call::Finish(_) => {
                self.result(py)?;
            }
        }
        Ok(())
    }
}

fn array(py: Python<'_>, v: &[f64]) -> Py<PyArray1<f64>> {
    PyArray1::from_slice(py, v).unbind()
}

#[pymethods]
impl PySimulator {
    #[new]
    #[pyo3(signature = (scenario, controller = "ppf-rise-nn", *, q0 = None, duration_s = None))]
    fn new(
        py: Python<'_>,
        scenario: &Bound<'_, PyAny>,
        controller: &str,
        q0: Option<Vec<f64>>,
        duration_s: Option<f64>,
    ) -> Result<Self> {
        let law = crate::convert::law(controller)?;
        let s = scenario_arg(py, scenario, "scenario")?;
        Self::build(&s, law, q0, duration_s)
    }

    /// Rebuilds a simulator from :meth:`__reduce__`'s state: constructs it
    /// and replays the calls that advanced it.
    #[staticmethod]
    fn _replay(
        py: Python<'_>,
        scenario: &Bound<'_, PyAny>,
        controller: &str,
        q0: Option<Vec<f64>>,
        duration_s: Option<f64>,
        log: Vec<Call>,
    ) -> Result<Self> {
        let mut me = Self::new(py, scenario, controller, q0, duration_s)?;
        for call in &log {
            me.apply(py, call)?;
        }
        me.log = log;
        Ok(me)
    }

    /// Pickle and deepcopy support: the constructor's arguments and the
    /// log of calls that advanced the run, replayed on loading (which takes
    /// as long as those calls did).
    #[allow(clippy::type_complexity)]
    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(
        Bound<'py, PyAny>,
        (
            Py<crate::scenario::PyScenario>,
            &'static str,
            Option<Vec<f64>>,
            Option<f64>,
            Vec<Call>,
        ),
    )> {
        let py = slf.py();
        let me = slf.borrow();
        let (q0, d) = &me.args;
        Ok((
            slf.get_type().getattr("_replay")?,
            (
                Py::new(
                    py,
                    crate::scenario::PyScenario::new(me.run.scenario.clone()),
                )?,
                me.run.law.name,
                q0.clone(),
                *d,
                me.log.clone(),
            ),
        ))
    }

    /// The number of joints n.
    #[getter]
    fn n_joints(&self) -> usize {
        self.run.inner.joints()
    }

    /// The current time t_k (s).
    #[getter]
    fn t(&mut self) -> Result<f64> {
        Ok(self.run.clock()?.t)
    }

    /// The current sample index k.
    #[getter]
    fn index(&mut self) -> Result<u64> {
        Ok(self.run.clock()?.index)
    }

    /// The last sample index K = round(duration / T_s).
    #[getter]
    fn last_index(&mut self) -> Result<u64> {
        Ok(self.run.clock()?.last_index)
    }

    /// Whether the last sample was taken (no more :meth:`step`).
    #[getter]
    fn done(&mut self) -> Result<bool> {
        Ok(self.run.clock()?.done)
    }

    /// The true plant state at t_k (a new array): ``[q, dq, p1, p2]`` (rad,
    /// rad/s, Pa, Pa), shape (4n,), on the hydraulic arm; ``[q, dq]``,
    /// shape (2n,), on the torque arm (``"computed-torque"``).
    #[getter]
    fn state(&mut self, py: Python<'_>) -> Result<Py<PyArray1<f64>>> {
        let x = self.run.inner.state();
        Ok(array(py, &self.run.map(x)?))
    }

    /// The command the plant received over the last interval
    /// [t_k−1, t_k) in the plant's unit (V, or N·m on the torque arm),
    /// shape (n,); zeros at k = 0.
    #[getter]
    fn input(&mut self, py: Python<'_>) -> Result<Py<PyArray1<f64>>> {
        let u = self.run.inner.input();
        Ok(array(py, &self.run.map(u)?))
    }

    /// The reference at t_k: ``(qd, dqd, ddqd, dddqd)``, each shape (n,).
    #[allow(clippy::type_complexity)]
    fn reference(
        &mut self,
        py: Python<'_>,
    ) -> Result<(
        Py<PyArray1<f64>>,
        Py<PyArray1<f64>>,
        Py<PyArray1<f64>>,
        Py<PyArray1<f64>>,
    )> {
        let r = self.run.inner.reference();
        let [a, b, c, d] = self.run.map(r)?;
        Ok((array(py, &a), array(py, &b), array(py, &c), array(py, &d)))
    }

    /// Takes sample k if it was not taken (measure, control, metrics,
    /// record) and returns the controller's command u_k (V, or N·m on the
    /// torque arm), shape (n,).
    fn sample(&mut self, py: Python<'_>) -> Result<Py<PyArray1<f64>>> {
        let u = self.run.inner.sample();
        let u = self.run.map(u)?;
        self.log.push(Call::Sample(true));
        Ok(array(py, &u))
    }

    /// Takes ``samples`` control samples, each followed by the plant's
    /// integration over one period; the last one (k = K) is taken too.
    ///
    /// Args:
    ///     u (Sequence[float] | None): the command the plant receives over
    ///         these samples, in its unit, clipped to the law's limit
    ///         (±``valve_limit_v`` V on the hydraulic arm, computed torque's
    ///         torque limit on the torque arm); ``None``: the controller's
    ///         own u_k.
    ///     residual (bool): add ``u`` to the controller's u_k (then clip).
    ///     samples (int): how many samples.
    ///
    /// Returns:
    ///     bool: False once the last sample was taken.
    ///
    /// Raises:
    ///     SimulationError: the plant state became non-finite (the run ends;
    ///         ``.partial`` has it up to there).
    ///     ValueError: ``u`` is not n finite numbers.
    #[pyo3(signature = (u = None, *, residual = false, samples = 1))]
    fn step(&mut self, u: Option<Vec<f64>>, residual: bool, samples: u64) -> Result<bool> {
        let more = self.run.inner.step(u.as_deref(), residual, samples);
        let more = self.run.map(more)?;
        self.log.push(Call::Step(u, residual, samples));
        Ok(more)
    }

    /// Steps with the controller's commands until t_k ≥ ``t`` − T_s/2 (or
    /// the end): the sample at ``t`` is the next one taken.
    ///
    /// Raises:
    ///     SimulationError: as :meth:`step`.
    fn advance_to(&mut self, t: f64) -> Result<()> {
        let r = self.run.inner.advance_to(t);
        self.run.map(r)?;
        self.log.push(Call::AdvanceTo(t));
        Ok(())
    }

    /// Ends the run and returns the record and metrics of the samples
    /// taken (the current one included), as :func:`simulate` does; the
    /// simulator cannot step afterwards.
    ///
    /// Returns:
    ///     SimulationResult: the run so far.
    fn result(&mut self, py: Python<'_>) -> Result<SimulationResult> {
        let out = self.run.inner.finish();
        let out = self.run.map(out)?;
        self.log.push(Call::Finish("result".into()));
        Ok(SimulationResult::from_named(
            py,
            &self.run.scenario,
            self.run.law.name,
            out,
            self.run.inner.wall_s(),
        )?)
    }

    fn __repr__(&mut self) -> String {
        let (name, scenario) = (self.run.law.name, self.run.scenario.name().to_string());
        match self.run.clock() {
            Ok(c) => format!(
                "<hydro.Simulator {name} on '{scenario}': sample {} of {}, t = {} s>",
                c.index, c.last_index, c.t
            ),
            Err(_) => format!("<hydro.Simulator {name} on '{scenario}': finished>"),
        }
    }
}
