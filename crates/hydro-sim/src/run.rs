//! The sampled-data closed loop.
//!
//! # Sampling semantics
//! Samples are taken at t_k = k T_s, k = 0, 1, …, K with K = round(T / T_s).
//! At each sample:
//! 1. y_k = h(x(t_k)) (no feedthrough) and the reference r(t_k) with its
//!    first three derivatives;
//! 2. u_k = controller.update(state, y_k, r_k, t_k, T_s) — the controller
//!    computes u_k, then advances its own states over T_s;
//! 3. metrics take sample k (every sample), including the physical limits
//!    the plant state is at ([`crate::physics::Physics::limits`]); the
//!    record takes it when k is a multiple of `record_every`;
//! 4. for k < K the plant is integrated over [t_k, t_{k+1}) with u_k held
//!    (zero-order hold): `substeps` fixed RK4 steps, or adaptively with
//!    Dormand–Prince 5(4) for reference solutions.
//!
//! The acceleration inside the controller's α̇2 is the controller's own
//! estimate, unless the loop's `supply_acceleration` is set: then step 2
//! is `update_with_acceleration` with the plant's true q̈(t_k), an oracle
//! that exists only in simulation (SPEC.md 2.6). In either case the true
//! q̈(t_k) gives the error of the α̇2 the controller used (its estimate
//! against the true acceleration, times `Diagnostics::alpha2_dot_slope`),
//! which the metrics accumulate.
//!
//! The run stops at the first non-finite state with an error carrying the
//! time and the sample index, and returns what was recorded until then.
//! Nothing allocates inside the loop: the record is reserved up front.
//!
//! # Fault and sensor injection
//! [`simulate_with`] runs the same loop with [`Hooks`]: between steps 1 and
//! 2 the measurement passes through [`Hooks::sense`] (noise, quantisation,
//! sensor faults); the command the plant receives in step 4 passes through
//! [`Hooks::actuate`] (a stuck valve); [`Hooks::torque`] adds an external
//! joint torque to the right-hand side of (1) inside the integrator (a
//! torque pulse); [`Hooks::observe`] sees every sample with the
//! controller's state. The metrics and the record keep the true plant
//! state and the controller's own command. [`simulate`] is
//! `simulate_with` with [`NoHooks`], whose defaults leave the loop exactly
//! as above.

use crate::hydraulic_arm::{ArmState, HydraulicArm};
use crate::integrate::{AdaptiveError, AdaptiveStats, DormandPrince, Integrator, Rk4};
use crate::metrics::{JointMetrics, LimitSample, MetricsAccumulator, Sample};
use crate::plant::Plant;
use crate::record::Recording;
use crate::reference::Sinusoid;
use hydro_core::na::SVector;
use hydro_core::{
    ArmDynamics, Command, Controller, Diagnostics, Measurement, PrescribedPerformance,
};
use std::marker::PhantomData;
use std::ops::ControlFlow;

/// Sampling and duration of a run; a scenario's `[sim]` table, whose keys
/// are these fields (the rules are checked by `Scenario::build`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimConfig {
    /// Controller sample period T_s (s): positive, at most the duration, and
    /// T_s · max(k1, k2, k3, kr2, κ) ≤ 1 ([`crate::limits::MAX_RATE_TS`]).
    pub ts_s: f64,
    /// Fixed RK4 sub-steps per sample: 1 to 10 000
    /// ([`crate::limits::MAX_SUBSTEPS`]); the run takes (duration / T_s) ×
    /// substeps plant steps, at most 1e10 ([`crate::limits::MAX_PLANT_STEPS`]).
    pub substeps: u32,
    /// Duration T (s).
    pub duration_s: f64,
    /// Record every k-th sample (at least 1; metrics use every sample). The
    /// recording is reserved before the run: (duration / T_s /
    /// record_every + 1) rows × (1 + n ×
    /// [`SIGNALS`](crate::record::SIGNALS)`.len()`) values × 8 bytes, at most 256 MiB
    /// ([`crate::limits::MAX_RECORDING_BYTES`]); the error says the smallest
    /// record_every that fits.
    pub record_every: u32,
}

impl SimConfig {
    /// Number of sample intervals K = round(T / T_s).
    pub fn intervals(&self) -> u64 {
        (self.duration_s / self.ts_s).round() as u64
    }
}

/// How the plant is integrated between samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Method {
    /// `substeps` classical RK4 steps per sample (the default).
    Rk4,
    /// Adaptive Dormand–Prince 5(4) with relative tolerance `rtol` (and
    /// absolute tolerances of 1e-12 rad, 1e-12 rad/s, 1e-3 Pa).
    DormandPrince {
        /// Relative tolerance.
        rtol: f64,
    },
}

/// Why a run stopped early.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// The plant state became non-finite: after sample `step`'s step
    /// (RK4, reported at the sample after it), or inside the adaptive
    /// integration from sample `step` (Dormand–Prince, which reports it
    /// once even its smallest step gives a non-finite state).
    #[error("the plant state became non-finite at t = {t} s (sample {step})")]
    NonFiniteState {
        /// Time (s).
        t: f64,
        /// Sample index k.
        step: u64,
    },
    /// The adaptive integrator's step collapsed below its minimum with a
    /// finite state (a non-finite one is [`SimError::NonFiniteState`]).
    #[error("the adaptive integrator's step collapsed at t = {t} s (sample {step})")]
    StepTooSmall {
        /// Time (s).
        t: f64,
        /// Sample index k.
        step: u64,
    },
    /// The progress callback asked the run to stop (Ctrl-C in the Python
    /// bindings); the partial run ends with sample `step`.
    #[error("interrupted at t = {t} s (sample {step})")]
    Interrupted {
        /// Time of the last sample taken (s).
        t: f64,
        /// Sample index k of the last sample taken.
        step: u64,
    },
}

impl SimError {
    /// The time (s) and sample index at which the run stopped.
    pub fn at(&self) -> (f64, u64) {
        match *self {
            SimError::NonFiniteState { t, step }
            | SimError::StepTooSmall { t, step }
            | SimError::Interrupted { t, step } => (t, step),
        }
    }
}

/// A run's progress callback: called with the fraction done, about 100
/// times during the run and at least every [`PROGRESS_PLANT_STEPS`] plant
/// steps; returning [`ControlFlow::Break`] stops the run after the current
/// sample with [`SimError::Interrupted`] and the partial run.
pub type Progress<'a> = Option<&'a mut dyn FnMut(f64) -> ControlFlow<()>>;

/// The most plant steps between two calls of a run's [`Progress`] callback
/// (about 0.1 s of wall time), so that an interruption is seen promptly.
pub const PROGRESS_PLANT_STEPS: u64 = 100_000;

/// When and why the controller's supervisor latched its safe stop.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct LatchInfo {
    /// The sample index of the latch.
    pub step: u64,
    /// The criterion (`hydro_core::LatchReason::name`: `error-limit`,
    /// `joint-range`, `stuck`, `outside`, `repeated-exits`, `outside-share`,
    /// `saturation`, `input-fault`).
    pub reason: String,
    /// The joint whose signal fired it (1-based, as in the simulator's
    /// reports; `hydro_core::LatchReason::joint` is 0-based).
    pub joint: usize,
}

impl LatchInfo {
    /// The latch's time (s) for sample period `ts_s`.
    pub fn t_s(&self, ts_s: f64) -> f64 {
        self.step as f64 * ts_s
    }
}

/// A finished run.
#[derive(Debug, Clone)]
pub struct RunOutput {
    /// Recorded signals (decimated).
    pub recording: Recording,
    /// Per-joint metrics on every sample.
    pub metrics: Vec<JointMetrics>,
    /// The supervisor's latch, if it latched.
    pub latch: Option<LatchInfo>,
    /// Final plant state flattened [q, q̇, P1, P2].
    pub final_state: Vec<f64>,
    /// Adaptive integrator counters (zero for RK4).
    pub adaptive: AdaptiveStats,
}

/// A run that stopped early: the error and what was recorded until then.
#[derive(Debug, Clone)]
pub struct SimFailure {
    /// What went wrong.
    pub error: SimError,
    /// The run up to the failure.
    pub partial: RunOutput,
}

impl std::fmt::Display for SimFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.error.fmt(f)
    }
}

impl std::error::Error for SimFailure {}

/// What the loop needs besides the controller.
pub struct Loop<'a, A, B, const N: usize> {
    /// The true plant.
    pub plant: &'a HydraulicArm<A, N>,
    /// The nominal model (for the true Δd of (28) against it).
    pub nominal: &'a B,
    /// The desired trajectory.
    pub trajectory: &'a Sinusoid<N>,
    /// The envelope the metrics measure against.
    pub envelope: &'a PrescribedPerformance<f64, N>,
    /// Initial state.
    pub x0: ArmState<N>,
    /// Sampling.
    pub sim: SimConfig,
    /// Integration method.
    pub method: Method,
    /// Whether `nn_rms_err` is reported.
    pub has_network: bool,
    /// Hand the controller the plant's true q̈ at every sample
    /// ([`Controller::update_with_acceleration`]): the acceleration oracle,
    /// a diagnostic that no real loop can run (see the module docs).
    pub supply_acceleration: bool,
}

/// Injection of sensor models, faults and disturbances into the closed loop,
/// and an observer of every sample (see the module docs). `S` is the
/// controller's state type. Every method has a no-op default.
///
/// The hooks run inside the loop: implementations must not allocate if the
/// run is to stay allocation-free.
pub trait Hooks<S, const N: usize> {
    /// What the controller measures at sample `k` (time `t`), given the
    /// plant's output in `y` (edit it in place). Default: unchanged.
    fn sense(&mut self, _k: u64, _t: f64, _y: &mut Measurement<f64, N>) {}

    /// What the valves do over [t_k, t_k+1), given the controller's command
    /// in `u` (edit it in place). Default: unchanged.
    fn actuate(&mut self, _k: u64, _t: f64, _u: &mut SVector<f64, N>) {}

    /// Whether [`torque`](Self::torque) can be non-zero; when `false` the
    /// plant is exactly the unmodified one. Default: `false`.
    fn has_torque(&self) -> bool {
        false
    }

    /// An external torque on the joints at time `t` (N·m, positive drives
    /// q positive), added to the joint torque of (1) at every integrator
    /// stage. Default: zero.
    fn torque(&self, _t: f64) -> SVector<f64, N> {
        SVector::zeros()
    }

    /// Called at every sample after the controller ran (its state already
    /// advanced), with the true plant state `x` and the command.
    fn observe(
        &mut self,
        _k: u64,
        _t: f64,
        _x: &ArmState<N>,
        _cmd: &Command<f64, N, Diagnostics<f64, N>>,
        _state: &S,
    ) {
    }
}

/// No injection: [`simulate`]'s loop.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoHooks;

impl<S, const N: usize> Hooks<S, N> for NoHooks {}

/// The plant with the hooks' external torque added to (1).
struct Pushed<'a, A, H, S, const N: usize> {
    plant: &'a HydraulicArm<A, N>,
    hooks: &'a H,
    state: PhantomData<fn() -> S>,
}

impl<A: ArmDynamics<f64, N>, H: Hooks<S, N>, S, const N: usize> Plant for Pushed<'_, A, H, S, N> {
    type State = ArmState<N>;
    type Input = SVector<f64, N>;
    type Output = Measurement<f64, N>;

    fn derivative(&self, t: f64, x: &ArmState<N>, u: &SVector<f64, N>) -> ArmState<N> {
        let mut dx = self.plant.derivative(t, x, u);
        if self.hooks.has_torque() {
            let tau = self.hooks.torque(t);
            if tau.iter().any(|&v| v != 0.0) {
                // q̈ += M⁻¹ τ_ext: (1) is linear in the torque.
                dx.dq += match self.plant.arm.mass_matrix(&x.q).cholesky() {
                    Some(ch) => ch.solve(&tau),
                    None => SVector::repeat(f64::NAN),
                };
            }
        }
        dx
    }

    fn output(&self, t: f64, x: &ArmState<N>) -> Measurement<f64, N> {
        self.plant.output(t, x)
    }
}

impl<A: ArmDynamics<f64, N>, H: Hooks<S, N>, S, const N: usize> Pushed<'_, A, H, S, N> {
    /// The plant's true q̈ at (t, x), external torque included.
    fn acceleration(&self, t: f64, x: &ArmState<N>) -> SVector<f64, N> {
        let mut ddq = self.plant.acceleration(t, x);
        if self.hooks.has_torque() {
            let tau = self.hooks.torque(t);
            if tau.iter().any(|&v| v != 0.0) {
                ddq += match self.plant.arm.mass_matrix(&x.q).cholesky() {
                    Some(ch) => ch.solve(&tau),
                    None => SVector::repeat(f64::NAN),
                };
            }
        }
        ddq
    }
}

/// Runs the closed loop (see the module docs). `progress` is called with
/// the fraction done (see [`Progress`]) and can stop the run.
///
/// # Errors
/// [`SimFailure`] with the partial run if the plant state becomes
/// non-finite, or if `progress` stopped the run.
pub fn simulate<A, B, C, const N: usize>(
    l: &Loop<'_, A, B, N>,
    controller: &C,
    progress: Progress<'_>,
) -> Result<RunOutput, Box<SimFailure>>
where
    A: ArmDynamics<f64, N>,
    B: ArmDynamics<f64, N>,
    C: Controller<f64, N, Telemetry = Diagnostics<f64, N>>,
{
    simulate_with(l, controller, &mut NoHooks, progress)
}

/// [`simulate`] with sensor, actuator and disturbance injection and an
/// observer (see [`Hooks`] and the module docs).
///
/// # Errors
/// [`SimFailure`] with the partial run if the plant state becomes non-finite.
pub fn simulate_with<A, B, C, H, const N: usize>(
    l: &Loop<'_, A, B, N>,
    controller: &C,
    hooks: &mut H,
    mut progress: Progress<'_>,
) -> Result<RunOutput, Box<SimFailure>>
where
    A: ArmDynamics<f64, N>,
    B: ArmDynamics<f64, N>,
    C: Controller<f64, N, Telemetry = Diagnostics<f64, N>>,
    H: Hooks<C::State, N>,
{
    let sim = l.sim;
    let k_end = sim.intervals();
    let every = u64::from(sim.record_every.max(1));
    let mut rec = Recording::with_capacity(N, (k_end / every + 1) as usize);
    let mut metrics = MetricsAccumulator::new(N, sim.duration_s, sim.ts_s);
    let mut state = controller.init_state();
    let mut x = l.x0;
    let ts = sim.ts_s;
    let substeps = sim.substeps.max(1);
    let h = ts / f64::from(substeps);
    let dp = DormandPrince {
        atol: ArmState {
            q: SVector::repeat(1e-12),
            dq: SVector::repeat(1e-12),
            p1: SVector::repeat(1e-3),
            p2: SVector::repeat(1e-3),
        },
        rtol: match l.method {
            Method::DormandPrince { rtol } => rtol,
            Method::Rk4 => 0.0,
        },
        h_min: ts * 1e-9,
        h_max: ts,
    };
    let mut adaptive = AdaptiveStats::default();
    let mut h_adapt = ts;
    let progress_every = (k_end / 100)
        .min(PROGRESS_PLANT_STEPS / u64::from(substeps))
        .max(1);
    let mut latch: Option<LatchInfo> = None;
    let mut samples = [Sample {
        t: 0.0,
        e: 0.0,
        env: (0.0, 0.0),
        u: 0.0,
        saturated: false,
        delta_hat: 0.0,
        delta: 0.0,
        p: (0.0, 0.0),
        rho: 0.0,
        z1: 0.0,
        alpha2_dot: 0.0,
        alpha2_dot_err: 0.0,
        z3: 0.0,
        q: 0.0,
        limits: LimitSample::default(),
    }; N];

    for k in 0..=k_end {
        let t = k as f64 * ts;
        let mut y = l.plant.output(t, &x);
        hooks.sense(k, t, &mut y);
        let r = l.trajectory.reference(t);
        // The true q̈ now: for the oracle, and for the α̇2 error metric.
        let ddq = Pushed {
            plant: l.plant,
            hooks: &*hooks,
            state: PhantomData,
        }
        .acceleration(t, &x);
        let cmd = if l.supply_acceleration {
            controller.update_with_acceleration(&mut state, &y, &r, t, ts, &ddq)
        } else {
            controller.update(&mut state, &y, &r, t, ts)
        };
        hooks.observe(k, t, &x, &cmd, &state);
        let d = &cmd.telemetry;
        if latch.is_none() {
            if let Some(r) = d.flags.latched {
                latch = Some(LatchInfo {
                    step: k,
                    reason: r.name().to_string(),
                    joint: r.joint() + 1,
                });
            }
        }
        let delta = l.plant.lumped_uncertainty(l.nominal, &r, t);
        let (lo, hi) = l.envelope.bounds(t);
        let e = x.q - r.q;
        let lim = l
            .plant
            .physics
            .limits(&l.plant.hydraulics, &x.q, &x.p1, &x.p2);
        // α̇2 is affine in q̈: its error is the slope times the estimate's.
        let alpha2_dot_err = d.alpha2_dot_slope.component_mul(&(d.ddq_hat - ddq));
        for (i, s) in samples.iter_mut().enumerate() {
            *s = Sample {
                alpha2_dot: d.alpha2_dot[i] - alpha2_dot_err[i],
                alpha2_dot_err: alpha2_dot_err[i],
                z3: d.z3[i],
                q: x.q[i],
                t,
                e: e[i],
                env: (lo[i], hi[i]),
                u: cmd.u[i],
                saturated: d.flags.saturated(i),
                delta_hat: d.delta_hat[i],
                delta: delta[i],
                p: (x.p1[i], x.p2[i]),
                rho: d.rho[i],
                z1: d.z1[i],
                limits: LimitSample {
                    cavitating: lim.cavitating[i],
                    relieving: lim.relieving[i],
                    on_stop: lim.on_stop[i],
                    outside_range: lim.outside_range[i],
                    penetration: lim.penetration[i],
                },
            };
        }
        metrics.push(&samples);
        if k % every == 0 {
            rec.t.push(t);
            rec.q.extend_from_slice(x.q.as_slice());
            rec.dq.extend_from_slice(x.dq.as_slice());
            rec.qd.extend_from_slice(r.q.as_slice());
            rec.dqd.extend_from_slice(r.dq.as_slice());
            rec.ddqd.extend_from_slice(r.ddq.as_slice());
            rec.e.extend_from_slice(e.as_slice());
            rec.env_lo.extend_from_slice(lo.as_slice());
            rec.env_hi.extend_from_slice(hi.as_slice());
            rec.u.extend_from_slice(cmd.u.as_slice());
            rec.p1.extend_from_slice(x.p1.as_slice());
            rec.p2.extend_from_slice(x.p2.as_slice());
            rec.delta_hat.extend_from_slice(d.delta_hat.as_slice());
            rec.delta.extend_from_slice(delta.as_slice());
            rec.rho.extend_from_slice(d.rho.as_slice());
            rec.z1.extend_from_slice(d.z1.as_slice());
            rec.z2.extend_from_slice(d.z2.as_slice());
            rec.z3.extend_from_slice(d.z3.as_slice());
        }
        let stop = k % progress_every == 0
            && progress
                .as_mut()
                .is_some_and(|p| p(k as f64 / k_end.max(1) as f64).is_break());
        if k == k_end {
            break;
        }
        let fail = |error,
                    x: &ArmState<N>,
                    rec: Recording,
                    metrics: &MetricsAccumulator,
                    adaptive: AdaptiveStats,
                    latch: Option<LatchInfo>| {
            Box::new(SimFailure {
                error,
                partial: RunOutput {
                    recording: rec,
                    metrics: metrics.finish(l.has_network),
                    latch,
                    final_state: x.to_flat(),
                    adaptive,
                },
            })
        };
        if stop {
            return Err(fail(
                SimError::Interrupted { t, step: k },
                &x,
                rec,
                &metrics,
                adaptive,
                latch,
            ));
        }
        let mut u_plant = cmd.u;
        hooks.actuate(k, t, &mut u_plant);
        let plant = Pushed {
            plant: l.plant,
            hooks: &*hooks,
            state: PhantomData,
        };
        match l.method {
            Method::Rk4 => {
                for j in 0..substeps {
                    x = Rk4.step(&plant, t + f64::from(j) * h, &x, &u_plant, h);
                }
            }
            Method::DormandPrince { .. } => {
                match dp.integrate(&plant, (t, t + ts), &x, &u_plant, h_adapt, &mut adaptive) {
                    Ok((xn, hn)) => {
                        x = xn;
                        h_adapt = hn;
                    }
                    Err(e) => {
                        // The integrator stops either way at sample k's
                        // last good state; the cause decides the report.
                        let error = match e {
                            AdaptiveError::NonFinite { .. } => {
                                SimError::NonFiniteState { t, step: k }
                            }
                            AdaptiveError::StepTooSmall { .. } => {
                                SimError::StepTooSmall { t, step: k }
                            }
                        };
                        return Err(fail(error, &x, rec, &metrics, adaptive, latch));
                    }
                }
            }
        }
        if !crate::plant::OdeState::is_finite(&x) {
            return Err(fail(
                SimError::NonFiniteState {
                    t: t + ts,
                    step: k + 1,
                },
                &x,
                rec,
                &metrics,
                adaptive,
                latch,
            ));
        }
    }
    Ok(RunOutput {
        recording: rec,
        metrics: metrics.finish(l.has_network),
        latch,
        final_state: x.to_flat(),
        adaptive,
    })
}
