//! `hydro.Simulator`: the closed loop of `hydro run` one sample at a time
//! (hydro-sim's [`Simulator`], the loop every run uses), for the Gym
//! environment and for callers that act between samples. It steps the
//! paper's three controllers on the hydraulic arm; the other laws of
//! `hydro_sim::laws::LAWS` (computed torque on the torque arm) run whole
//! through `simulate`.
//!
//! Between calls the run is a [`Suspended`] value (owned, no borrows); each
//! call resumes it with the parts this object owns (setup, envelope,
//! controller), steps, and suspends it again: a move of the run state, no
//! copy of the loop.

use std::time::Instant;

use hydro_sim::hydraulic_arm::{ArmState, HydraulicArm};
use hydro_sim::hydro_core::na::SVector;
use hydro_sim::hydro_core::{
    BacksteppingController, Controller, PlanarArm, PrescribedPerformance, Variant,
};
use hydro_sim::plant::JointPlant;
use hydro_sim::reference::Sinusoid;
use hydro_sim::run::{Method, NoHooks, RunOutput, SimError, Simulator, Suspended};
use hydro_sim::scenario::{Scenario, Setup, NODES};
use numpy::PyArray1;
use pyo3::prelude::*;

use crate::error::{Error, Result};
use crate::scenario::scenario_arg;
use crate::sim::SimulationResult;

type Ppf<const N: usize> = BacksteppingController<f64, PlanarArm<f64, N>, N, NODES>;
type PpfState<const N: usize> = <Ppf<N> as Controller<f64, N>>::State;
type Arm<const N: usize> = HydraulicArm<PlanarArm<f64, N>, N>;
type Sim<'a, 'h, const N: usize> = Simulator<
    'a,
    'h,
    Arm<N>,
    PlanarArm<f64, N>,
    Sinusoid<N>,
    PrescribedPerformance<f64, N>,
    Ppf<N>,
    NoHooks,
    N,
>;

/// One scenario's run with its parts, suspended between calls.
struct Owned<const N: usize> {
    setup: Setup<N>,
    envelope: PrescribedPerformance<f64, N>,
    controller: Ppf<N>,
    run: Option<Suspended<ArmState<N>, PpfState<N>, N>>,
    scenario: Scenario,
    variant: Variant,
    /// Wall time spent inside the loop so far (s).
    wall_s: f64,
}

impl<const N: usize> Owned<N> {
    fn new(
        s: &Scenario,
        variant: Variant,
        q0: Option<&[f64]>,
        duration_s: Option<f64>,
    ) -> Result<Self> {
        let mut setup = s.build::<N>()?;
        if let Some(q0) = q0 {
            if q0.len() != N || !q0.iter().all(|x| x.is_finite()) {
                return Err(Error::Value(format!(
                    "q0: expected {N} finite angles (rad), got {q0:?}"
                )));
            }
            setup.x0.q = SVector::from_column_slice(q0);
        }
        if let Some(d) = duration_s {
            if !(d.is_finite() && d > 0.0) {
                return Err(Error::Value(format!(
                    "duration_s: expected a positive time, got {d}"
                )));
            }
            let mut scenario = s.clone();
            scenario.sim.duration_s = d;
            // The recording is reserved up front: check its size as for a scenario.
            scenario.validate()?;
            setup.sim.duration_s = d;
        }
        let (controller, envelope) = setup.controller_and_envelope(variant);
        let mut me = Self {
            setup,
            envelope,
            controller,
            run: None,
            scenario: s.clone(),
            variant,
            wall_s: 0.0,
        };
        let l = me.setup.closed_loop(&me.envelope, Method::Rk4);
        let mut hooks = NoHooks;
        me.run = Some(Simulator::new(&l, &me.controller, &mut hooks).suspend());
        Ok(me)
    }

    /// Resumes the run, applies `f`, suspends it again; a [`SimError`]
    /// from `f` ends the run with its partial result.
    fn with<T>(
        &mut self,
        f: impl FnOnce(&mut Sim<'_, '_, N>) -> std::result::Result<T, SimError>,
    ) -> Result<T> {
        let Self {
            setup,
            envelope,
            controller,
            run,
            scenario,
            variant,
            wall_s,
        } = self;
        let s = run.take().ok_or_else(|| {
            Error::Value("the run has finished (result() was called, or it failed)".into())
        })?;
        let start = Instant::now();
        let l = setup.closed_loop(envelope, Method::Rk4);
        let mut hooks = NoHooks;
        let mut sim = Simulator::resume(&l, controller, &mut hooks, s);
        let out = f(&mut sim);
        *wall_s += start.elapsed().as_secs_f64();
        match out {
            Ok(v) => {
                *run = Some(sim.suspend());
                Ok(v)
            }
            Err(e) => Err(Error::Simulation {
                failure: sim.fail(e),
                scenario: Box::new(scenario.clone()),
                controller: variant.name().to_string(),
            }),
        }
    }
}

/// [`Owned`] for any joint count.
trait Stepper: Send + Sync {
    fn n(&self) -> usize;
    fn name(&self) -> &'static str;
    fn scenario(&self) -> &Scenario;
    fn wall_s(&self) -> f64;
    fn clock(&mut self) -> Result<(f64, u64, u64, bool)>;
    fn state(&mut self) -> Result<Vec<f64>>;
    fn input(&mut self) -> Result<Vec<f64>>;
    fn reference(&mut self) -> Result<[Vec<f64>; 4]>;
    fn sample(&mut self) -> Result<Vec<f64>>;
    fn step(&mut self, u: Option<&[f64]>, residual: bool, samples: u64) -> Result<bool>;
    fn advance_to(&mut self, t: f64) -> Result<()>;
    fn finish(&mut self) -> Result<RunOutput>;
}

impl<const N: usize> Stepper for Owned<N> {
    fn n(&self) -> usize {
        N
    }
    fn name(&self) -> &'static str {
        self.variant.name()
    }
    fn scenario(&self) -> &Scenario {
        &self.scenario
    }
    fn wall_s(&self) -> f64 {
        self.wall_s
    }
    fn clock(&mut self) -> Result<(f64, u64, u64, bool)> {
        self.with(|s| Ok((s.time(), s.index(), s.last_index(), s.is_done())))
    }
    fn state(&mut self) -> Result<Vec<f64>> {
        self.with(|s| Ok(<Arm<N> as JointPlant<N>>::to_flat(s.state())))
    }
    fn input(&mut self) -> Result<Vec<f64>> {
        self.with(|s| Ok(s.input().as_slice().to_vec()))
    }
    fn reference(&mut self) -> Result<[Vec<f64>; 4]> {
        self.with(|s| {
            let r = s.reference();
            Ok([r.q, r.dq, r.ddq, r.dddq].map(|v| v.as_slice().to_vec()))
        })
    }
    fn sample(&mut self) -> Result<Vec<f64>> {
        self.with(|s| Ok(s.sample().as_slice().to_vec()))
    }
    fn step(&mut self, u: Option<&[f64]>, residual: bool, samples: u64) -> Result<bool> {
        let u = match u {
            Some(u) if u.len() != N || !u.iter().all(|x| x.is_finite()) => {
                return Err(Error::Value(format!(
                    "u: expected {N} finite valve commands (V), got {u:?}"
                )))
            }
            Some(u) => Some(SVector::<f64, N>::from_column_slice(u)),
            None => None,
        };
        let limit = self.setup.controller.valve_limit_v;
        self.with(|s| {
            for _ in 0..samples {
                if s.is_done() {
                    break;
                }
                if let Some(a) = u {
                    let base = if residual {
                        s.sample()
                    } else {
                        SVector::zeros()
                    };
                    let mut cmd = base + a;
                    for (c, l) in cmd.iter_mut().zip(limit.iter()) {
                        *c = c.clamp(-l, *l);
                    }
                    s.set_command(cmd);
                }
                s.integrate()?;
                // The sample at the new time, so that it is taken (and
                // recorded) once the last interval is integrated.
                if s.index() == s.last_index() {
                    s.sample();
                }
            }
            Ok(!s.is_done())
        })
    }
    fn advance_to(&mut self, t: f64) -> Result<()> {
        self.with(|s| {
            s.advance_to(t)?;
            if s.index() == s.last_index() {
                s.sample();
            }
            Ok(())
        })
    }
    fn finish(&mut self) -> Result<RunOutput> {
        let out = self.with(|s| {
            s.sample();
            Ok(())
        });
        out?;
        let run = self
            .run
            .take()
            .ok_or_else(|| Error::Value("the run has finished".into()))?;
        let l = self.setup.closed_loop(&self.envelope, Method::Rk4);
        let mut hooks = NoHooks;
        Ok(Simulator::resume(&l, &self.controller, &mut hooks, run).finish())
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
///     controller (str): ``"ppf-rise-nn"`` (default), ``"rise-nn"`` or
///         ``"rise"`` (the laws of :data:`LAWS` on the hydraulic arm;
///         :func:`simulate` runs the others).
///     q0 (Sequence[float] | None): initial joint angles (rad) instead of
///         the scenario's (the pressures keep the scenario's static balance).
///     duration_s (float | None): the run's length instead of ``sim.duration_s``.
///
/// Raises:
///     ConfigError: the scenario is invalid.
///     ValueError: ``controller`` names none of the three (the message
///         says when it is a law on another plant), or a bad ``q0`` or
///         ``duration_s``.
///
/// Example:
///     >>> sim = hydro.Simulator(hydro.Scenario.paper(), duration_s=0.01)
///     >>> while sim.step():
///     ...     pass
///     >>> sim.result().q.shape[1]
///     2
#[pyclass(name = "Simulator", module = "hydro._hydro")]
pub struct PySimulator {
    inner: Box<dyn Stepper>,
    /// The constructor's arguments (scenario, controller, q0, duration_s).
    args: (Scenario, Variant, Option<Vec<f64>>, Option<f64>),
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
        variant: Variant,
        q0: Option<Vec<f64>>,
        duration_s: Option<f64>,
    ) -> Result<Self> {
        let q = q0.as_deref();
        let inner: Box<dyn Stepper> = hydro_sim::with_joints!(s.joints(), N => {
            Box::new(Owned::<N>::new(s, variant, q, duration_s)?) as Box<dyn Stepper>
        })
        .map_err(Error::Scenario)?;
        Ok(Self {
            inner,
            args: (s.clone(), variant, q0, duration_s),
            log: Vec::new(),
        })
    }

    fn apply(&mut self, py: Python<'_>, call: &Call) -> Result<()> {
        match call {
            Call::Step(u, residual, samples) => {
                self.inner.step(u.as_deref(), *residual, *samples)?;
            }
            Call::AdvanceTo(t) => self.inner.advance_to(*t)?,
            Call::Sample(_) => {
                self.inner.sample()?;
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
        let variant = crate::convert::variant(controller)?;
        let s = scenario_arg(py, scenario, "scenario")?;
        Self::build(&s, variant, q0, duration_s)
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
        let (s, v, q0, d) = &me.args;
        Ok((
            slf.get_type().getattr("_replay")?,
            (
                Py::new(py, crate::scenario::PyScenario::new(s.clone()))?,
                v.name(),
                q0.clone(),
                *d,
                me.log.clone(),
            ),
        ))
    }

    /// The number of joints n.
    #[getter]
    fn n_joints(&self) -> usize {
        self.inner.n()
    }

    /// The current time t_k (s).
    #[getter]
    fn t(&mut self) -> Result<f64> {
        Ok(self.inner.clock()?.0)
    }

    /// The current sample index k.
    #[getter]
    fn index(&mut self) -> Result<u64> {
        Ok(self.inner.clock()?.1)
    }

    /// The last sample index K = round(duration / T_s).
    #[getter]
    fn last_index(&mut self) -> Result<u64> {
        Ok(self.inner.clock()?.2)
    }

    /// Whether the last sample was taken (no more :meth:`step`).
    #[getter]
    fn done(&mut self) -> Result<bool> {
        Ok(self.inner.clock()?.3)
    }

    /// The true plant state at t_k, ``[q, dq, p1, p2]`` (rad, rad/s, Pa,
    /// Pa), shape (4n,) (a new array).
    #[getter]
    fn state(&mut self, py: Python<'_>) -> Result<Py<PyArray1<f64>>> {
        Ok(array(py, &self.inner.state()?))
    }

    /// The command the plant received over the last interval
    /// [t_k−1, t_k) (V), shape (n,); zeros at k = 0.
    #[getter]
    fn input(&mut self, py: Python<'_>) -> Result<Py<PyArray1<f64>>> {
        Ok(array(py, &self.inner.input()?))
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
        let [a, b, c, d] = self.inner.reference()?;
        Ok((array(py, &a), array(py, &b), array(py, &c), array(py, &d)))
    }

    /// Takes sample k if it was not taken (measure, control, metrics,
    /// record) and returns the controller's command u_k (V), shape (n,).
    fn sample(&mut self, py: Python<'_>) -> Result<Py<PyArray1<f64>>> {
        let u = self.inner.sample()?;
        self.log.push(Call::Sample(true));
        Ok(array(py, &u))
    }

    /// Takes ``samples`` control samples, each followed by the plant's
    /// integration over one period; the last one (k = K) is taken too.
    ///
    /// Args:
    ///     u (Sequence[float] | None): the command the plant receives over
    ///         these samples (V), clipped to ±``valve.limit_v``; ``None``:
    ///         the controller's own u_k.
    ///     residual (bool): add ``u`` to the controller's u_k (then clip).
    ///     samples (int): how many samples.
    ///
    /// Returns:
    ///     bool: False once the last sample was taken.
    ///
    /// Raises:
    ///     SimulationError: the plant state became non-finite (the run ends;
    ///         ``.partial`` has it up to there).
    #[pyo3(signature = (u = None, *, residual = false, samples = 1))]
    fn step(&mut self, u: Option<Vec<f64>>, residual: bool, samples: u64) -> Result<bool> {
        let more = self.inner.step(u.as_deref(), residual, samples)?;
        self.log.push(Call::Step(u, residual, samples));
        Ok(more)
    }

    /// Steps with the controller's commands until t_k ≥ ``t`` − T_s/2 (or
    /// the end): the sample at ``t`` is the next one taken.
    ///
    /// Raises:
    ///     SimulationError: as :meth:`step`.
    fn advance_to(&mut self, t: f64) -> Result<()> {
        self.inner.advance_to(t)?;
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
        let out = self.inner.finish()?;
        self.log.push(Call::Finish("result".into()));
        Ok(SimulationResult::from_named(
            py,
            self.inner.scenario(),
            self.inner.name(),
            out,
            self.inner.wall_s(),
        )?)
    }

    fn __repr__(&mut self) -> String {
        match self.inner.clock() {
            Ok((t, k, end, _)) => format!(
                "<hydro.Simulator {} on '{}': sample {k} of {end}, t = {t} s>",
                self.inner.name(),
                self.inner.scenario().name
            ),
            Err(_) => format!(
                "<hydro.Simulator {} on '{}': finished>",
                self.inner.name(),
                self.inner.scenario().name
            ),
        }
    }
}
