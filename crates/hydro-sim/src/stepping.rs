//! Any law of [`crate::laws::LAWS`] one control sample at a time, as an
//! owned object: [`Stepping`], the object-safe face of a
//! [`Simulator`] run, for callers that cannot hold the loop's borrows across
//! calls (the Python bindings' `hydro.Simulator` and the Gym environment).
//!
//! A [`Stepper`] owns a law's closed-loop [`Parts`] (plant, nominal model,
//! trajectory, envelope, x0, sampling, controller) and the run between calls
//! as a [`Suspended`] value; each call resumes it with those parts, steps and
//! suspends it again (a move of the run state, no copy of the loop). The
//! sampling loop is [`Simulator`]'s, so stepping a scenario to its end gives
//! the law's batch run ([`crate::laws::Entry::simulate`]) bit for bit.
//!
//! A law's entry makes its stepper from a scenario with [`start`] and a
//! function from the scenario's [`Setup`] to its [`Parts`], the same
//! function its batch runner uses (see [`crate::computed_torque::parts`]).

use std::time::Instant;

use hydro_core::na::SVector;
use hydro_core::{PlanarArm, PrescribedPerformance};

use crate::plant::{JointPlant, Plant};
use crate::reference::Sinusoid;
use crate::run::{
    Law, Loop, Method, NoHooks, RunOutput, SimConfig, SimError, SimFailure, Simulator, Suspended,
};
use crate::scenario::{Scenario, ScenarioError, Setup};

/// The owned parts of one law's closed loop on a scenario (what a [`Loop`]
/// borrows, plus the controller).
#[derive(Debug, Clone)]
pub struct Parts<P: JointPlant<N>, C, const N: usize> {
    /// The true plant.
    pub plant: P,
    /// The nominal model (for the true Δd of (28)).
    pub nominal: PlanarArm<f64, N>,
    /// The desired trajectory.
    pub trajectory: Sinusoid<N>,
    /// The envelope the metrics measure against.
    pub envelope: PrescribedPerformance<f64, N>,
    /// The plant's state at t = 0.
    pub x0: P::State,
    /// Sampling.
    pub sim: SimConfig,
    /// Hand the controller the plant's true q̈ (the acceleration oracle).
    pub supply_acceleration: bool,
    /// The control law.
    pub controller: C,
    /// The bound |u_i| ≤ limit_i a caller's command is clipped to, in the
    /// plant's input unit (the valve limit, the torque limit).
    pub command_limit: SVector<f64, N>,
}

impl<P: JointPlant<N>, C, const N: usize> Parts<P, C, N> {
    /// The closed loop of these parts, integrated by `method`.
    pub fn closed_loop(
        &self,
        method: Method,
    ) -> Loop<'_, P, PlanarArm<f64, N>, Sinusoid<N>, PrescribedPerformance<f64, N>, N> {
        Loop {
            plant: &self.plant,
            nominal: &self.nominal,
            trajectory: &self.trajectory,
            envelope: &self.envelope,
            x0: self.x0,
            sim: self.sim,
            method,
            supply_acceleration: self.supply_acceleration,
        }
    }
}

/// Why a call of a [`Stepping`] run did not step.
#[derive(Debug)]
pub enum StepError {
    /// The run failed (non-finite state, step too small); the run so far.
    /// Every later call is [`StepError::Finished`].
    Failed(Box<SimFailure>),
    /// The run was finished ([`Stepping::finish`]) or had failed.
    Finished,
    /// A caller's command of the wrong length or not finite.
    Command(String),
}

impl std::fmt::Display for StepError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StepError::Failed(e) => write!(f, "{}", e.error),
            StepError::Finished => write!(f, "the run has finished (or it failed)"),
            StepError::Command(m) => write!(f, "{m}"),
        }
    }
}

impl std::error::Error for StepError {}

/// The clock of a stepped run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Clock {
    /// t_k (s).
    pub t: f64,
    /// k.
    pub index: u64,
    /// K, the last sample index.
    pub last_index: u64,
    /// Whether sample K was taken.
    pub done: bool,
}

/// One law's run, stepped sample by sample (object safe: one type for
/// every law and joint count). Plant states and commands are flat slices
/// in the plant's layout ([`JointPlant::to_flat`]) and input unit.
pub trait Stepping: Send + Sync {
    /// The number of joints n.
    fn joints(&self) -> usize;
    /// Wall time spent inside the loop so far (s).
    fn wall_s(&self) -> f64;
    /// Where the run is.
    ///
    /// # Errors
    /// [`StepError::Finished`] after [`finish`](Self::finish).
    fn clock(&mut self) -> Result<Clock, StepError>;
    /// The true plant state at t_k, flat.
    ///
    /// # Errors
    /// As [`clock`](Self::clock).
    fn state(&mut self) -> Result<Vec<f64>, StepError>;
    /// The plant's input over the last interval (zero before the first).
    ///
    /// # Errors
    /// As [`clock`](Self::clock).
    fn input(&mut self) -> Result<Vec<f64>, StepError>;
    /// The reference at t_k: q_d, q̇_d, q̈_d, q⃛_d.
    ///
    /// # Errors
    /// As [`clock`](Self::clock).
    fn reference(&mut self) -> Result<[Vec<f64>; 4], StepError>;
    /// Takes sample k (once) and returns the law's command u_k.
    ///
    /// # Errors
    /// As [`clock`](Self::clock).
    fn sample(&mut self) -> Result<Vec<f64>, StepError>;
    /// Integrates up to `samples` intervals: the law's command, or `u`
    /// (clipped to [`Parts::command_limit`]) instead of it, or added to it
    /// with `residual`. Returns whether the run goes on.
    ///
    /// # Errors
    /// [`StepError::Command`] for a `u` of the wrong length or not finite;
    /// [`StepError::Failed`] if the run fails; as [`clock`](Self::clock).
    fn step(&mut self, u: Option<&[f64]>, residual: bool, samples: u64) -> Result<bool, StepError>;
    /// Integrates to the sample nearest `t` (s).
    ///
    /// # Errors
    /// As [`step`](Self::step).
    fn advance_to(&mut self, t: f64) -> Result<(), StepError>;
    /// Takes the current sample and ends the run: its record and metrics.
    ///
    /// # Errors
    /// As [`clock`](Self::clock).
    fn finish(&mut self) -> Result<RunOutput, StepError>;
}

type Run<P, C, const N: usize> =
    Suspended<<P as Plant>::State, <C as hydro_core::Controller<f64, N>>::State, N>;

/// A [`Stepping`] run of one law on its [`Parts`] (RK4, no hooks).
pub struct Stepper<P: JointPlant<N>, C: Law<N>, const N: usize> {
    parts: Parts<P, C, N>,
    run: Option<Run<P, C, N>>,
    wall_s: f64,
}

type Sim<'a, 'h, P, C, const N: usize> = Simulator<
    'a,
    'h,
    P,
    PlanarArm<f64, N>,
    Sinusoid<N>,
    PrescribedPerformance<f64, N>,
    C,
    NoHooks,
    N,
>;

impl<P, C, const N: usize> Stepper<P, C, N>
where
    P: JointPlant<N>,
    C: Law<N>,
{
    /// The run of `parts` at k = 0.
    pub fn new(parts: Parts<P, C, N>) -> Self {
        let run = {
            let l = parts.closed_loop(Method::Rk4);
            let mut hooks = NoHooks;
            Simulator::new(&l, &parts.controller, &mut hooks).suspend()
        };
        Self {
            parts,
            run: Some(run),
            wall_s: 0.0,
        }
    }

    /// Resumes the run, applies `f`, suspends it again; a [`SimError`]
    /// from `f` ends the run with its partial result.
    fn with<T>(
        &mut self,
        f: impl FnOnce(&mut Sim<'_, '_, P, C, N>) -> Result<T, SimError>,
    ) -> Result<T, StepError> {
        let s = self.run.take().ok_or(StepError::Finished)?;
        let start = Instant::now();
        let l = self.parts.closed_loop(Method::Rk4);
        let mut hooks = NoHooks;
        let mut sim = Simulator::resume(&l, &self.parts.controller, &mut hooks, s);
        let out = f(&mut sim);
        self.wall_s += start.elapsed().as_secs_f64();
        match out {
            Ok(v) => {
                self.run = Some(sim.suspend());
                Ok(v)
            }
            Err(e) => Err(StepError::Failed(sim.fail(e))),
        }
    }
}

impl<P, C, const N: usize> Stepping for Stepper<P, C, N>
where
    P: JointPlant<N> + Send + Sync,
    P::State: Send + Sync,
    C: Law<N> + Send + Sync,
    C::State: Send + Sync,
{
    fn joints(&self) -> usize {
        N
    }
    fn wall_s(&self) -> f64 {
        self.wall_s
    }
    fn clock(&mut self) -> Result<Clock, StepError> {
        self.with(|s| {
            Ok(Clock {
                t: s.time(),
                index: s.index(),
                last_index: s.last_index(),
                done: s.is_done(),
            })
        })
    }
    fn state(&mut self) -> Result<Vec<f64>, StepError> {
        self.with(|s| Ok(P::to_flat(s.state())))
    }
    fn input(&mut self) -> Result<Vec<f64>, StepError> {
        self.with(|s| Ok(s.input().as_slice().to_vec()))
    }
    fn reference(&mut self) -> Result<[Vec<f64>; 4], StepError> {
        self.with(|s| {
            let r = s.reference();
            Ok([r.q, r.dq, r.ddq, r.dddq].map(|v| v.as_slice().to_vec()))
        })
    }
    fn sample(&mut self) -> Result<Vec<f64>, StepError> {
        self.with(|s| Ok(s.sample().as_slice().to_vec()))
    }
    fn step(&mut self, u: Option<&[f64]>, residual: bool, samples: u64) -> Result<bool, StepError> {
        let u = match u {
            Some(u) if u.len() != N || !u.iter().all(|x| x.is_finite()) => {
                return Err(StepError::Command(format!(
                    "u: expected {N} finite commands ({}), got {u:?}",
                    P::KIND.input_unit()
                )))
            }
            Some(u) => Some(SVector::<f64, N>::from_column_slice(u)),
            None => None,
        };
        let limit = self.parts.command_limit;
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
    fn advance_to(&mut self, t: f64) -> Result<(), StepError> {
        self.with(|s| {
            s.advance_to(t)?;
            if s.index() == s.last_index() {
                s.sample();
            }
            Ok(())
        })
    }
    fn finish(&mut self) -> Result<RunOutput, StepError> {
        self.with(|s| {
            s.sample();
            Ok(())
        })?;
        let run = self.run.take().ok_or(StepError::Finished)?;
        let l = self.parts.closed_loop(Method::Rk4);
        let mut hooks = NoHooks;
        Ok(Simulator::resume(&l, &self.parts.controller, &mut hooks, run).finish())
    }
}

/// The stepper of a law on `scenario`, with the initial joint angles `q0`
/// (rad; the rest of the initial state is the scenario's, the pressures its
/// static balance at its own q(0)) and the run's length `duration_s`
/// instead of the scenario's, from the function `parts` that makes the
/// law's [`Parts`] from a validated [`Setup`].
///
/// # Errors
/// A [`ScenarioError`]: the scenario's, or at field `q0` (not N finite
/// angles) or `sim.duration_s` (not a positive time, or a recording over
/// the memory limit).
pub fn start<P, C, const N: usize>(
    scenario: &Scenario,
    q0: Option<&[f64]>,
    duration_s: Option<f64>,
    parts: impl FnOnce(&Setup<N>) -> Parts<P, C, N>,
) -> Result<Box<dyn Stepping>, ScenarioError>
where
    P: JointPlant<N> + Send + Sync + 'static,
    P::State: Send + Sync,
    C: Law<N> + Send + Sync + 'static,
    C::State: Send + Sync,
{
    let mut setup = scenario.build::<N>()?;
    if let Some(q0) = q0 {
        if q0.len() != N || !q0.iter().all(|x| x.is_finite()) {
            return Err(ScenarioError::argument(
                "q0",
                format!("expected {N} finite angles (rad), got {q0:?}"),
            ));
        }
        setup.x0.q = SVector::from_column_slice(q0);
    }
    if let Some(d) = duration_s {
        if !(d.is_finite() && d > 0.0) {
            return Err(ScenarioError::argument(
                "sim.duration_s",
                format!("expected a positive time (s), got {d}"),
            ));
        }
        // The recording is reserved up front: check its size as for a scenario.
        let mut s = scenario.clone();
        s.sim_mut().duration_s = d;
        s.validate()?;
        setup.sim.duration_s = d;
    }
    Ok(Box::new(Stepper::new(parts(&setup))))
}
