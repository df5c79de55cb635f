//! `hydro.simulate(s, controller=fn)`: a Python callable as the control law
//! of the closed loop, run by [`hydro_sim::run::Simulator`] (the loop of
//! every other run) with the GIL held.
//!
//! At every sample k the loop calls `fn(t, q, dq, p1, p2, qd, dqd, ddqd)`
//! with t_k (s) and the measurement and reference as float64 arrays of
//! shape (n,) (rad, rad/s, Pa, Pa, rad, rad/s, rad/s²); `fn` returns the
//! valve command u_k (V), n numbers (a sequence or an array), which is
//! held over [t_k, t_k+1), clipped to ±`valve_limit_v` by
//! `hydro_core::clip_command` (the saturation the metrics count). The
//! metrics and the record are those of any run, measured against the scenario's PPF envelope; the telemetry is PD's
//! ([`PdTelemetry`]: e, the unclipped command, the saturation flags), so
//! z1 = e, ρ = 1 and Δ̂d, z2, z3 are zero. The cost per sample is in
//! `simulate`'s docstring (`scripts/callable_cost.py` measures it).

use std::cell::RefCell;
use std::time::Instant;

use hydro_sim::hydro_core::na::SVector;
use hydro_sim::hydro_core::{
    clip_command, Command, Controller, Measurement, PdTelemetry, Reference,
};
use hydro_sim::run::{Law, Method, NoHooks, SimError, Simulator};
use hydro_sim::scenario::Scenario;
use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::error::{Error, Result};
use crate::sim::{SimulationResult, SIGNAL_CHECK};

/// The name of a callable controller's results.
pub(crate) const NAME: &str = "python";

/// A Python callable as a [`Controller`]: the first exception it raises
/// (or a bad return value) is kept, and the command is zero from then on;
/// the runner stops at that sample.
struct PyLaw<'py, const N: usize> {
    f: Bound<'py, PyAny>,
    limit: SVector<f64, N>,
    error: RefCell<Option<PyErr>>,
}

impl<const N: usize> PyLaw<'_, N> {
    fn call(
        &self,
        t: f64,
        m: &Measurement<f64, N>,
        r: &Reference<f64, N>,
    ) -> PyResult<SVector<f64, N>> {
        let py = self.f.py();
        let a = |v: &SVector<f64, N>| PyArray1::from_slice(py, v.as_slice());
        let out = self.f.call1((
            t,
            a(&m.q),
            a(&m.dq),
            a(&m.p1),
            a(&m.p2),
            a(&r.q),
            a(&r.dq),
            a(&r.ddq),
        ))?;
        let u: Vec<f64> = out.extract().map_err(|_| {
            PyValueError::new_err(format!(
                "controller: expected {N} numbers (the valve command, V) at t = {t} s, got {}",
                out.repr().map(|r| r.to_string()).unwrap_or_default()
            ))
        })?;
        if u.len() != N {
            return Err(PyValueError::new_err(format!(
                "controller: expected {N} numbers (the valve command, V) at t = {t} s, got {}",
                u.len()
            )));
        }
        if let Some(i) = u.iter().position(|x| !x.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "controller: u[{i}] = {} at t = {t} s is not finite",
                u[i]
            )));
        }
        Ok(SVector::from_column_slice(&u))
    }
}

impl<const N: usize> Controller<f64, N> for PyLaw<'_, N> {
    type State = ();
    type Telemetry = PdTelemetry<f64, N>;

    fn init_state(&self) {}

    fn update(
        &self,
        _state: &mut (),
        m: &Measurement<f64, N>,
        r: &Reference<f64, N>,
        t: f64,
        _dt: f64,
    ) -> Command<f64, N, PdTelemetry<f64, N>> {
        let mut telemetry = PdTelemetry::default();
        let mut u = SVector::zeros();
        if self.error.borrow().is_some() {
            return Command { u, telemetry };
        }
        match self.call(t, m, r) {
            Ok(v) => {
                // `call` refused a non-finite command, so this only clips.
                u = clip_command(&v, &self.limit, &mut telemetry.flags);
                telemetry.u_unsat = v;
            }
            Err(e) => *self.error.borrow_mut() = Some(e),
        }
        telemetry.e = m.q - r.q;
        Command { u, telemetry }
    }
}

impl<const N: usize> Law<N> for PyLaw<'_, N> {
    fn has_network(&self) -> bool {
        false
    }
}

/// Runs `f` as the controller of scenario `s` (see the module docs).
pub(crate) fn simulate_callable(
    py: Python<'_>,
    s: &Scenario,
    f: &Bound<'_, PyAny>,
    method: Method,
) -> Result<SimulationResult> {
    hydro_sim::with_joints!(s.joints(), N => run::<N>(py, s, f, method)).map_err(Error::Scenario)?
}

fn run<const N: usize>(
    py: Python<'_>,
    s: &Scenario,
    f: &Bound<'_, PyAny>,
    method: Method,
) -> Result<SimulationResult> {
    let setup = s.build::<N>()?;
    let envelope = setup
        .controller
        .ppf
        .build()
        .map_err(|e| Error::Internal(format!("validated setup: {e}")))?;
    let l = setup.closed_loop(&envelope, method);
    let law = PyLaw {
        f: f.clone(),
        limit: setup.controller.valve_limit_v,
        error: RefCell::new(None),
    };
    let mut hooks = NoHooks;
    let mut sim = Simulator::new(&l, &law, &mut hooks);
    let start = Instant::now();
    let mut last = Instant::now();
    loop {
        sim.sample();
        // An exception of `fn` (or of a signal handler: Ctrl-C) stops the
        // run at this sample and carries the partial result.
        let mut err = law.error.borrow_mut().take();
        if err.is_none() && last.elapsed() >= SIGNAL_CHECK {
            last = Instant::now();
            err = py.check_signals().err();
        }
        if let Some(err) = err {
            let (t, step) = (sim.time(), sim.index());
            let partial = sim.fail(SimError::Interrupted { t, step }).partial;
            let partial = SimulationResult::from_named(py, s, NAME, partial, f64::NAN)?;
            let partial = Py::new(py, partial)?.into_bound(py).into_any();
            return Err(crate::sim::interrupted(py, err, partial));
        }
        if sim.is_done() {
            break;
        }
        if let Err(e) = sim.integrate() {
            return Err(Error::Simulation {
                failure: sim.fail(e),
                scenario: Box::new(s.clone()),
                controller: NAME.to_string(),
            });
        }
    }
    let wall_s = start.elapsed().as_secs_f64();
    Ok(SimulationResult::from_named(
        py,
        s,
        NAME,
        sim.finish(),
        wall_s,
    )?)
}
