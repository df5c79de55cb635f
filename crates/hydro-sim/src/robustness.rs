//! Reliability studies (issue 6): timed fault injection, sensor noise, the
//! hour-long run and the Monte-Carlo robustness study, all through the
//! closed loop's [`Hooks`].
//!
//! - [`Faults`]: a schedule of sensor faults (a channel replaced by NaN,
//!   ±inf, a huge or subnormal value, or offset: a sensor step), a stuck
//!   valve and external torque pulses, each active on [start, end).
//! - [`SensorNoise`]: joint angles quantised to a step (an encoder of
//!   2^16 counts per revolution is 2π/65536 rad), Gaussian pressure noise,
//!   seeded; joint rates are passed through exactly (an ideal rate sensor:
//!   differentiating the quantised angle is a separate design choice).
//! - [`long_run`]: PPF-RISE-NN on a scenario for hours of simulated time,
//!   with per-window statistics: envelope use, samples outside, exits from
//!   the envelope, RISE integral means (their drift), weights against their
//!   bounds, safe commands, and the supervisor's latch.
//! - [`monte_carlo`]: runs with the true plant's masses, payload, βe and
//!   valve gains perturbed uniformly by ±`mismatch` against the unchanged
//!   nominal controller, with sensor noise, at a chosen sample period,
//!   in parallel; a summary of the share that keeps the envelope and the
//!   worst errors.
//!
//! Every hook here is allocation-free inside the loop.

use crate::hydraulic_arm::{ArmState, HydraulicArm};
use crate::metrics::JointMetrics;
use crate::record::Recording;
use crate::reference::Sinusoid;
use crate::run::{simulate_with, Hooks, Loop, Method, SimConfig};
use crate::scenario::{Scenario, ScenarioError, Setup, NODES};
use hydro_core::na::SVector;
use hydro_core::{
    Command, ControllerState, Diagnostics, JointFlags, Measurement, PlanarArm,
    PrescribedPerformance, Variant,
};
use serde::Serialize;
use std::sync::atomic::{AtomicUsize, Ordering};

/// A measured signal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Channel {
    /// Joint angle q (rad).
    Q,
    /// Joint rate q̇ (rad/s).
    Dq,
    /// Chamber-1 pressure (Pa).
    P1,
    /// Chamber-2 pressure (Pa).
    P2,
}

/// One fault.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum Fault {
    /// The sensor reads `value` (NaN, ±inf, huge, subnormal, …).
    SensorValue {
        /// Which signal.
        channel: Channel,
        /// Which joint (0-based).
        joint: usize,
        /// What it reads.
        value: f64,
    },
    /// The sensor reads the true value plus `offset` (a sensor step or bias).
    SensorOffset {
        /// Which signal.
        channel: Channel,
        /// Which joint (0-based).
        joint: usize,
        /// Added to the true value.
        offset: f64,
    },
    /// The valve of `joint` is stuck at `u_v` whatever the command.
    ValveStuck {
        /// Which joint (0-based).
        joint: usize,
        /// The stuck command (V).
        u_v: f64,
    },
    /// An external torque on `joint` (N·m), e.g. a collision.
    TorquePulse {
        /// Which joint (0-based).
        joint: usize,
        /// The torque (N·m, positive drives q positive).
        torque_nm: f64,
    },
}

/// A fault active on [start_s, end_s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TimedFault {
    /// What.
    pub fault: Fault,
    /// From (s).
    pub start_s: f64,
    /// Until (s, exclusive).
    pub end_s: f64,
}

impl TimedFault {
    fn active(&self, t: f64) -> bool {
        t >= self.start_s && t < self.end_s
    }
}

/// A fault schedule as [`Hooks`]: applies every active fault.
#[derive(Debug, Clone, Default)]
pub struct Faults {
    /// The schedule.
    pub faults: Vec<TimedFault>,
}

fn channel<const N: usize>(y: &mut Measurement<f64, N>, c: Channel) -> &mut SVector<f64, N> {
    match c {
        Channel::Q => &mut y.q,
        Channel::Dq => &mut y.dq,
        Channel::P1 => &mut y.p1,
        Channel::P2 => &mut y.p2,
    }
}

impl Faults {
    /// Applies the active sensor faults to `y`.
    pub fn sense<const N: usize>(&self, t: f64, y: &mut Measurement<f64, N>) {
        for f in self.faults.iter().filter(|f| f.active(t)) {
            match f.fault {
                Fault::SensorValue {
                    channel: c,
                    joint,
                    value,
                } => {
                    if let Some(v) = channel(y, c).get_mut(joint) {
                        *v = value;
                    }
                }
                Fault::SensorOffset {
                    channel: c,
                    joint,
                    offset,
                } => {
                    if let Some(v) = channel(y, c).get_mut(joint) {
                        *v += offset;
                    }
                }
                _ => {}
            }
        }
    }

    /// Applies the active valve faults to `u`.
    pub fn actuate<const N: usize>(&self, t: f64, u: &mut SVector<f64, N>) {
        for f in self.faults.iter().filter(|f| f.active(t)) {
            if let Fault::ValveStuck { joint, u_v } = f.fault {
                if let Some(v) = u.get_mut(joint) {
                    *v = u_v;
                }
            }
        }
    }

    /// The active torque pulses at `t`.
    pub fn torque<const N: usize>(&self, t: f64) -> SVector<f64, N> {
        let mut tau: SVector<f64, N> = SVector::zeros();
        for f in self.faults.iter().filter(|f| f.active(t)) {
            if let Fault::TorquePulse { joint, torque_nm } = f.fault {
                if let Some(v) = tau.get_mut(joint) {
                    *v += torque_nm;
                }
            }
        }
        tau
    }

    /// Whether any torque pulse is scheduled.
    pub fn has_torque(&self) -> bool {
        self.faults
            .iter()
            .any(|f| matches!(f.fault, Fault::TorquePulse { .. }))
    }
}

impl<S, const N: usize> Hooks<S, N> for Faults {
    fn sense(&mut self, _k: u64, t: f64, y: &mut Measurement<f64, N>) {
        Faults::sense(self, t, y);
    }
    fn actuate(&mut self, _k: u64, t: f64, u: &mut SVector<f64, N>) {
        Faults::actuate(self, t, u);
    }
    fn has_torque(&self) -> bool {
        Faults::has_torque(self)
    }
    fn torque(&self, t: f64) -> SVector<f64, N> {
        Faults::torque(self, t)
    }
}

/// SplitMix64 with Box–Muller: a small seeded generator, so that studies
/// are reproducible across platforms and crate versions.
#[derive(Debug, Clone)]
pub struct Rng {
    state: u64,
    spare: Option<f64>,
}

impl Rng {
    /// A generator for `seed`.
    pub fn new(seed: u64) -> Self {
        Self {
            state: seed ^ 0x853C_49E6_748F_EA9B,
            spare: None,
        }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Standard normal (Box–Muller).
    pub fn normal(&mut self) -> f64 {
        if let Some(s) = self.spare.take() {
            return s;
        }
        let u1 = 1.0 - self.uniform(); // (0, 1]
        let u2 = self.uniform();
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
        self.spare = Some(r * s);
        r * c
    }
}

/// Sensor model: quantised joint angles and noisy pressures (see the module
/// docs). Also counts the safe-command samples it observes.
#[derive(Debug, Clone)]
pub struct SensorNoise {
    /// Quantisation step of q (rad); 0 for none.
    pub q_step_rad: f64,
    /// Standard deviation of the pressure noise (Pa).
    pub p_sigma_pa: f64,
    /// The generator.
    pub rng: Rng,
    /// Samples whose command was the safe 0 V (non-finite input or internal).
    pub safe_commands: u64,
}

impl SensorNoise {
    /// 2^16 counts per revolution (rad).
    pub const ENCODER_16_BIT_RAD: f64 = std::f64::consts::TAU / 65536.0;
}

impl<S, const N: usize> Hooks<S, N> for SensorNoise {
    fn sense(&mut self, _k: u64, _t: f64, y: &mut Measurement<f64, N>) {
        if self.q_step_rad > 0.0 {
            y.q = y.q.map(|q| (q / self.q_step_rad).round() * self.q_step_rad);
        }
        if self.p_sigma_pa > 0.0 {
            for p in y.p1.iter_mut().chain(y.p2.iter_mut()) {
                *p += self.p_sigma_pa * self.rng.normal();
            }
        }
    }
    fn observe(
        &mut self,
        _k: u64,
        _t: f64,
        _x: &ArmState<N>,
        cmd: &Command<f64, N, Diagnostics<f64, N>>,
        _s: &S,
    ) {
        self.safe_commands += u64::from(cmd.telemetry.flags.is_safe_command());
    }
}

// ------------------------------------------------------------------ long run

/// Statistics of one window of a long run, per joint where a vector.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Window {
    /// Window start (s).
    pub t0_s: f64,
    /// Window end (s).
    pub t1_s: f64,
    /// Control samples in the window (fewer than its length if the run stopped early).
    pub samples: u64,
    /// max of the envelope's use |e|/(δμ) (true error; 1 = at the bound).
    pub max_envelope_use: Vec<f64>,
    /// Samples outside the envelope.
    pub violations: Vec<u64>,
    /// Mean of the first RISE integral ∫((ks+kr1)k2 z2 + β1 sign z2).
    pub rise1_mean: Vec<f64>,
    /// Mean of the second RISE integral ∫(kr2 k3 z3 + β2 sign z3).
    pub rise2_mean: Vec<f64>,
    /// max over the joint's weights of Ŵ/W_max (Ŵ ≥ 0) or Ŵ/W_min (Ŵ < 0): 1 = at a bound.
    pub max_weight_use: Vec<f64>,
    /// Samples with the valve saturated.
    pub saturated: Vec<u64>,
    /// Exits of the true error from the envelope (a sample outside after one
    /// inside).
    pub exits: Vec<u64>,
    /// Samples whose command was the safe 0 V.
    pub safe_commands: u64,
}

/// An hour-long (or any length) run of PPF-RISE-NN.
#[derive(Debug, Clone, Serialize)]
pub struct LongRunReport {
    /// Scenario name.
    pub scenario: String,
    /// The plant model (`physical` or `ideal`).
    pub plant: &'static str,
    /// Simulated time (s).
    pub duration_s: f64,
    /// Control samples.
    pub samples: u64,
    /// Wall-clock time (s).
    pub wall_s: f64,
    /// Whether the plant state stayed finite to the end.
    pub finite: bool,
    /// The error if it did not.
    pub failure: Option<String>,
    /// Per-window statistics.
    pub windows: Vec<Window>,
    /// Whole-run metrics per joint (late window = second half).
    pub metrics: Vec<JointMetrics>,
    /// First sample outside the envelope per joint (s), if any.
    pub first_violation_s: Vec<Option<f64>>,
    /// Last sample outside the envelope per joint (s), if any: how the run
    /// ended after an exit (recovered or not).
    pub last_violation_s: Vec<Option<f64>>,
    /// Exits from the envelope over the run, per joint.
    pub exits: Vec<u64>,
    /// When and why the supervisor latched the safe stop, if it did.
    pub latch: Option<crate::run::LatchInfo>,
    /// Largest weight use over the run per joint (≤ 1 means inside the bounds).
    pub max_weight_use: Vec<f64>,
    /// Drift of the window means of the RISE integrals: least-squares slope
    /// over all windows but the first (per hour), per joint.
    pub rise1_drift_per_hour: Vec<f64>,
    /// The same for the second integral.
    pub rise2_drift_per_hour: Vec<f64>,
}

struct LongRunObserver<'a, const N: usize> {
    trajectory: &'a Sinusoid<N>,
    envelope: &'a PrescribedPerformance<f64, N>,
    w_min: SVector<f64, N>,
    w_max: SVector<f64, N>,
    window_s: f64,
    windows: Vec<Window>,
    counts: Vec<u64>,
    first_violation: [Option<f64>; N],
    last_violation: [Option<f64>; N],
    was_outside: [bool; N],
}

impl<const N: usize> Hooks<ControllerState<f64, N, NODES>, N> for LongRunObserver<'_, N> {
    fn observe(
        &mut self,
        _k: u64,
        t: f64,
        x: &ArmState<N>,
        cmd: &Command<f64, N, Diagnostics<f64, N>>,
        s: &ControllerState<f64, N, NODES>,
    ) {
        let idx = ((t / self.window_s) as usize).min(self.windows.len().saturating_sub(1));
        let (Some(w), Some(count)) = (self.windows.get_mut(idx), self.counts.get_mut(idx)) else {
            return;
        };
        *count += 1;
        let r = self.trajectory.value(t);
        let (lo, hi) = self.envelope.bounds(t);
        let f = &cmd.telemetry.flags;
        w.safe_commands += u64::from(f.is_safe_command());
        for i in 0..N {
            let e = x.q[i] - r[i];
            let usage = if e >= 0.0 { e / hi[i] } else { e / lo[i] };
            w.max_envelope_use[i] = w.max_envelope_use[i].max(usage);
            if usage >= 1.0 {
                w.violations[i] += 1;
                self.first_violation[i].get_or_insert(t);
                self.last_violation[i] = Some(t);
            }
            w.exits[i] += u64::from(usage >= 1.0 && !self.was_outside[i]);
            self.was_outside[i] = usage >= 1.0;
            w.rise1_mean[i] += s.rise1[i];
            w.rise2_mean[i] += s.rise2[i];
            w.saturated[i] += u64::from(f.has(i, JointFlags::SATURATED));
            let wu = s.w_hat.column(i).iter().fold(0.0f64, |m, &v| {
                m.max(if v >= 0.0 {
                    v / self.w_max[i]
                } else {
                    v / self.w_min[i]
                })
            });
            w.max_weight_use[i] = w.max_weight_use[i].max(wu);
        }
    }
}

fn slope_per_hour(points: &[(f64, f64)]) -> f64 {
    let n = points.len() as f64;
    if points.len() < 2 {
        return 0.0;
    }
    let mt = points.iter().map(|p| p.0).sum::<f64>() / n;
    let my = points.iter().map(|p| p.1).sum::<f64>() / n;
    let num: f64 = points.iter().map(|p| (p.0 - mt) * (p.1 - my)).sum();
    let den: f64 = points.iter().map(|p| (p.0 - mt).powi(2)).sum();
    num / den * 3600.0
}

/// Runs PPF-RISE-NN on a validated 2-DOF-or-other setup for `duration_s`
/// with windows of `window_s` (see [`LongRunReport`]).
pub fn long_run_setup<const N: usize>(
    name: &str,
    setup: &Setup<N>,
    duration_s: f64,
    window_s: f64,
    progress: crate::run::Progress<'_>,
) -> LongRunReport {
    let (controller, envelope) = setup.controller_and_envelope(Variant::PpfRiseNn);
    let sim = SimConfig {
        duration_s,
        record_every: u32::MAX,
        ..setup.sim
    };
    let n_windows = ((duration_s / window_s).ceil() as usize).max(1);
    let blank = |t0: f64| Window {
        t0_s: t0,
        t1_s: (t0 + window_s).min(duration_s),
        samples: 0,
        max_envelope_use: vec![0.0; N],
        violations: vec![0; N],
        rise1_mean: vec![0.0; N],
        rise2_mean: vec![0.0; N],
        max_weight_use: vec![0.0; N],
        saturated: vec![0; N],
        exits: vec![0; N],
        safe_commands: 0,
    };
    let mut obs = LongRunObserver {
        trajectory: &setup.trajectory,
        envelope: &envelope,
        w_min: setup.controller.rbf.w_min,
        w_max: setup.controller.rbf.w_max,
        window_s,
        windows: (0..n_windows).map(|k| blank(k as f64 * window_s)).collect(),
        counts: vec![0; n_windows],
        first_violation: [None; N],
        last_violation: [None; N],
        was_outside: [false; N],
    };
    let l = Loop {
        sim,
        ..setup.closed_loop(&envelope, Method::Rk4)
    };
    let start = std::time::Instant::now();
    let result = simulate_with(&l, &controller, &mut obs, progress);
    let wall_s = start.elapsed().as_secs_f64();
    let (metrics, latch, failure) = match result {
        Ok(out) => (out.metrics, out.latch, None),
        Err(f) => (
            f.partial.metrics.clone(),
            f.partial.latch.clone(),
            Some(f.error.to_string()),
        ),
    };
    let mut windows = obs.windows;
    for (w, &n) in windows.iter_mut().zip(&obs.counts) {
        w.samples = n;
        let n = n.max(1) as f64;
        w.rise1_mean.iter_mut().for_each(|v| *v /= n);
        w.rise2_mean.iter_mut().for_each(|v| *v /= n);
    }
    let drift = |get: &dyn Fn(&Window) -> f64| {
        let pts: Vec<(f64, f64)> = windows
            .iter()
            .zip(&obs.counts)
            .skip(1)
            .filter(|(_, &n)| n > 0)
            .map(|(w, _)| (0.5 * (w.t0_s + w.t1_s), get(w)))
            .collect();
        slope_per_hour(&pts)
    };
    let rise1_drift_per_hour = (0..N).map(|i| drift(&|w| w.rise1_mean[i])).collect();
    let rise2_drift_per_hour = (0..N).map(|i| drift(&|w| w.rise2_mean[i])).collect();
    let max_weight_use = (0..N)
        .map(|i| {
            windows
                .iter()
                .map(|w| w.max_weight_use[i])
                .fold(0.0, f64::max)
        })
        .collect();
    let exits = (0..N)
        .map(|i| windows.iter().map(|w| w.exits[i]).sum())
        .collect();
    LongRunReport {
        scenario: name.to_string(),
        plant: setup.plant.physics.model.name(),
        duration_s,
        samples: sim.intervals() + 1,
        wall_s,
        finite: failure.is_none(),
        failure,
        windows,
        metrics,
        first_violation_s: obs.first_violation.to_vec(),
        last_violation_s: obs.last_violation.to_vec(),
        exits,
        latch,
        max_weight_use,
        rise1_drift_per_hour,
        rise2_drift_per_hour,
    }
}

/// The limits of a long run ([`crate::limits`]): the run's plant steps,
/// windows of at least one sample period, at most
/// [`MAX_WINDOWS`](crate::limits::MAX_WINDOWS) of them.
fn check_long_run(
    scenario: &Scenario,
    duration_s: f64,
    window_s: f64,
) -> Result<(), ScenarioError> {
    let bad = |field: &str, reason: String| ScenarioError {
        file: None,
        field: format!("long_run.{field}"),
        reason,
    };
    let sim = scenario.sim();
    if !(sim.ts_s > 0.0 && sim.ts_s.is_finite()) {
        return scenario.validate();
    }
    if window_s < sim.ts_s {
        return Err(bad(
            "window_s",
            format!(
                "{} s is shorter than the sample period T_s = {} s: a window must hold at least one sample",
                crate::limits::num(window_s),
                crate::limits::num(sim.ts_s)
            ),
        ));
    }
    let windows = (duration_s / window_s).ceil();
    let max = crate::limits::MAX_WINDOWS;
    if windows > max as f64 {
        return Err(bad(
            "window_s",
            format!(
                "{windows:.3e} windows of {} s over {} s, more than the limit of {max}: raise the window to at least {} s",
                crate::limits::num(window_s),
                crate::limits::num(duration_s),
                crate::limits::num(duration_s / max as f64)
            ),
        ));
    }
    crate::limits::check_run(
        "long_run",
        sim.ts_s,
        sim.substeps,
        duration_s,
        u32::MAX,
        scenario.joints(),
    )
    .map_err(|e| ScenarioError {
        field: "long_run.duration_s".into(),
        ..e
    })
}

/// [`long_run_setup`] for a scenario (any supported joint count).
///
/// # Errors
/// The scenario's validation error, or a duration or window outside the
/// limits of [`crate::limits`] (checked before anything runs).
pub fn long_run(
    scenario: &Scenario,
    duration_s: f64,
    window_s: f64,
    progress: crate::run::Progress<'_>,
) -> Result<LongRunReport, ScenarioError> {
    if !(duration_s > 0.0 && window_s > 0.0 && duration_s.is_finite() && window_s.is_finite()) {
        return Err(ScenarioError {
            file: None,
            field: "long_run.duration_s".into(),
            reason: "duration and window must be positive and finite".into(),
        });
    }
    check_long_run(scenario, duration_s, window_s)?;
    crate::with_joints!(scenario.joints(), N => {
        long_run_setup(scenario.name(), &scenario.build::<N>()?, duration_s, window_s, progress)
    })
}

// --------------------------------------------------------------- Monte-Carlo

/// Settings of the Monte-Carlo study.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct McConfig {
    /// Number of runs.
    pub runs: usize,
    /// Base seed; run k uses seed + k (results do not depend on `threads`).
    pub seed: u64,
    /// Controller sample period (s).
    pub ts_s: f64,
    /// Plant RK4 steps per sample.
    pub substeps: u32,
    /// Duration of each run (s).
    pub duration_s: f64,
    /// Uniform relative mismatch of the true plant's masses (and the links'
    /// inertias with them), payload, βe and valve gains: factor ∈ [1 − x, 1 + x].
    pub mismatch: f64,
    /// Joint-angle quantisation step (rad).
    pub q_step_rad: f64,
    /// Pressure noise standard deviation (Pa).
    pub p_sigma_pa: f64,
    /// Worker threads.
    pub threads: usize,
    /// Also run every plant with the clamp alone and compare per run.
    pub compare_clamp: bool,
}

impl Default for McConfig {
    /// The study: 200 runs, Ts = 1 ms (plant RK4 at 0.1 ms), ±40 %,
    /// 2^16-count encoders, 0.05 MPa RMS pressure noise, 20 s, 2 threads.
    fn default() -> Self {
        Self {
            runs: 200,
            seed: 1,
            ts_s: 1e-3,
            substeps: 10,
            duration_s: 20.0,
            mismatch: 0.4,
            q_step_rad: SensorNoise::ENCODER_16_BIT_RAD,
            p_sigma_pa: 0.05e6,
            threads: 2,
            compare_clamp: false,
        }
    }
}

/// The perturbation of one run (factors on the true plant).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Perturbation {
    /// Per link: mass and inertia factor.
    pub mass: Vec<f64>,
    /// Payload factor.
    pub payload: f64,
    /// βe factor.
    pub bulk_modulus: f64,
    /// Per joint: valve gain factor.
    pub valve_gain: Vec<f64>,
}

/// One Monte-Carlo run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct McRun {
    /// Run index.
    pub index: usize,
    /// Its seed.
    pub seed: u64,
    /// The true plant's factors.
    pub perturbation: Perturbation,
    /// No sample of any joint outside the envelope, no latch, and the run
    /// finished.
    pub kept_envelope: bool,
    /// Not latched, and a late max|e| above [`RUNAWAY_RAD`], a joint outside
    /// the arm's range or a non-finite state.
    pub runaway: bool,
    /// The supervisor's latch, if it latched.
    pub latch: Option<crate::run::LatchInfo>,
    /// Some joint reached a physical limit: time at the cavitation floor,
    /// at relief, on an end stop or outside its range
    /// ([`JointMetrics::at_limits`]).
    pub at_limits: bool,
    /// max over the joints of the late max|e| (rad).
    pub late_max_abs_e: f64,
    /// Per-joint metrics (true error).
    pub metrics: Vec<JointMetrics>,
    /// Safe-command (0 V) samples.
    pub safe_commands: u64,
    /// Why the run stopped early, if it did.
    pub failure: Option<String>,
    /// The same plant and sensors with the clamp alone, if compared.
    pub clamp: Option<ClampRun>,
}

/// A run with SPEC.md 2.6's policies alone (clamp, hold-while-saturated, no
/// supervisor), on the same plant and sensor noise.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClampRun {
    /// max over the joints of the late max|e| (rad).
    pub late_max_abs_e: f64,
    /// It kept the envelope on every joint.
    pub kept_envelope: bool,
    /// It ran away (the same criterion).
    pub runaway: bool,
    /// It reached a physical limit on some joint.
    pub at_limits: bool,
    /// It ended inside the envelope: the late max|e| of every joint within
    /// the late half-width μ∞ min(δ_i, δ̄_i).
    pub ended_inside: bool,
    /// Why it stopped early, if it did.
    pub failure: Option<String>,
}

/// The per-run comparison with the clamp alone.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClampComparison {
    /// Runs not latched by the default controller, compared.
    pub compared: usize,
    /// Of those, runs whose late max|e| exceeds the clamp's by more than
    /// 10 % (and 1e-4 rad, below which a difference is no worse tracking).
    pub worse_than_clamp: usize,
    /// `worse_than_clamp / compared`.
    pub worse_share: f64,
    /// Runaways of the clamp alone.
    pub clamp_runaways: usize,
    /// Runs the default latched although the clamp alone kept the envelope.
    pub latched_where_clamp_kept: usize,
    /// Runs the default latched where the clamp ran away.
    pub latched_where_clamp_ran_away: usize,
    /// Runs the default latched although the clamp alone ended inside the
    /// envelope (a stop the clamp did not need).
    pub latched_where_clamp_ended_inside: usize,
    /// Over every run: worse than the clamp (not latched), or latched where
    /// the clamp ended inside, as a share of all runs.
    pub worse_or_needless_latch_share: f64,
}

/// Summary of one joint over all runs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct McJointSummary {
    /// Joint (1-based).
    pub joint: usize,
    /// Share of runs whose error stayed inside this joint's envelope.
    pub kept_share: f64,
    /// Median of the max envelope use.
    pub median_max_use: f64,
    /// 95th percentile of the max envelope use.
    pub p95_max_use: f64,
    /// Worst max envelope use.
    pub worst_max_use: f64,
    /// Worst max |e| over the whole run (rad).
    pub worst_max_abs_e: f64,
    /// Worst max |e| over the second half (rad).
    pub worst_late_max_abs_e: f64,
    /// Worst late RMS e (rad).
    pub worst_late_rms_e: f64,
    /// Worst max |u| (V).
    pub worst_max_abs_u: f64,
    /// Runs with any saturated sample.
    pub runs_saturated: usize,
    /// Median over the runs of the late RMS of the α̇2 error (the α̇2 the
    /// law used minus the true dα2/dt).
    pub median_alpha2_dot_err_rms: f64,
    /// Median over the runs of the late RMS z3.
    pub median_z3_rms: f64,
    /// Runs with a chamber of this joint at the cavitation floor.
    pub runs_cavitating: usize,
    /// Runs with a chamber above its relief setting.
    pub runs_relief: usize,
    /// Runs with the actuator on an end stop.
    pub runs_end_stop: usize,
    /// Runs with the joint outside its range.
    pub runs_outside_range: usize,
    /// Lowest chamber pressure over every run (Pa, gauge).
    pub min_p_pa: f64,
    /// Highest chamber pressure over every run (Pa, gauge).
    pub max_p_pa: f64,
    /// Deepest end-stop penetration over every run (m, or rad rotary).
    pub worst_penetration: f64,
}

/// The Monte-Carlo study's result.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct McReport {
    /// Scenario name.
    pub scenario: String,
    /// The plant model (`physical` or `ideal`).
    pub plant: &'static str,
    /// Settings.
    pub config: McConfig,
    /// Share of runs that kept the envelope on every joint (not latched).
    pub kept_share: f64,
    /// Runs that stopped early (non-finite plant state).
    pub failed: usize,
    /// Runaways (see [`McRun::runaway`]).
    pub runaways: usize,
    /// Runs that reached a physical limit on some joint (see
    /// [`McRun::at_limits`]).
    pub at_limits: usize,
    /// Share of runs that kept the envelope on every joint, not latched,
    /// and never reached a physical limit.
    pub kept_within_limits_share: f64,
    /// Share of runs the supervisor latched.
    pub latched_share: f64,
    /// Latched runs per criterion (name → count).
    pub latched_by: std::collections::BTreeMap<String, usize>,
    /// The per-run comparison with the clamp alone, if run.
    pub clamp_comparison: Option<ClampComparison>,
    /// Per joint.
    pub joints: Vec<McJointSummary>,
    /// Every run.
    pub runs: Vec<McRun>,
    /// Wall-clock time (s).
    pub wall_s: f64,
}

fn percentile(mut v: Vec<f64>, q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let k = ((v.len() - 1) as f64 * q).round() as usize;
    v[k.min(v.len() - 1)]
}

/// The true plant of run `index` (every factor drawn from its seed) and its
/// initial state (the static balance of that plant).
fn perturbed<const N: usize>(
    setup: &Setup<N>,
    cfg: &McConfig,
    index: usize,
) -> (
    HydraulicArm<PlanarArm<f64, N>, N>,
    ArmState<N>,
    Perturbation,
) {
    let seed = cfg.seed.wrapping_add(index as u64);
    let mut rng = Rng::new(seed);
    let mut factor = || 1.0 + cfg.mismatch * (2.0 * rng.uniform() - 1.0);
    let base = *setup.plant.arm.config();
    let mass: Vec<f64> = (0..N).map(|_| factor()).collect();
    let payload = factor();
    let bulk = factor();
    let valve: Vec<f64> = (0..N).map(|_| factor()).collect();
    let mut arm_cfg = base;
    for (i, f) in mass.iter().enumerate() {
        arm_cfg.mass_kg[i] *= f;
        arm_cfg.inertia_kgm2[i] *= f;
    }
    arm_cfg.payload_kg *= payload;
    let mut hydraulics = setup.plant.hydraulics;
    hydraulics.supply.bulk_modulus_pa *= bulk;
    for (j, f) in hydraulics.joints.iter_mut().zip(&valve) {
        j.valve_gain *= f;
    }
    let plant = HydraulicArm {
        arm: PlanarArm::new_unchecked(arm_cfg),
        hydraulics,
        disturbance: setup.plant.disturbance,
        physics: setup.plant.physics,
    };
    // The true plant starts at its own static balance.
    let x0 = ArmState {
        p1: plant.static_pressures(&setup.x0.q, &setup.x0.p2, 0.0),
        ..setup.x0
    };
    let perturbation = Perturbation {
        mass,
        payload,
        bulk_modulus: bulk,
        valve_gain: valve,
    };
    (plant, x0, perturbation)
}

/// What one controller did in one Monte-Carlo run.
struct McOutcome {
    metrics: Vec<JointMetrics>,
    latch: Option<crate::run::LatchInfo>,
    failure: Option<String>,
    safe_commands: u64,
}

/// Runs `setup`'s controller on `plant` from `x0` with the study's sensors.
fn mc_simulate<const N: usize>(
    setup: &Setup<N>,
    plant: &HydraulicArm<PlanarArm<f64, N>, N>,
    x0: ArmState<N>,
    cfg: &McConfig,
    seed: u64,
    record_every: u32,
) -> (McOutcome, Recording) {
    // The setup's switches as configured: for a paper variant,
    // `controller_and_envelope` rebuilds exactly them; the PPF without the
    // network is no paper variant (`variant()` is `None`), and must not be
    // run as PPF-RISE-NN.
    let variant = setup.controller.variant();
    let (controller, envelope) = match variant {
        Some(v) => setup.controller_and_envelope(v),
        None => (
            setup
                .controller
                .build(setup.nominal)
                .unwrap_or_else(|e| unreachable!("validated setup: {e}")),
            setup
                .controller
                .ppf
                .build()
                .unwrap_or_else(|e| unreachable!("validated setup: {e}")),
        ),
    };
    let l = Loop {
        plant,
        x0,
        sim: SimConfig {
            ts_s: cfg.ts_s,
            substeps: cfg.substeps.max(1),
            duration_s: cfg.duration_s,
            record_every,
        },
        ..setup.closed_loop(&envelope, Method::Rk4)
    };
    let mut noise = SensorNoise {
        q_step_rad: cfg.q_step_rad,
        p_sigma_pa: cfg.p_sigma_pa,
        rng: Rng::new(seed ^ 0x5EED_0F5E_4502),
        safe_commands: 0,
    };
    let (out, failure) = match simulate_with(&l, &controller, &mut noise, None) {
        Ok(out) => (out, None),
        Err(f) => {
            let error = f.error.to_string();
            (f.partial, Some(error))
        }
    };
    let outcome = McOutcome {
        metrics: out.metrics,
        latch: out.latch,
        failure,
        safe_commands: noise.safe_commands,
    };
    (outcome, out.recording)
}

/// A late error above this (rad) on any joint makes a run a runaway.
pub const RUNAWAY_RAD: f64 = 0.2;

/// Whether a run ran away: not latched, and a late max|e| above
/// [`RUNAWAY_RAD`], a joint outside the arm's range, or a non-finite state.
fn runaway<const N: usize>(setup: &Setup<N>, o: &McOutcome) -> bool {
    let range = &setup.controller.supervisor;
    o.latch.is_none()
        && (o.failure.is_some()
            || o.metrics.iter().enumerate().any(|(i, m)| {
                m.max_abs_e_late > RUNAWAY_RAD
                    || m.q_min_rad < range.q_min_rad[i]
                    || m.q_max_rad > range.q_max_rad[i]
            }))
}

fn one_run<const N: usize>(
    setup: &Setup<N>,
    clamp: Option<&Setup<N>>,
    cfg: &McConfig,
    index: usize,
) -> McRun {
    one_run_recorded(setup, clamp, cfg, index, u32::MAX).0
}

fn one_run_recorded<const N: usize>(
    setup: &Setup<N>,
    clamp: Option<&Setup<N>>,
    cfg: &McConfig,
    index: usize,
    record_every: u32,
) -> (McRun, Recording, Option<Recording>) {
    let seed = cfg.seed.wrapping_add(index as u64);
    let (plant, x0, perturbation) = perturbed(setup, cfg, index);
    let (o, recording) = mc_simulate(setup, &plant, x0, cfg, seed, record_every);
    let mut clamp_recording = None;
    let kept_envelope = o.failure.is_none()
        && o.latch.is_none()
        && o.metrics.iter().all(|m| m.envelope_violations == 0);
    let late = |m: &[JointMetrics]| m.iter().map(|j| j.max_abs_e_late).fold(0.0, f64::max);
    let clamp = clamp.map(|c| {
        let (co, rec) = mc_simulate(c, &plant, x0, cfg, seed, record_every);
        clamp_recording = Some(rec);
        let ppf = &c.controller.ppf;
        ClampRun {
            late_max_abs_e: late(&co.metrics),
            kept_envelope: co.failure.is_none()
                && co.metrics.iter().all(|m| m.envelope_violations == 0),
            ended_inside: co.failure.is_none()
                && co.metrics.iter().enumerate().all(|(i, m)| {
                    m.max_abs_e_late <= ppf.mu_inf * ppf.delta_low[i].min(ppf.delta_up[i])
                }),
            runaway: runaway(c, &co),
            at_limits: co.metrics.iter().any(JointMetrics::at_limits),
            failure: co.failure,
        }
    });
    let run = McRun {
        index,
        seed,
        perturbation,
        kept_envelope,
        runaway: runaway(setup, &o),
        at_limits: o.metrics.iter().any(JointMetrics::at_limits),
        latch: o.latch,
        late_max_abs_e: late(&o.metrics),
        metrics: o.metrics,
        safe_commands: o.safe_commands,
        failure: o.failure,
        clamp,
    };
    (run, recording, clamp_recording)
}

/// Run `index` of the Monte-Carlo study alone (the same plant, sensors and
/// result as inside [`monte_carlo_setup`]), e.g. to replay a runaway.
pub fn monte_carlo_run<const N: usize>(setup: &Setup<N>, cfg: &McConfig, index: usize) -> McRun {
    let clamp = cfg.compare_clamp.then(|| setup.clamp_alone());
    one_run(setup, clamp.as_ref(), cfg, index)
}

/// Run `index` of the Monte-Carlo study replayed with its time series: the
/// run as [`monte_carlo_run`] reports it, its recording (every
/// `record_every`-th sample) and, with `cfg.compare_clamp`, the clamp
/// alone's recording on the same plant and sensors.
pub fn monte_carlo_replay<const N: usize>(
    setup: &Setup<N>,
    cfg: &McConfig,
    index: usize,
    record_every: u32,
) -> (McRun, Recording, Option<Recording>) {
    let clamp = cfg.compare_clamp.then(|| setup.clamp_alone());
    one_run_recorded(setup, clamp.as_ref(), cfg, index, record_every.max(1))
}

/// The Monte-Carlo study on a validated setup (see [`McConfig`]).
pub fn monte_carlo_setup<const N: usize>(
    name: &str,
    setup: &Setup<N>,
    cfg: &McConfig,
    progress: Option<&(dyn Fn(usize, usize) + Sync)>,
) -> McReport {
    let start = std::time::Instant::now();
    let clamp = cfg.compare_clamp.then(|| setup.clamp_alone());
    let done = AtomicUsize::new(0);
    let workers = cfg
        .threads
        .clamp(1, cfg.runs.clamp(1, crate::limits::MAX_THREADS));
    let runs = crate::batch::map(workers, cfg.runs, |k| {
        let run = one_run(setup, clamp.as_ref(), cfg, k);
        let d = done.fetch_add(1, Ordering::Relaxed) + 1;
        if let Some(p) = progress {
            p(d, cfg.runs);
        }
        run
    });
    let n = runs.len().max(1) as f64;
    let joints = (0..N)
        .map(|i| {
            let col = |f: &dyn Fn(&JointMetrics) -> f64| -> Vec<f64> {
                runs.iter()
                    .filter_map(|r| r.metrics.get(i).map(f))
                    .collect()
            };
            let worst = |f: &dyn Fn(&JointMetrics) -> f64| col(f).into_iter().fold(0.0, f64::max);
            let uses = col(&|m| m.max_envelope_use);
            let count = |f: &dyn Fn(&JointMetrics) -> bool| {
                runs.iter()
                    .filter(|r| r.metrics.get(i).is_some_and(f))
                    .count()
            };
            McJointSummary {
                joint: i + 1,
                kept_share: runs
                    .iter()
                    .filter(|r| {
                        r.failure.is_none()
                            && r.metrics.get(i).is_some_and(|m| m.envelope_violations == 0)
                    })
                    .count() as f64
                    / n,
                median_max_use: percentile(uses.clone(), 0.5),
                p95_max_use: percentile(uses, 0.95),
                worst_max_use: worst(&|m| m.max_envelope_use),
                worst_max_abs_e: worst(&|m| m.max_abs_e),
                worst_late_max_abs_e: worst(&|m| m.max_abs_e_late),
                worst_late_rms_e: worst(&|m| m.rms_e_late),
                worst_max_abs_u: worst(&|m| m.max_abs_u),
                runs_saturated: runs
                    .iter()
                    .filter(|r| r.metrics.get(i).is_some_and(|m| m.saturated_s > 0.0))
                    .count(),
                median_alpha2_dot_err_rms: percentile(col(&|m| m.alpha2_dot_err_rms), 0.5),
                median_z3_rms: percentile(col(&|m| m.z3_rms), 0.5),
                runs_cavitating: count(&|m| m.cavitation_s > 0.0),
                runs_relief: count(&|m| m.relief_s > 0.0),
                runs_end_stop: count(&|m| m.end_stop_s > 0.0),
                runs_outside_range: count(&|m| m.outside_range_s > 0.0),
                min_p_pa: col(&|m| m.p_min_pa)
                    .into_iter()
                    .fold(f64::INFINITY, f64::min),
                max_p_pa: col(&|m| m.p_max_pa)
                    .into_iter()
                    .fold(f64::NEG_INFINITY, f64::max),
                worst_penetration: worst(&|m| m.max_penetration),
            }
        })
        .collect();
    let mut latched_by = std::collections::BTreeMap::new();
    for r in &runs {
        if let Some(l) = &r.latch {
            *latched_by.entry(l.reason.clone()).or_insert(0) += 1;
        }
    }
    let clamp_comparison = cfg.compare_clamp.then(|| {
        let pairs: Vec<(&McRun, &ClampRun)> = runs
            .iter()
            .filter_map(|r| r.clamp.as_ref().map(|c| (r, c)))
            .collect();
        let compared: Vec<_> = pairs.iter().filter(|(r, _)| r.latch.is_none()).collect();
        let worse = compared
            .iter()
            .filter(|(r, c)| {
                r.late_max_abs_e > 1.1 * c.late_max_abs_e
                    && r.late_max_abs_e > c.late_max_abs_e + 1e-4
            })
            .count();
        let needless = pairs
            .iter()
            .filter(|(r, c)| r.latch.is_some() && c.ended_inside)
            .count();
        ClampComparison {
            compared: compared.len(),
            worse_than_clamp: worse,
            worse_share: worse as f64 / compared.len().max(1) as f64,
            clamp_runaways: pairs.iter().filter(|(_, c)| c.runaway).count(),
            latched_where_clamp_kept: pairs
                .iter()
                .filter(|(r, c)| r.latch.is_some() && c.kept_envelope)
                .count(),
            latched_where_clamp_ran_away: pairs
                .iter()
                .filter(|(r, c)| r.latch.is_some() && c.runaway)
                .count(),
            latched_where_clamp_ended_inside: needless,
            worse_or_needless_latch_share: (worse + needless) as f64 / pairs.len().max(1) as f64,
        }
    });
    McReport {
        scenario: name.to_string(),
        plant: setup.plant.physics.model.name(),
        config: *cfg,
        kept_share: runs.iter().filter(|r| r.kept_envelope).count() as f64 / n,
        failed: runs.iter().filter(|r| r.failure.is_some()).count(),
        runaways: runs.iter().filter(|r| r.runaway).count(),
        at_limits: runs.iter().filter(|r| r.at_limits).count(),
        kept_within_limits_share: runs
            .iter()
            .filter(|r| r.kept_envelope && !r.at_limits)
            .count() as f64
            / n,
        latched_share: runs.iter().filter(|r| r.latch.is_some()).count() as f64 / n,
        latched_by,
        clamp_comparison,
        joints,
        runs,
        wall_s: start.elapsed().as_secs_f64(),
    }
}

/// [`monte_carlo_setup`] for a scenario (any supported joint count).
///
/// # Errors
/// The scenario's validation error, or settings that are not positive.
pub fn monte_carlo(
    scenario: &Scenario,
    cfg: &McConfig,
    progress: Option<&(dyn Fn(usize, usize) + Sync)>,
) -> Result<McReport, ScenarioError> {
    check_config(cfg)?;
    let scenario = &at_study_step(scenario, cfg)?;
    crate::with_joints!(scenario.joints(), N => {
        monte_carlo_setup(scenario.name(), &scenario.build::<N>()?, cfg, progress)
    })
}

/// The scenario validated at the study's own sampling (its plant step
/// decides whether the end stops and relief valves are resolved): the
/// scenario with `sim.ts_s` and `sim.substeps` of the study; an error
/// names the study's setting.
fn at_study_step(scenario: &Scenario, cfg: &McConfig) -> Result<Scenario, ScenarioError> {
    let mut s = scenario.clone();
    s.sim_mut().ts_s = cfg.ts_s;
    s.sim_mut().substeps = cfg.substeps;
    s.sim_mut().duration_s = s.sim().duration_s.max(cfg.ts_s);
    s.validate().map_err(|e| ScenarioError {
        reason: format!(
            "{} (at the study's --ts-s {} and --substeps {})",
            e.reason,
            crate::limits::num(cfg.ts_s),
            cfg.substeps
        ),
        ..e
    })?;
    Ok(scenario.clone())
}

fn check_config(cfg: &McConfig) -> Result<(), ScenarioError> {
    let bad = |field: &str, reason: &str| ScenarioError {
        file: None,
        field: format!("study.{field}"),
        reason: reason.into(),
    };
    if !(cfg.ts_s > 0.0 && cfg.ts_s.is_finite() && cfg.duration_s >= cfg.ts_s) {
        return Err(bad("ts_s", "must be positive and at most the duration"));
    }
    if !cfg.duration_s.is_finite() {
        return Err(bad("duration_s", "must be finite"));
    }
    crate::limits::count("study.runs", cfg.runs, crate::limits::MAX_RUNS)?;
    crate::limits::workers("study.threads", cfg.threads, cfg.runs)?;
    // Run length and sub-steps (the replay's recording is checked with its
    // record_every, in monte_carlo_replay_scenario).
    crate::limits::check_run("study", cfg.ts_s, cfg.substeps, cfg.duration_s, u32::MAX, 1)?;
    if !(cfg.q_step_rad.is_finite()
        && cfg.q_step_rad <= std::f64::consts::TAU / crate::limits::MIN_COUNTS_PER_REV)
    {
        return Err(bad(
            "q_step_rad",
            &format!(
                "{}: the quantisation step must be finite and at most 2π/{} rad",
                cfg.q_step_rad,
                crate::limits::MIN_COUNTS_PER_REV
            ),
        ));
    }
    if !cfg.p_sigma_pa.is_finite() {
        return Err(bad("pressure_noise", "must be finite"));
    }
    if !(0.0..1.0).contains(&cfg.mismatch) {
        return Err(bad("mismatch", "must lie in [0, 1)"));
    }
    if !(cfg.q_step_rad >= 0.0 && cfg.p_sigma_pa >= 0.0) {
        return Err(bad("noise", "must not be negative"));
    }
    Ok(())
}

/// [`monte_carlo_replay`] of run `index` on a scenario (any supported joint
/// count; `index` need not be below `cfg.runs`).
///
/// # Errors
/// The scenario's or the study settings' validation error.
pub fn monte_carlo_replay_scenario(
    scenario: &Scenario,
    cfg: &McConfig,
    index: usize,
    record_every: u32,
) -> Result<(McRun, Recording, Option<Recording>), ScenarioError> {
    check_config(cfg)?;
    crate::limits::check_run(
        "study",
        cfg.ts_s,
        cfg.substeps,
        cfg.duration_s,
        record_every,
        scenario.joints(),
    )?;
    let scenario = &at_study_step(scenario, cfg)?;
    crate::with_joints!(scenario.joints(), N => {
        monte_carlo_replay(&scenario.build::<N>()?, cfg, index, record_every)
    })
}

impl McReport {
    /// The summary table as text.
    pub fn to_text(&self) -> String {
        let c = &self.config;
        let mut s = format!(
            "Monte-Carlo on `{}` ({} plant): {} runs (seed {}), Ts = {} s (plant RK4 at {} s), ±{:.0} % mismatch in masses, payload, βe, valve gains; q quantised to {:.3e} rad, pressure noise {:.3} MPa RMS; {} s each; {:.1} s wall\n",
            self.scenario,
            self.plant,
            self.runs.len(),
            c.seed,
            c.ts_s,
            c.ts_s / f64::from(c.substeps.max(1)),
            100.0 * c.mismatch,
            c.q_step_rad,
            c.p_sigma_pa / 1e6,
            c.duration_s,
            self.wall_s
        );
        s += &format!(
            "kept the envelope on every joint: {:.1} % of runs; stopped early (non-finite): {}; runaways (late |e| > {RUNAWAY_RAD} rad or out of range, not latched): {}; latched safe: {:.1} % {:?}\n",
            100.0 * self.kept_share,
            self.failed,
            self.runaways,
            100.0 * self.latched_share,
            self.latched_by
        );
        s += &format!(
            "at a physical limit (cavitation floor, relief, end stop or outside the joint range) on some joint: {} runs; kept the envelope within the limits: {:.1} % of runs\n",
            self.at_limits,
            100.0 * self.kept_within_limits_share
        );
        if let Some(c) = &self.clamp_comparison {
            s += &format!(
                "against the clamp alone (same plants): worse by more than 10 % of late max|e| in {} of {} runs not latched ({:.2} %); clamp runaways {}; latched where the clamp kept the envelope {}, where it ended inside it {}, where it ran away {}; worse or latched where the clamp ended inside: {:.2} % of all runs\n",
                c.worse_than_clamp,
                c.compared,
                100.0 * c.worse_share,
                c.clamp_runaways,
                c.latched_where_clamp_kept,
                c.latched_where_clamp_ended_inside,
                c.latched_where_clamp_ran_away,
                100.0 * c.worse_or_needless_latch_share
            );
        }
        s += &format!(
            "{:>5} {:>7} {:>9} {:>9} {:>9} {:>11} {:>11} {:>11} {:>9} {:>6} {:>11} {:>11}\n",
            "joint",
            "kept",
            "use p50",
            "use p95",
            "use max",
            "max|e|",
            "late max|e|",
            "late RMS",
            "max|u|",
            "sat.",
            "α̇2 err p50",
            "z3 RMS p50"
        );
        let mut limits = format!(
            "{:>5} {:>10} {:>8} {:>9} {:>10} {:>12} {:>12} {:>12}\n",
            "joint",
            "cavitating",
            "relief",
            "end stop",
            "off range",
            "min p [MPa]",
            "max p [MPa]",
            "pen. [m|rad]"
        );
        for j in &self.joints {
            s += &format!(
                "{:>5} {:>6.1}% {:>9.3} {:>9.3} {:>9.3} {:>11.4e} {:>11.4e} {:>11.4e} {:>9.3} {:>6} {:>11.3e} {:>11.3e}\n",
                j.joint,
                100.0 * j.kept_share,
                j.median_max_use,
                j.p95_max_use,
                j.worst_max_use,
                j.worst_max_abs_e,
                j.worst_late_max_abs_e,
                j.worst_late_rms_e,
                j.worst_max_abs_u,
                j.runs_saturated,
                j.median_alpha2_dot_err_rms,
                j.median_z3_rms
            );
            limits += &format!(
                "{:>5} {:>10} {:>8} {:>9} {:>10} {:>12.4} {:>12.4} {:>12.3e}\n",
                j.joint,
                j.runs_cavitating,
                j.runs_relief,
                j.runs_end_stop,
                j.runs_outside_range,
                j.min_p_pa / 1e6,
                j.max_p_pa / 1e6,
                j.worst_penetration
            );
        }
        s += "runs at each physical limit, and the extremes over every run:\n";
        s + &limits
    }
}

impl LongRunReport {
    /// The report as text: whole-run figures and one line per window.
    pub fn to_text(&self) -> String {
        let mut s = format!(
            "long run of PPF-RISE-NN on `{}` ({} plant): {:.0} s simulated ({} samples) in {:.1} s wall; plant state finite: {}{}\n",
            self.scenario,
            self.plant,
            self.duration_s,
            self.samples,
            self.wall_s,
            self.finite,
            self.failure.as_deref().map(|f| format!(" ({f})")).unwrap_or_default()
        );
        for (i, m) in self.metrics.iter().enumerate() {
            s += &format!(
                "joint {}: max use {:.3} at t = {:.1} s, first outside {}, last outside {}, samples outside {}, exits {}, max|u| {:.3} V, saturated {:.4} s, max weight use {:.3}, RISE drift {:+.3e} / {:+.3e} per hour\n",
                i + 1,
                m.max_envelope_use,
                m.max_envelope_use_t_s,
                self.first_violation_s[i].map_or("never".to_string(), |t| format!("{t:.3} s")),
                self.last_violation_s[i].map_or("never".to_string(), |t| format!("{t:.3} s")),
                m.envelope_violations,
                self.exits[i],
                m.max_abs_u,
                m.saturated_s,
                self.max_weight_use[i],
                self.rise1_drift_per_hour[i],
                self.rise2_drift_per_hour[i]
            );
            s += &format!(
                "joint {}: physical limits: {:.4} s at the cavitation floor, {:.4} s at relief, {:.4} s on an end stop (deepest {:.3e}), {:.4} s outside the joint range; pressures {:.4} to {:.4} MPa\n",
                i + 1,
                m.cavitation_s,
                m.relief_s,
                m.end_stop_s,
                m.max_penetration,
                m.outside_range_s,
                m.p_min_pa / 1e6,
                m.p_max_pa / 1e6
            );
        }
        s += &format!(
            "{:>9} {:>9} | {:>17} | {:>13} | {:>9} | {:>21} | {:>21} | {:>13} | {:>5}\n",
            "t0 [s]",
            "t1 [s]",
            "max use j1 j2…",
            "outside",
            "exits",
            "mean rise1 j1 j2…",
            "mean rise2 j1 j2…",
            "weight use",
            "safe"
        );
        let ints = |v: &[u64]| v.iter().map(u64::to_string).collect::<Vec<_>>().join(" ");
        let fmt = |v: &[f64], p: usize| {
            v.iter()
                .map(|x| format!("{x:.p$e}"))
                .collect::<Vec<_>>()
                .join(" ")
        };
        for w in self.windows.iter().filter(|w| w.samples > 0) {
            s += &format!(
                "{:>9.1} {:>9.1} | {:>17} | {:>13} | {:>9} | {:>21} | {:>21} | {:>13} | {:>5}\n",
                w.t0_s,
                w.t1_s,
                w.max_envelope_use
                    .iter()
                    .map(|x| format!("{x:.3}"))
                    .collect::<Vec<_>>()
                    .join(" "),
                ints(&w.violations),
                ints(&w.exits),
                fmt(&w.rise1_mean, 3),
                fmt(&w.rise2_mean, 3),
                w.max_weight_use
                    .iter()
                    .map(|x| format!("{x:.3}"))
                    .collect::<Vec<_>>()
                    .join(" "),
                w.safe_commands
            );
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rng_normal_has_unit_variance_and_is_reproducible() {
        let mut r = Rng::new(3);
        let n = 200_000;
        let xs: Vec<f64> = (0..n).map(|_| r.normal()).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(
            mean.abs() < 0.01 && (var - 1.0).abs() < 0.01,
            "{mean} {var}"
        );
        assert_eq!(Rng::new(3).next_u64(), Rng::new(3).next_u64());
    }

    #[test]
    fn sensor_noise_quantises_and_perturbs() {
        let mut n = SensorNoise {
            q_step_rad: SensorNoise::ENCODER_16_BIT_RAD,
            p_sigma_pa: 0.05e6,
            rng: Rng::new(1),
            safe_commands: 0,
        };
        let mut y = Measurement::<f64, 1> {
            q: SVector::from([1.0]),
            dq: SVector::from([0.3]),
            p1: SVector::from([5e6]),
            p2: SVector::from([5e6]),
        };
        <SensorNoise as Hooks<(), 1>>::sense(&mut n, 0, 0.0, &mut y);
        let counts = y.q[0] / SensorNoise::ENCODER_16_BIT_RAD;
        assert!((counts - counts.round()).abs() < 1e-9);
        assert!((y.q[0] - 1.0).abs() <= SensorNoise::ENCODER_16_BIT_RAD / 2.0);
        assert_eq!(y.dq[0], 0.3);
        assert!(y.p1[0] != 5e6 && (y.p1[0] - 5e6).abs() < 0.5e6);
    }

    #[test]
    fn faults_apply_only_inside_their_window() {
        let f = Faults {
            faults: vec![
                TimedFault {
                    fault: Fault::SensorValue {
                        channel: Channel::P2,
                        joint: 1,
                        value: f64::NAN,
                    },
                    start_s: 1.0,
                    end_s: 2.0,
                },
                TimedFault {
                    fault: Fault::TorquePulse {
                        joint: 0,
                        torque_nm: 50.0,
                    },
                    start_s: 1.5,
                    end_s: 1.6,
                },
                TimedFault {
                    fault: Fault::ValveStuck { joint: 9, u_v: 1.0 }, // no such joint: ignored
                    start_s: 0.0,
                    end_s: 9.0,
                },
            ],
        };
        let y0 = Measurement::<f64, 2> {
            q: SVector::zeros(),
            dq: SVector::zeros(),
            p1: SVector::repeat(1.0),
            p2: SVector::repeat(1.0),
        };
        let (mut a, mut b) = (y0, y0);
        f.sense(0.5, &mut a);
        f.sense(1.0, &mut b);
        assert_eq!(a, y0);
        assert!(b.p2[1].is_nan() && b.p2[0] == 1.0);
        assert_eq!(f.torque::<2>(1.55)[0], 50.0);
        assert_eq!(f.torque::<2>(1.6)[0], 0.0);
        let mut u = SVector::<f64, 2>::repeat(3.0);
        f.actuate(1.0, &mut u);
        assert_eq!(u, SVector::<f64, 2>::repeat(3.0));
    }
}
