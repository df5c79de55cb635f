//! The joint-acceleration estimate inside α̇2 (SPEC.md 2.6).
//!
//! α̇2, the time derivative of the virtual control (33), depends on the
//! joint acceleration q̈ through z̈1 (21) and ż2 (24); q̈ is not measured, so
//! the controller differentiates α2 exactly along an estimate q̈̂ of it. The
//! estimate enters α̇2 linearly, with slope ∂α̇2_i/∂q̈_i = −(ks_i + kr1_i)/J_ai
//! ([`Diagnostics::alpha2_dot_slope`](crate::Diagnostics::alpha2_dot_slope)),
//! so its error reaches the force loop of (45) multiplied by that slope.
//!
//! | [`AccelerationEstimator`] | q̈̂ | state |
//! |---|---|---|
//! | `Nominal` | a0 = M0⁻¹(q) (Ja x3 − C0 q̇ − G0 − Tf0(q̇)) | none |
//! | `Desired` | ẍ1d | none |
//! | `NominalNetwork` | M0⁻¹(q) (Ja x3 − C0 q̇ − G0 − Tf0(q̇) + Δ̂d⁻) | Δ̂d⁻ |
//! | `Observer` | a0 + d̂,  d̂ = ℓ (q̇ − v̂),  v̂ advanced by T_s q̈̂ | v̂, d̂ |
//! | `Measured` | q̈ supplied by the caller | none |
//!
//! | symbol | meaning | unit |
//! |---|---|---|
//! | a0 | the nominal model's acceleration under the measured load force | rad/s² |
//! | Δ̂d⁻ | the network output (29) of the previous step | N·m |
//! | ℓ_i | the observer's bandwidth on joint i | rad/s |
//! | v̂ | the observer's prediction of q̇ at the next sample | rad/s |
//! | d̂ | the estimated acceleration the nominal model misses, q̈ − a0 | rad/s² |
//!
//! # The observer
//! A first-order disturbance observer on the velocity channel of the
//! nominal model [Ohnishi, 1996]: with d = q̈ − a0 (what M0, C0, G0, Tf0
//! and τ1 leave out, in acceleration units),
//!
//! ```text
//! d̂ = ℓ (q̇ − v̂),   v̂̇ = a0 + d̂   ⇒   ḋ̂ = ℓ (d − d̂),
//! ```
//!
//! a first-order low-pass of d with time constant 1/ℓ, driven only by the
//! measured q̇ and x3. Sampled at T_s (forward Euler: v̂ ← v̂ + T_s q̈̂), the
//! error of d̂ has the pole 1 − ℓ T_s; the gain used is ℓ_eff = ℓ / max(1,
//! ℓ T_s), so that ℓ_eff T_s ≤ 1 and the pole stays in [0, 1) whatever the
//! sample period (at ℓ T_s = 1 the estimate is the backward difference of
//! q̇ minus a0). The observer is re-primed, keeping its last d̂, whenever a
//! call does not follow the previous one by its `dt` (a skipped sample, a
//! safe-command step or a restarted clock): v̂ = q̇ − d̂/ℓ_eff, so that d̂ is
//! continuous across the gap (an implausible pressure reading is such a
//! step: its command is the safe one and nothing advances).
//!
//! Every estimator is exact for α̇2 in the sense of SPEC.md 2.6: α̇2 is the
//! derivative of α2 along the motion that has q̈ = q̈̂ (the α̇2 tests check
//! each mode against a finite difference of α2).

// The estimators index their per-joint bandwidths and observer states by
// joint 0..N: in range by construction.
#![allow(clippy::indexing_slicing)]

use crate::error::{check, ConfigError};
use crate::real::Real;
use nalgebra::SVector;

/// Where α̇2 takes the joint acceleration from (see the module docs).
///
/// ```
/// use hydro_core::{acceleration::AccelerationEstimator, na::Vector2};
/// let obs = AccelerationEstimator::Observer { bandwidth_rad_s: Vector2::new(300.0, 300.0) };
/// assert_eq!(obs.name(), "observer");
/// assert!(obs.validate().is_ok());
/// let bad = AccelerationEstimator::Observer { bandwidth_rad_s: Vector2::new(300.0, 0.0) };
/// assert_eq!(bad.validate().unwrap_err().field(), "acceleration.observer.bandwidth_rad_s");
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(rename_all = "kebab-case", deny_unknown_fields)
)]
pub enum AccelerationEstimator<T: Real, const N: usize> {
    /// a0 = M0⁻¹(q) (Ja x3 − C0 q̇ − G0 − Tf0(q̇)): the nominal model under
    /// the measured load force (the first version's estimate). It leaves out
    /// τ1 and whatever the nominal model gets wrong.
    Nominal,
    /// The desired acceleration ẍ1d: exact only while the arm tracks.
    Desired,
    /// The nominal model with the network's estimate of the lumped
    /// uncertainty (28) added to the torque, Δ̂d of the previous step.
    NominalNetwork,
    /// The nominal model corrected by a first-order disturbance observer of
    /// bandwidth ℓ_i per joint (rad/s), driven by the measured q̇ and x3.
    Observer {
        /// ℓ_i (rad/s), positive; the per-step gain is capped at ℓ T_s ≤ 1.
        bandwidth_rad_s: SVector<T, N>,
    },
    /// A measured acceleration, supplied through
    /// [`Controller::update_with_acceleration`](crate::Controller::update_with_acceleration)
    /// (an accelerometer; in simulation, the plant's true q̈, an oracle).
    /// A plain `update` then falls back to `Nominal` and raises
    /// [`StepFlags::ACCELERATION_MISSING`](crate::StepFlags::ACCELERATION_MISSING).
    Measured,
}

/// The default observer bandwidth ℓ (rad/s).
pub const DEFAULT_BANDWIDTH_RAD_S: f64 = 300.0;

impl<T: Real, const N: usize> Default for AccelerationEstimator<T, N> {
    /// The observer with ℓ = [`DEFAULT_BANDWIDTH_RAD_S`] on every joint.
    fn default() -> Self {
        AccelerationEstimator::Observer {
            bandwidth_rad_s: SVector::repeat(crate::real::c(DEFAULT_BANDWIDTH_RAD_S)),
        }
    }
}

impl<T: Real, const N: usize> AccelerationEstimator<T, N> {
    /// The name used in scenario files: `nominal`, `desired`,
    /// `nominal-network`, `observer`, `measured`.
    pub fn name(&self) -> &'static str {
        match self {
            AccelerationEstimator::Nominal => "nominal",
            AccelerationEstimator::Desired => "desired",
            AccelerationEstimator::NominalNetwork => "nominal-network",
            AccelerationEstimator::Observer { .. } => "observer",
            AccelerationEstimator::Measured => "measured",
        }
    }

    /// Checks the observer's bandwidths are finite and positive.
    ///
    /// # Errors
    /// `NonFinite` or `NonPositive("acceleration.observer.bandwidth_rad_s")`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        match self {
            AccelerationEstimator::Observer { bandwidth_rad_s } => {
                check::all_positive(bandwidth_rad_s, "acceleration.observer.bandwidth_rad_s")
            }
            _ => Ok(()),
        }
    }
}

/// The estimator's own state (part of the controller's state).
///
/// ```
/// let s = hydro_core::acceleration::AccelerationState::<f64, 2>::default();
/// assert!(!s.primed && s.d_hat.iter().all(|&d| d == 0.0));
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct AccelerationState<T: Real, const N: usize> {
    /// Observer: v̂, the prediction of q̇ at time `t_next` (rad/s).
    pub v_hat: SVector<T, N>,
    /// Observer: the last d̂ (rad/s²); `NominalNetwork`: the last Δ̂d (N·m).
    pub d_hat: SVector<T, N>,
    /// Observer: the time v̂ predicts (s).
    pub t_next: T,
    /// Observer: whether v̂ holds a prediction for the next call.
    pub primed: bool,
}

impl<T: Real, const N: usize> Default for AccelerationState<T, N> {
    fn default() -> Self {
        Self {
            v_hat: SVector::zeros(),
            d_hat: SVector::zeros(),
            t_next: T::zero(),
            primed: false,
        }
    }
}

/// ℓ_eff = ℓ / max(1, ℓ T_s): the bandwidth with ℓ_eff T_s ≤ 1.
#[inline]
fn effective_bandwidth<T: Real>(l: T, dt: T) -> T {
    let ldt = l * dt;
    if ldt > T::one() {
        T::one() / dt
    } else {
        l
    }
}

/// The observer's d̂ at this call (time `t`, measured rate `dq`, period `dt`):
/// ℓ_eff (q̇ − v̂) if the state predicts this instant, else the last d̂.
pub(crate) fn observer_disturbance<T: Real, const N: usize>(
    bandwidth: &SVector<T, N>,
    s: &AccelerationState<T, N>,
    dq: &SVector<T, N>,
    t: T,
    dt: T,
) -> SVector<T, N> {
    // A call that does not follow the previous one by its period (a gap, a
    // repeated or restarted clock) re-primes the observer: half a period of
    // slack absorbs the rounding of t_k = k T_s, and a few roundings of t
    // itself the spacing of large times (in f32 one ulp of t reaches
    // T_s/2 = 50 µs at t ≈ 800 s).
    let half: T = crate::real::c(0.5);
    let ulps: T = crate::real::c(4.0);
    let slack = half * dt + ulps * T::default_epsilon() * (t.abs() + s.t_next.abs());
    let on_time = s.primed && (t - s.t_next).abs() <= slack;
    if !on_time {
        return s.d_hat;
    }
    SVector::from_fn(|i, _| effective_bandwidth(bandwidth[i], dt) * (dq[i] - s.v_hat[i]))
}

/// Advances the observer over `dt` after a step that used `d_hat` and the
/// estimate `ddq_hat`: v̂ ← (q̇ − d̂/ℓ_eff) + dt q̈̂, which is v̂ + dt q̈̂ on a
/// primed step and re-primes it otherwise.
pub(crate) fn observer_advance<T: Real, const N: usize>(
    bandwidth: &SVector<T, N>,
    s: &mut AccelerationState<T, N>,
    dq: &SVector<T, N>,
    d_hat: &SVector<T, N>,
    ddq_hat: &SVector<T, N>,
    t: T,
    dt: T,
) {
    for i in 0..N {
        let l = effective_bandwidth(bandwidth[i], dt);
        s.v_hat[i] = dq[i] - d_hat[i] / l + dt * ddq_hat[i];
    }
    s.d_hat = *d_hat;
    s.t_next = t + dt;
    s.primed = true;
    // A prediction that overflowed (an absurd dt, say) is no prediction: the
    // next call re-primes from its measurement instead of carrying ±∞.
    if !(s.v_hat.iter().all(|v| v.is_finite()) && s.t_next.is_finite()) {
        *s = AccelerationState {
            d_hat: if d_hat.iter().all(|d| d.is_finite()) {
                *d_hat
            } else {
                SVector::zeros()
            },
            ..AccelerationState::default()
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector1;

    /// On q̇ = sin t with a0 = 0 (the whole acceleration is "disturbance"),
    /// d̂ follows cos t with the lag of a first-order filter of bandwidth ℓ:
    /// amplitude 1/√(1 + 1/ℓ²), phase −atan(1/ℓ), to the discretisation's
    /// O(T_s) error.
    #[test]
    fn observer_is_a_first_order_filter_of_the_missing_acceleration() {
        let l = 50.0;
        let bw = Vector1::new(l);
        let dt = 1e-4;
        let mut s = AccelerationState::<f64, 1>::default();
        let mut worst: f64 = 0.0;
        for k in 0..200_000 {
            let t = k as f64 * dt;
            let dq = Vector1::new(t.sin());
            let d = observer_disturbance(&bw, &s, &dq, t, dt);
            let ddq_hat = d; // a0 = 0
            observer_advance(&bw, &mut s, &dq, &d, &ddq_hat, t, dt);
            if t > 1.0 {
                // H(jω) = ℓ/(jω + ℓ) at ω = 1 applied to cos t.
                let (gain, phase) = (l / (1.0 + l * l).sqrt(), -(1.0 / l).atan());
                let want = gain * (t + phase).cos();
                worst = worst.max((d[0] - want).abs());
            }
        }
        // The discrete filter's own error is about ℓ T_s / 2 of the signal
        // (a half-sample delay of the backward difference): 2.5e-3 here.
        assert!(
            worst < 5e-3,
            "worst deviation from the continuous filter {worst:e}"
        );
    }

    /// ℓ T_s > 1 is capped: the estimate is then the backward difference of
    /// q̇ (deadbeat), never an unstable filter.
    #[test]
    fn observer_gain_is_capped_at_one_per_sample() {
        let bw = Vector1::new(1e9);
        let dt = 1e-3;
        let mut s = AccelerationState::<f64, 1>::default();
        let mut last = 0.0;
        for k in 0..2000 {
            let t = k as f64 * dt;
            let dq = Vector1::new(2.0 * t); // q̈ = 2
            let d = observer_disturbance(&bw, &s, &dq, t, dt);
            observer_advance(&bw, &mut s, &dq, &d, &d, t, dt);
            last = d[0];
            assert!(
                d[0].is_finite() && d[0].abs() <= 2.0 + 1e-9,
                "step {k}: {}",
                d[0]
            );
        }
        assert!((last - 2.0).abs() < 1e-9, "{last}");
    }

    /// In f32 the observer keeps tracking with t = k T_s far into a long run,
    /// where one ulp of t exceeds T_s/2: on a ramp q̇ = 2 (t − t0) with a0 = 0
    /// its d̂ settles at q̈ = 2 (with the first version's dt/2 test it held a
    /// stale d̂ on most steps there).
    #[test]
    fn observer_keeps_tracking_in_f32_late_in_a_run() {
        let bw = Vector1::new(300.0f32);
        let dt = 1e-4f32;
        let mut s = AccelerationState::<f32, 1>::default();
        let start = 20_000_000u32; // t = 2000 s
        let (mut at_1000, mut last) = (0.0, 0.0);
        let mut dq = 0.0f32;
        for k in 0..2000u32 {
            let t = (start + k) as f32 * dt;
            // q̈ = 2, then −3 from the 1000th step on.
            dq += if k < 1000 { 2.0 } else { -3.0 } * dt;
            let d = observer_disturbance(&bw, &s, &Vector1::new(dq), t, dt);
            observer_advance(&bw, &mut s, &Vector1::new(dq), &d, &d, t, dt);
            if k == 999 {
                at_1000 = d[0];
            }
            last = d[0];
        }
        assert!(
            (at_1000 - 2.0).abs() < 0.05,
            "d̂ = {at_1000} after the first ramp"
        );
        assert!((last + 3.0).abs() < 0.05, "d̂ = {last} after the second");
        // A rate that zigzags every sample: an on-time step always changes
        // d̂, a held one repeats it.
        let mut held = 0;
        let mut prev = f32::NAN;
        for k in 0..2000u32 {
            let t = (start + 5000 + k) as f32 * dt;
            let dq = Vector1::new(if k % 2 == 0 { 0.0 } else { 0.01 });
            let d = observer_disturbance(&bw, &s, &dq, t, dt);
            observer_advance(&bw, &mut s, &dq, &d, &d, t, dt);
            held += usize::from(d[0] == prev);
            prev = d[0];
        }
        assert_eq!(held, 0, "held a stale d̂ on {held} of 2000 steps");
    }

    /// A gap re-primes the observer without a jump of d̂.
    #[test]
    fn a_gap_keeps_the_last_estimate() {
        let bw = Vector1::new(100.0);
        let dt = 1e-3;
        let mut s = AccelerationState::<f64, 1>::default();
        for k in 0..1000 {
            let t = k as f64 * dt;
            let dq = Vector1::new(3.0 * t);
            let d = observer_disturbance(&bw, &s, &dq, t, dt);
            observer_advance(&bw, &mut s, &dq, &d, &d, t, dt);
        }
        let before = s.d_hat[0];
        assert!((before - 3.0).abs() < 1e-6, "{before}");
        // 50 samples later, q̇ has moved by 0.15 rad/s: a stale v̂ would give
        // d̂ = ℓ · 0.15 = 15; the re-primed observer keeps 3.
        let t = 1.05;
        let d = observer_disturbance(&bw, &s, &Vector1::new(3.0 * t), t, dt);
        assert_eq!(d[0], before);
    }
}
