//! The sampled-data closed loop, generic over its parts, and the stepping
//! simulator that runs it.
//!
//! # Parts
//! A [`Loop`] joins a plant ([`JointPlant`]: the hydraulic arm, the rigid
//! arm on torques), a nominal model (for the true Δd of (28)), a reference
//! ([`Trajectory`]: r(t) with three derivatives), the envelope the metrics
//! measure against ([`Envelope`]) and the sampling; the controller is any
//! [`Law`] (a [`Controller`] that says whether it has a network), whose
//! law-specific signals (z1, z2, z3, ρ, Δ̂d, α̇2, …) the loop reads through
//! [`LawSignals`]. [`Simulator`] owns the run's state (plant, controller,
//! time, sample index, record, metrics) and takes one sample at a time;
//! [`simulate`] and [`simulate_with`] run it to the end.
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
//! is `update_with_acceleration` with the plant's true q̈(t_k) (for a
//! plant whose q̈ depends on its input, the left limit under the input
//! held up to t_k), an oracle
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
//! state and the controller's own command. [`Simulator::set_command`]
//! replaces the command of step 4 (before [`Hooks::actuate`]) for an
//! external controller. [`simulate`] is
//! `simulate_with` with [`NoHooks`], whose defaults leave the loop exactly
//! as above.

use crate::hydraulic_arm::{ArmState, HydraulicArm};
use crate::integrate::{AdaptiveError, AdaptiveStats, DormandPrince};
use crate::metrics::{JointMetrics, LimitSample, MetricsAccumulator, Sample};
use crate::plant::{JointPlant, Plant};
use crate::record::{Frame, Recording};
use crate::reference::Sinusoid;
use hydro_core::na::SVector;
use hydro_core::{
    ArmDynamics, BacksteppingController, Command, Controller, Diagnostics, Measurement,
    PdController, PdTelemetry, PrescribedPerformance, Reference, Telemetry,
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
    /// record_every + 1) rows ×
    /// [`values_per_row`](crate::record::values_per_row)`(n)` values × 8 bytes, at most 256 MiB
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

/// A desired trajectory: r(t) with its first three derivatives.
pub trait Trajectory<const N: usize> {
    /// The reference at time `t` (s).
    fn reference(&self, t: f64) -> Reference<f64, N>;
}

impl<const N: usize> Trajectory<N> for Sinusoid<N> {
    fn reference(&self, t: f64) -> Reference<f64, N> {
        Sinusoid::reference(self, t)
    }
}

/// The envelope the metrics measure the tracking error against:
/// lo(t) < e(t) < hi(t) per joint.
pub trait Envelope<const N: usize> {
    /// The bounds (lo, hi) at time `t` (rad).
    fn bounds(&self, t: f64) -> (SVector<f64, N>, SVector<f64, N>);
}

impl<const N: usize> Envelope<N> for PrescribedPerformance<f64, N> {
    /// −δ μ(t), δ̄ μ(t) (17).
    fn bounds(&self, t: f64) -> (SVector<f64, N>, SVector<f64, N>) {
        PrescribedPerformance::bounds(self, t)
    }
}

/// A control law the loop runs: a [`Controller`] whose telemetry the loop
/// can read ([`LawSignals`]) and that says whether it has an uncertainty
/// estimator, whose error the metrics report (`nn_rms_err`).
pub trait Law<const N: usize>: Controller<f64, N, Telemetry: LawSignals<N>> {
    /// Whether the law's Δ̂d estimates Δd (a network), so that its error
    /// is reported.
    fn has_network(&self) -> bool;
}

impl<A: ArmDynamics<f64, N>, const N: usize, const H: usize> Law<N>
    for BacksteppingController<f64, A, N, H>
{
    /// With the RBF compensator.
    fn has_network(&self) -> bool {
        self.network().is_some()
    }
}

impl<const N: usize> Law<N> for PdController<f64, N> {
    fn has_network(&self) -> bool {
        false
    }
}

/// The loop's view of a law's telemetry ([`Controller::Telemetry`]): the
/// signals the metrics and the record read beyond [`Telemetry`]'s
/// saturation and latch. Every method has a default for a law without
/// that signal: the identity error transform (ρ = 1), and zero for the
/// rest (as in a default [`Diagnostics`]).
pub trait LawSignals<const N: usize>: Telemetry<N> {
    /// ρ (21) (1/rad; 1 for the identity transform).
    fn rho(&self) -> SVector<f64, N> {
        SVector::repeat(1.0)
    }
    /// Transformed error z1 (20) (e for the identity transform; zero if
    /// the law does not report it).
    fn z1(&self) -> SVector<f64, N> {
        SVector::zeros()
    }
    /// Filtered error z2 (24).
    fn z2(&self) -> SVector<f64, N> {
        SVector::zeros()
    }
    /// Force error z3 (24).
    fn z3(&self) -> SVector<f64, N> {
        SVector::zeros()
    }
    /// The estimate Δ̂d (29) (N·m).
    fn delta_hat(&self) -> SVector<f64, N> {
        SVector::zeros()
    }
    /// The α̇2 the law used.
    fn alpha2_dot(&self) -> SVector<f64, N> {
        SVector::zeros()
    }
    /// The acceleration that α̇2 was computed with (rad/s²).
    fn ddq_hat(&self) -> SVector<f64, N> {
        SVector::zeros()
    }
    /// ∂α̇2/∂q̈ per joint (zero: α̇2 does not depend on q̈).
    fn alpha2_dot_slope(&self) -> SVector<f64, N> {
        SVector::zeros()
    }
}

/// PPF-RISE-NN's telemetry (and its baselines').
impl<const N: usize> LawSignals<N> for Diagnostics<f64, N> {
    fn rho(&self) -> SVector<f64, N> {
        self.rho
    }
    fn z1(&self) -> SVector<f64, N> {
        self.z1
    }
    fn z2(&self) -> SVector<f64, N> {
        self.z2
    }
    fn z3(&self) -> SVector<f64, N> {
        self.z3
    }
    fn delta_hat(&self) -> SVector<f64, N> {
        self.delta_hat
    }
    fn alpha2_dot(&self) -> SVector<f64, N> {
        self.alpha2_dot
    }
    fn ddq_hat(&self) -> SVector<f64, N> {
        self.ddq_hat
    }
    fn alpha2_dot_slope(&self) -> SVector<f64, N> {
        self.alpha2_dot_slope
    }
}

/// PD's telemetry: z1 = e (the identity transform), the rest by default.
impl<const N: usize> LawSignals<N> for PdTelemetry<f64, N> {
    fn z1(&self) -> SVector<f64, N> {
        self.e
    }
}

/// What the loop needs besides the controller.
pub struct Loop<'a, P: JointPlant<N>, B, R, E, const N: usize> {
    /// The true plant.
    pub plant: &'a P,
    /// The nominal model (for the true Δd of (28) against it).
    pub nominal: &'a B,
    /// The desired trajectory.
    pub trajectory: &'a R,
    /// The envelope the metrics measure against.
    pub envelope: &'a E,
    /// Initial state.
    pub x0: P::State,
    /// Sampling.
    pub sim: SimConfig,
    /// Integration method.
    pub method: Method,
    /// Hand the controller the plant's true q̈ at every sample
    /// ([`Controller::update_with_acceleration`]): the acceleration oracle,
    /// a diagnostic that no real loop can run (see the module docs).
    pub supply_acceleration: bool,
}

impl<P: JointPlant<N>, B, R, E, const N: usize> Clone for Loop<'_, P, B, R, E, N> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<P: JointPlant<N>, B, R, E, const N: usize> Copy for Loop<'_, P, B, R, E, N> {}

/// The loop of the hydraulic arm with arm dynamics `A`, nominal model
/// `B`, the sinusoidal trajectory and the PPF envelope: every shipped
/// scenario's.
pub type HydraulicLoop<'a, A, B, const N: usize> =
    Loop<'a, HydraulicArm<A, N>, B, Sinusoid<N>, PrescribedPerformance<f64, N>, N>;

/// Injection of sensor models, faults and disturbances into the closed loop,
/// and an observer of every sample (see the module docs). `S` is the
/// controller's state type, `X` the plant's. Every method has a no-op
/// default.
///
/// The hooks run inside the loop: implementations must not allocate if the
/// run is to stay allocation-free.
pub trait Hooks<S, const N: usize, X = ArmState<N>, D = Diagnostics<f64, N>> {
    /// What the controller measures at sample `k` (time `t`), given the
    /// plant's output in `y` (edit it in place). Default: unchanged.
    fn sense(&mut self, _k: u64, _t: f64, _y: &mut Measurement<f64, N>) {}

    /// What the plant's input does over [t_k, t_k+1), given the command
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
    fn observe(&mut self, _k: u64, _t: f64, _x: &X, _cmd: &Command<f64, N, D>, _state: &S) {}
}

/// No injection: [`simulate`]'s loop.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoHooks;

impl<S, X, D, const N: usize> Hooks<S, N, X, D> for NoHooks {}

/// The plant with the hooks' external torque added to (1).
struct Pushed<'a, P, H, S, D, const N: usize> {
    plant: &'a P,
    hooks: &'a H,
    state: PhantomData<fn() -> (S, D)>,
}

impl<P: JointPlant<N>, H: Hooks<S, N, P::State, D>, S, D, const N: usize>
    Pushed<'_, P, H, S, D, N>
{
    /// M⁻¹ τ_ext at (t, x), if the hooks push at t.
    fn pushed(&self, t: f64, x: &P::State) -> Option<SVector<f64, N>> {
        if self.hooks.has_torque() {
            let tau = self.hooks.torque(t);
            if tau.iter().any(|&v| v != 0.0) {
                // q̈ += M⁻¹ τ_ext: (1) is linear in the torque.
                return Some(match self.plant.mass_matrix(&P::q(x)).cholesky() {
                    Some(ch) => ch.solve(&tau),
                    None => SVector::repeat(f64::NAN),
                });
            }
        }
        None
    }

    /// The plant's true q̈ at (t, x) under `u`, external torque included.
    fn acceleration(&self, t: f64, x: &P::State, u: &SVector<f64, N>) -> SVector<f64, N> {
        let mut ddq = self.plant.acceleration(t, x, u);
        if let Some(a) = self.pushed(t, x) {
            ddq += a;
        }
        ddq
    }
}

impl<P: JointPlant<N>, H: Hooks<S, N, P::State, D>, S, D, const N: usize> Plant
    for Pushed<'_, P, H, S, D, N>
{
    type State = P::State;
    type Input = SVector<f64, N>;
    type Output = Measurement<f64, N>;

    fn derivative(&self, t: f64, x: &P::State, u: &SVector<f64, N>) -> P::State {
        let mut dx = self.plant.derivative(t, x, u);
        if let Some(a) = self.pushed(t, x) {
            P::add_acceleration(&mut dx, &a);
        }
        dx
    }

    /// The plant's own step (its stage sharing, [`Plant::rk4_step`]) while
    /// the hooks cannot push; the stages of [`derivative`](Self::derivative)
    /// otherwise.
    fn rk4_step(&self, t: f64, x: &P::State, u: &SVector<f64, N>, h: f64) -> P::State {
        if !self.hooks.has_torque() {
            return self.plant.rk4_step(t, x, u, h);
        }
        crate::integrate::rk4(t, x, h, |_, t, x| self.derivative(t, x, u))
    }

    /// The plant's own sub-steps ([`Plant::rk4_steps`]) while the hooks
    /// cannot push; `n` calls of [`rk4_step`](Self::rk4_step) otherwise.
    fn rk4_steps(&self, t: f64, x: &P::State, u: &SVector<f64, N>, h: f64, n: u32) -> P::State {
        if !self.hooks.has_torque() {
            return self.plant.rk4_steps(t, x, u, h, n);
        }
        let mut x = *x;
        for j in 0..n {
            x = self.rk4_step(t + f64::from(j) * h, &x, u, h);
        }
        x
    }

    fn output(&self, t: f64, x: &P::State) -> Measurement<f64, N> {
        self.plant.output(t, x)
    }
}

/// A closed-loop run in progress: the plant's and the controller's state,
/// the sample index k and time t_k, the record and the metrics so far.
///
/// [`step`](Self::step) takes sample k and integrates to t_{k+1}; it is
/// [`sample`](Self::sample) (steps 1–3 of the module docs) followed by
/// [`integrate`](Self::integrate) (step 4), between which
/// [`set_command`](Self::set_command) may replace the held command.
/// [`finish`](Self::finish) returns the run. [`run`](Self::run) is the
/// batch loop of [`simulate_with`]. Nothing here allocates after
/// [`new`](Self::new).
pub struct Simulator<'a, 'h, P, B, R, E, C, H, const N: usize>
where
    P: JointPlant<N>,
    C: Controller<f64, N>,
{
    l: Loop<'a, P, B, R, E, N>,
    controller: &'a C,
    hooks: &'h mut H,
    state: C::State,
    x: P::State,
    k: u64,
    k_end: u64,
    every: u64,
    substeps: u32,
    rec: Recording,
    metrics: MetricsAccumulator,
    dp: DormandPrince<P::State>,
    adaptive: AdaptiveStats,
    h_adapt: f64,
    latch: Option<LatchInfo>,
    samples: [Sample; N],
    /// The command of the sample taken at k, if taken (held over [t_k, t_k+1)).
    held: Option<SVector<f64, N>>,
    /// The plant's input over the last interval (zero before the first).
    u_prev: SVector<f64, N>,
    has_network: bool,
    failed: Option<SimError>,
}

/// A [`Simulator`] without its borrowed parts (loop, controller, hooks):
/// its whole run state, owned. [`Simulator::suspend`] makes one and
/// [`Simulator::resume`] continues from it with the same parts, so a caller
/// that cannot hold the borrows across calls (the Python bindings' stepper)
/// steps the one loop without a copy of it. `X` is the plant state type,
/// `S` the controller's.
pub struct Suspended<X, S, const N: usize> {
    state: S,
    x: X,
    k: u64,
    k_end: u64,
    every: u64,
    substeps: u32,
    rec: Recording,
    metrics: MetricsAccumulator,
    dp: DormandPrince<X>,
    adaptive: AdaptiveStats,
    h_adapt: f64,
    latch: Option<LatchInfo>,
    samples: [Sample; N],
    held: Option<SVector<f64, N>>,
    u_prev: SVector<f64, N>,
    has_network: bool,
    failed: Option<SimError>,
}

impl<X, S, const N: usize> Suspended<X, S, N> {
    /// The sample index k it stopped at.
    pub fn index(&self) -> u64 {
        self.k
    }
}

impl<'a, 'h, P, B, R, E, C, H, const N: usize> Simulator<'a, 'h, P, B, R, E, C, H, N>
where
    P: JointPlant<N>,
    B: ArmDynamics<f64, N>,
    R: Trajectory<N>,
    E: Envelope<N>,
    C: Law<N>,
    H: Hooks<C::State, N, P::State, C::Telemetry>,
{
    /// A run of `l` with `controller` and `hooks` at k = 0, t = 0, the
    /// controller in its initial state, the record reserved for the run.
    pub fn new(l: &Loop<'a, P, B, R, E, N>, controller: &'a C, hooks: &'h mut H) -> Self {
        let sim = l.sim;
        let k_end = sim.intervals();
        let every = u64::from(sim.record_every.max(1));
        let ts = sim.ts_s;
        Self {
            l: *l,
            controller,
            hooks,
            state: controller.init_state(),
            x: l.x0,
            k: 0,
            k_end,
            every,
            substeps: sim.substeps.max(1),
            rec: Recording::with_capacity(N, (k_end / every + 1) as usize),
            metrics: MetricsAccumulator::new(N, sim.duration_s, sim.ts_s),
            dp: DormandPrince {
                atol: P::abs_tolerance(),
                rtol: match l.method {
                    Method::DormandPrince { rtol } => rtol,
                    Method::Rk4 => 0.0,
                },
                h_min: ts * 1e-9,
                h_max: ts,
            },
            adaptive: AdaptiveStats::default(),
            h_adapt: ts,
            latch: None,
            samples: [Sample {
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
            }; N],
            held: None,
            u_prev: SVector::zeros(),
            has_network: controller.has_network(),
            failed: None,
        }
    }

    /// This run's state without its parts (see [`Suspended`]).
    pub fn suspend(self) -> Suspended<P::State, C::State, N> {
        Suspended {
            state: self.state,
            x: self.x,
            k: self.k,
            k_end: self.k_end,
            every: self.every,
            substeps: self.substeps,
            rec: self.rec,
            metrics: self.metrics,
            dp: self.dp,
            adaptive: self.adaptive,
            h_adapt: self.h_adapt,
            latch: self.latch,
            samples: self.samples,
            held: self.held,
            u_prev: self.u_prev,
            has_network: self.has_network,
            failed: self.failed,
        }
    }

    /// Continues the suspended run `s` with its loop `l`, `controller` and
    /// `hooks` (those it was suspended from: other parts continue the state
    /// under another model).
    pub fn resume(
        l: &Loop<'a, P, B, R, E, N>,
        controller: &'a C,
        hooks: &'h mut H,
        s: Suspended<P::State, C::State, N>,
    ) -> Self {
        Self {
            l: *l,
            controller,
            hooks,
            state: s.state,
            x: s.x,
            k: s.k,
            k_end: s.k_end,
            every: s.every,
            substeps: s.substeps,
            rec: s.rec,
            metrics: s.metrics,
            dp: s.dp,
            adaptive: s.adaptive,
            h_adapt: s.h_adapt,
            latch: s.latch,
            samples: s.samples,
            held: s.held,
            u_prev: s.u_prev,
            has_network: s.has_network,
            failed: s.failed,
        }
    }

    /// The current sample index k.
    pub fn index(&self) -> u64 {
        self.k
    }

    /// The last sample index K.
    pub fn last_index(&self) -> u64 {
        self.k_end
    }

    /// The current time t_k = k T_s (s).
    pub fn time(&self) -> f64 {
        self.k as f64 * self.l.sim.ts_s
    }

    /// The true plant state at t_k.
    pub fn state(&self) -> &P::State {
        &self.x
    }

    /// The controller's state (after sample k, if taken).
    pub fn controller_state(&self) -> &C::State {
        &self.state
    }

    /// The plant's input over the last interval [t_k−1, t_k) (after
    /// [`Hooks::actuate`]; zero before the first).
    pub fn input(&self) -> SVector<f64, N> {
        self.u_prev
    }

    /// What the sensors see at t_k (before [`Hooks::sense`]).
    pub fn output(&self) -> Measurement<f64, N> {
        self.l.plant.output(self.time(), &self.x)
    }

    /// The reference at t_k.
    pub fn reference(&self) -> Reference<f64, N> {
        self.l.trajectory.reference(self.time())
    }

    /// Whether the last sample (k = K) was taken or the run failed.
    pub fn is_done(&self) -> bool {
        self.failed.is_some() || (self.k == self.k_end && self.held.is_some())
    }

    /// Steps 1–3 at sample k: measure, run the controller, feed the metrics
    /// and the record. Returns the controller's command u_k; a second call
    /// at the same k returns the held command without sampling again.
    pub fn sample(&mut self) -> SVector<f64, N> {
        if let Some(u) = self.held {
            return u;
        }
        let l = &self.l;
        let k = self.k;
        let ts = l.sim.ts_s;
        let t = k as f64 * ts;
        let x = self.x;
        let mut y = l.plant.output(t, &x);
        self.hooks.sense(k, t, &mut y);
        let r = l.trajectory.reference(t);
        // The true q̈ now: for the oracle, and for the α̇2 error metric.
        let ddq = Pushed {
            plant: l.plant,
            hooks: &*self.hooks,
            state: PhantomData,
        }
        .acceleration(t, &x, &self.u_prev);
        let cmd = if l.supply_acceleration {
            self.controller
                .update_with_acceleration(&mut self.state, &y, &r, t, ts, &ddq)
        } else {
            self.controller.update(&mut self.state, &y, &r, t, ts)
        };
        self.hooks.observe(k, t, &x, &cmd, &self.state);
        let d = &cmd.telemetry;
        if self.latch.is_none() {
            if let Some(r) = d.latched() {
                self.latch = Some(LatchInfo {
                    step: k,
                    reason: r.name().to_string(),
                    joint: r.joint() + 1,
                });
            }
        }
        let delta = l.plant.lumped_uncertainty(l.nominal, &r, t);
        let (lo, hi) = l.envelope.bounds(t);
        let q = P::q(&x);
        let (p1, p2) = P::pressures(&x);
        let e = q - r.q;
        let lim = l.plant.limits(&x);
        let (z1, z3, rho, delta_hat) = (d.z1(), d.z3(), d.rho(), d.delta_hat());
        let alpha2_dot = d.alpha2_dot();
        // α̇2 is affine in q̈: its error is the slope times the estimate's.
        let alpha2_dot_err = d.alpha2_dot_slope().component_mul(&(d.ddq_hat() - ddq));
        for (i, s) in self.samples.iter_mut().enumerate() {
            *s = Sample {
                alpha2_dot: alpha2_dot[i] - alpha2_dot_err[i],
                alpha2_dot_err: alpha2_dot_err[i],
                z3: z3[i],
                q: q[i],
                t,
                e: e[i],
                env: (lo[i], hi[i]),
                u: cmd.u[i],
                saturated: d.saturated(i),
                delta_hat: delta_hat[i],
                delta: delta[i],
                p: (p1[i], p2[i]),
                rho: rho[i],
                z1: z1[i],
                limits: LimitSample {
                    cavitating: lim.cavitating[i],
                    relieving: lim.relieving[i],
                    on_stop: lim.on_stop[i],
                    outside_range: lim.outside_range[i],
                    penetration: lim.penetration[i],
                },
            };
        }
        self.metrics.push(&self.samples);
        if k % self.every == 0 {
            self.rec.push(&Frame {
                t,
                q,
                dq: P::dq(&x),
                p: (p1, p2),
                r: &r,
                e,
                env: (lo, hi),
                u: cmd.u,
                delta,
                telemetry: d,
            });
        }
        self.held = Some(cmd.u);
        cmd.u
    }

    /// Replaces the command held over [t_k, t_k+1) (taking sample k first
    /// if it was not): the plant receives `u` (through
    /// [`Hooks::actuate`]) instead of the controller's u_k, which the
    /// metrics and the record keep.
    pub fn set_command(&mut self, u: SVector<f64, N>) {
        self.sample();
        self.held = Some(u);
    }

    /// Step 4: integrates the plant over [t_k, t_k+1) with the held command
    /// (taking sample k first if it was not), then k ← k + 1. At k = K it
    /// does nothing.
    ///
    /// # Errors
    /// [`SimError::NonFiniteState`] or [`SimError::StepTooSmall`]; the run
    /// stays failed (every later call returns the same error).
    pub fn integrate(&mut self) -> Result<(), SimError> {
        if let Some(e) = &self.failed {
            return Err(e.clone());
        }
        let u = self.sample();
        let k = self.k;
        if k == self.k_end {
            return Ok(());
        }
        let ts = self.l.sim.ts_s;
        let t = k as f64 * ts;
        let mut u_plant = u;
        self.hooks.actuate(k, t, &mut u_plant);
        let plant = Pushed {
            plant: self.l.plant,
            hooks: &*self.hooks,
            state: PhantomData,
        };
        match self.l.method {
            Method::Rk4 => {
                let substeps = self.substeps;
                let h = ts / f64::from(substeps);
                self.x = plant.rk4_steps(t, &self.x, &u_plant, h, substeps);
            }
            Method::DormandPrince { .. } => {
                match self.dp.integrate(
                    &plant,
                    (t, t + ts),
                    &self.x,
                    &u_plant,
                    self.h_adapt,
                    &mut self.adaptive,
                ) {
                    Ok((xn, hn)) => {
                        self.x = xn;
                        self.h_adapt = hn;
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
                        self.failed = Some(error.clone());
                        return Err(error);
                    }
                }
            }
        }
        self.u_prev = u_plant;
        self.held = None;
        self.k = k + 1;
        if !crate::plant::OdeState::is_finite(&self.x) {
            let error = SimError::NonFiniteState {
                t: t + ts,
                step: k + 1,
            };
            self.failed = Some(error.clone());
            return Err(error);
        }
        Ok(())
    }

    /// One sample and one interval: [`sample`](Self::sample) then
    /// [`integrate`](Self::integrate). Returns `false` once the last
    /// sample was taken.
    ///
    /// # Errors
    /// As [`integrate`](Self::integrate).
    pub fn step(&mut self) -> Result<bool, SimError> {
        self.integrate()?;
        Ok(!self.is_done())
    }

    /// Steps until t_k ≥ `t` − T_s/2 (or the end): the sample at `t` is
    /// the next one taken.
    ///
    /// # Errors
    /// As [`integrate`](Self::integrate).
    pub fn advance_to(&mut self, t: f64) -> Result<(), SimError> {
        let half = 0.5 * self.l.sim.ts_s;
        while self.k < self.k_end && self.time() < t - half {
            self.integrate()?;
        }
        Ok(())
    }

    /// The run so far: the record and metrics of the samples taken.
    pub fn finish(self) -> RunOutput {
        RunOutput {
            recording: self.rec,
            metrics: self.metrics.finish(self.has_network),
            latch: self.latch,
            final_state: P::to_flat(&self.x),
            adaptive: self.adaptive,
        }
    }

    /// The run so far as a failure with `error`.
    pub fn fail(self, error: SimError) -> Box<SimFailure> {
        Box::new(SimFailure {
            error,
            partial: self.finish(),
        })
    }

    /// Runs to the end (see the module docs). `progress` is called with the
    /// fraction done (see [`Progress`]) and can stop the run.
    ///
    /// # Errors
    /// [`SimFailure`] with the partial run if the plant state becomes
    /// non-finite, or if `progress` stopped the run.
    pub fn run(mut self, mut progress: Progress<'_>) -> Result<RunOutput, Box<SimFailure>> {
        let k_end = self.k_end;
        let progress_every = (k_end / 100)
            .min(PROGRESS_PLANT_STEPS / u64::from(self.substeps))
            .max(1);
        loop {
            let k = self.k;
            self.sample();
            let stop = k % progress_every == 0
                && progress
                    .as_mut()
                    .is_some_and(|p| p(k as f64 / k_end.max(1) as f64).is_break());
            if k == k_end {
                break;
            }
            if stop {
                let t = k as f64 * self.l.sim.ts_s;
                return Err(self.fail(SimError::Interrupted { t, step: k }));
            }
            if let Err(e) = self.integrate() {
                return Err(self.fail(e));
            }
        }
        Ok(self.finish())
    }
}

/// Runs the closed loop (see the module docs). `progress` is called with
/// the fraction done (see [`Progress`]) and can stop the run.
///
/// # Errors
/// [`SimFailure`] with the partial run if the plant state becomes
/// non-finite, or if `progress` stopped the run.
pub fn simulate<P, B, R, E, C, const N: usize>(
    l: &Loop<'_, P, B, R, E, N>,
    controller: &C,
    progress: Progress<'_>,
) -> Result<RunOutput, Box<SimFailure>>
where
    P: JointPlant<N>,
    B: ArmDynamics<f64, N>,
    R: Trajectory<N>,
    E: Envelope<N>,
    C: Law<N>,
{
    simulate_with(l, controller, &mut NoHooks, progress)
}

/// [`simulate`] with sensor, actuator and disturbance injection and an
/// observer (see [`Hooks`] and the module docs).
///
/// # Errors
/// [`SimFailure`] with the partial run if the plant state becomes non-finite.
pub fn simulate_with<P, B, R, E, C, H, const N: usize>(
    l: &Loop<'_, P, B, R, E, N>,
    controller: &C,
    hooks: &mut H,
    progress: Progress<'_>,
) -> Result<RunOutput, Box<SimFailure>>
where
    P: JointPlant<N>,
    B: ArmDynamics<f64, N>,
    R: Trajectory<N>,
    E: Envelope<N>,
    C: Law<N>,
    H: Hooks<C::State, N, P::State, C::Telemetry>,
{
    Simulator::new(l, controller, hooks).run(progress)
}
