//! The signals that cross the controller's boundary: what it measures, what
//! it is asked to track, and what it commands and reports.
//!
//! | symbol | field | meaning | unit |
//! |---|---|---|---|
//! | q, q̇ | `q`, `dq` | joint angles and rates | rad, rad/s |
//! | P1, P2 | `p1`, `p2` | chamber pressures (1 = the side that extends / turns positive) | Pa |
//! | x1d … x⃛1d | `Reference::{q, dq, ddq, dddq}` | desired trajectory and its first three derivatives (Assumption 2) | rad, rad/s, rad/s², rad/s³ |
//! | u | `Command::u` | servo-valve command | V |
//!
//! [`Diagnostics`] (with its [`Flags`]) is the telemetry of the PPF-RISE-NN
//! law and its baselines ([`crate::BacksteppingController`]); other laws
//! report their own type through [`crate::Controller::Telemetry`].

use crate::real::Real;
use crate::supervisor::LatchReason;
use nalgebra::SVector;

/// One sample of the sensors, in SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement<T: Real, const N: usize> {
    /// Joint angles q (rad).
    pub q: SVector<T, N>,
    /// Joint rates q̇ (rad/s).
    pub dq: SVector<T, N>,
    /// Pressure of chamber 1 of each actuator (Pa).
    pub p1: SVector<T, N>,
    /// Pressure of chamber 2 of each actuator (Pa).
    pub p2: SVector<T, N>,
}

impl<T: Real, const N: usize> Measurement<T, N> {
    /// `true` if every number of the sample is finite.
    ///
    /// ```
    /// use hydro_core::{na::Vector2, Measurement};
    /// let mut m = Measurement { q: Vector2::new(1.0, 0.1), dq: Vector2::zeros(),
    ///                           p1: Vector2::repeat(5e6), p2: Vector2::repeat(5e6) };
    /// assert!(m.is_finite());
    /// m.p2[1] = f64::NAN;
    /// assert!(!m.is_finite());
    /// ```
    pub fn is_finite(&self) -> bool {
        finite_sum(&[&self.q, &self.dq, &self.p1, &self.p2])
    }
}

/// The desired trajectory x1d at one instant with its first three time
/// derivatives (the third is needed by α̇2, SPEC.md 2.6).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reference<T: Real, const N: usize> {
    /// Desired angles x1d (rad).
    pub q: SVector<T, N>,
    /// First derivative ẋ1d (rad/s).
    pub dq: SVector<T, N>,
    /// Second derivative ẍ1d (rad/s²).
    pub ddq: SVector<T, N>,
    /// Third derivative x⃛1d (rad/s³).
    pub dddq: SVector<T, N>,
}

impl<T: Real, const N: usize> Reference<T, N> {
    /// A constant set-point (all derivatives zero).
    ///
    /// ```
    /// use hydro_core::{na::Vector2, Reference};
    /// let r = Reference::constant(Vector2::new(1.0_f64, 0.2));
    /// assert_eq!(r.ddq.norm(), 0.0);
    /// ```
    pub fn constant(q: SVector<T, N>) -> Self {
        Self {
            q,
            dq: SVector::zeros(),
            ddq: SVector::zeros(),
            dddq: SVector::zeros(),
        }
    }

    /// `true` if every number is finite.
    pub fn is_finite(&self) -> bool {
        finite_sum(&[&self.q, &self.dq, &self.ddq, &self.dddq])
    }
}

bitflags::bitflags! {
    /// Whole-controller conditions of one control step (see [`Flags`]).
    /// Empty in normal operation.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
    #[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
    #[cfg_attr(feature = "serde", serde(transparent))]
    pub struct StepFlags: u16 {
        /// A measurement, the reference, `t` or a supplied acceleration was
        /// not finite: the command is 0 V on every joint and no state
        /// advanced.
        const NONFINITE_INPUT = 1 << 0;
        /// `dt` was not finite, negative, or above
        /// [`MAX_DT_S`](crate::backstepping::MAX_DT_S): the command is 0 V on
        /// every joint and no state advanced (one forward-Euler advance over
        /// an absurd `dt` would poison the integrals and weights).
        const BAD_DT = 1 << 1;
        /// `t` was negative, or earlier than the `t` of the previous update
        /// on this state, or equal to it while `t + dt/2` is still
        /// distinguishable from `t`: two loops driving one state, or a new
        /// run on an old state without
        /// [`reset`](crate::ControllerState::reset). The command is 0 V on
        /// every joint and no state advanced (the supervisor counts it as an
        /// input fault). A clock whose resolution is used up (an f32 `t` at
        /// 10 kHz after about 17 min, when ulp(t) > dt/2) repeats values
        /// legitimately and is not flagged; two loops on such a clock cannot
        /// be told apart from one.
        const BAD_TIME = 1 << 2;
        /// The inputs were finite but an intermediate value overflowed: the
        /// command is 0 V on every joint and no state advanced.
        const NONFINITE_INTERNAL = 1 << 3;
        /// A pressure reading lay farther than P_s − P_r outside [P_r, P_s]
        /// (a sensor fault): the command is 0 V on every joint and no state
        /// advanced.
        const IMPLAUSIBLE_INPUT = 1 << 4;
        /// The nominal mass matrix M0(q) was not positive definite; the
        /// acceleration estimate of α̇2 used q̈̂ = 0 for this step.
        const MODEL_SINGULAR = 1 << 5;
        /// The estimator is `Measured` but the step was a plain `update`
        /// without an acceleration: α̇2 used the nominal model's instead.
        const ACCELERATION_MISSING = 1 << 6;
        /// Remark 1 failed at the first update: the initial error lay
        /// outside the envelope (the run continues under the edge policy).
        const REMARK1_VIOLATED = 1 << 7;
        /// The flags whose command is the safe command (0 V).
        const SAFE_COMMAND = Self::NONFINITE_INPUT.bits()
            | Self::BAD_DT.bits()
            | Self::BAD_TIME.bits()
            | Self::NONFINITE_INTERNAL.bits()
            | Self::IMPLAUSIBLE_INPUT.bits();
    }
}

bitflags::bitflags! {
    /// Per-joint conditions of one control step (see [`Flags`]). Empty in
    /// normal operation.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
    #[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
    #[cfg_attr(feature = "serde", serde(transparent))]
    pub struct JointFlags: u8 {
        /// The error lay at or outside the envelope (17). With the clamp
        /// edge policy λ was clamped by ε (SPEC.md 2.6) and the joint's
        /// integrals and weights were held for the step; with the relaxed
        /// barrier (the default) the law acted as usual. Never set by the
        /// identity transform (the baselines).
        const ENVELOPE_VIOLATED = 1 << 0;
        /// |λ| lay beyond the relaxed barrier's threshold (1 − m) δ, where
        /// (20) is continued (see [`crate::ppc`]).
        const EDGE_RELAXED = 1 << 1;
        /// The valve command was clipped to the configured limit.
        const SATURATED = 1 << 2;
        /// A measured pressure lies outside `[P_r, P_s]` (the controller
        /// still runs; φ1's square roots are floored at 1 Pa).
        const PRESSURE_OUT_OF_RANGE = 1 << 3;
        /// For the sign of u the law chose, a square-root argument of R_i1 or
        /// R_i2 (13) was below the 1 Pa floor (a chamber at P_s or P_r in the
        /// direction the command pushes): the valve has lost (part of) its
        /// authority, φ1 is small and u likely saturates.
        const PHI1_FLOORED = 1 << 4;
        /// Advancing the RISE integrals over `dt` would have overflowed (an
        /// absurd `dt` or error): they and the joint's weights were held, so
        /// that the state stays finite and normal control resumes with sane
        /// inputs.
        const OVERFLOW_HELD = 1 << 5;
    }
}

impl StepFlags {
    /// `flag` if `on`, else empty (branch-free).
    pub const fn when(on: bool, flag: Self) -> Self {
        Self::from_bits_retain(flag.bits() * on as u16)
    }
}

impl JointFlags {
    /// `flag` if `on`, else empty (branch-free).
    pub const fn when(on: bool, flag: Self) -> Self {
        Self::from_bits_retain(flag.bits() * on as u8)
    }
}

/// What went wrong (or was limited) during one control step of the
/// PPF-RISE-NN law and its baselines: bit flags for the whole step, bit
/// flags per joint, and the supervisor's latch. Everything is empty in
/// normal operation.
///
/// ```
/// use hydro_core::{Flags, JointFlags, StepFlags};
/// let mut f = Flags::<2>::default();
/// assert!(f.is_nominal());
/// f.joint[1] |= JointFlags::SATURATED;
/// assert!(f.saturated(1) && !f.saturated(0) && !f.is_nominal());
/// f.step |= StepFlags::BAD_DT;
/// assert!(f.is_safe_command());
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct Flags<const N: usize> {
    /// Conditions of the whole step.
    pub step: StepFlags,
    /// Conditions of each joint.
    #[cfg_attr(feature = "serde", serde(with = "serde_big_array::BigArray"))]
    pub joint: [JointFlags; N],
    /// The supervisor has latched the safe stop, and why (see
    /// [`crate::supervisor`]); stays until the state is reset.
    pub latched: Option<LatchReason>,
}

impl<const N: usize> Default for Flags<N> {
    fn default() -> Self {
        Self {
            step: StepFlags::empty(),
            joint: [JointFlags::empty(); N],
            latched: None,
        }
    }
}

impl<const N: usize> Flags<N> {
    /// `true` if the step produced its command by the normal law on every
    /// joint: nothing clamped, held, saturated or replaced.
    pub fn is_nominal(&self) -> bool {
        self.step.is_empty() && self.latched.is_none() && self.joint.iter().all(|j| j.is_empty())
    }

    /// `true` if the command was replaced by the safe command (0 V) of a
    /// non-finite or implausible input, a bad `dt` or `t`, or a non-finite
    /// intermediate ([`StepFlags::SAFE_COMMAND`]).
    pub fn is_safe_command(&self) -> bool {
        self.step.intersects(StepFlags::SAFE_COMMAND)
    }

    /// Whether joint `i` has `flag` (`false` for a joint out of range).
    pub fn has(&self, i: usize, flag: JointFlags) -> bool {
        self.joint.get(i).is_some_and(|j| j.contains(flag))
    }

    /// Whether some joint has `flag`.
    pub fn any_joint(&self, flag: JointFlags) -> bool {
        self.joint.iter().any(|j| j.contains(flag))
    }

    /// Whether joint `i`'s command was clipped ([`JointFlags::SATURATED`]).
    pub fn saturated(&self, i: usize) -> bool {
        self.has(i, JointFlags::SATURATED)
    }
}

/// Everything the controller computed on one step, for plots and firmware
/// telemetry. After a safe-command step the signal fields hold zeros.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct Diagnostics<T: Real, const N: usize> {
    /// Performance function μ(t) (16); 1 for the identity transform.
    pub mu: T,
    /// Tracking error e = x1 − x1d (15) (rad).
    pub e: SVector<T, N>,
    /// Transformed error z1 (20) (e itself for the identity transform).
    pub z1: SVector<T, N>,
    /// Filtered error z2 = ż1 + k1 z1 (24).
    pub z2: SVector<T, N>,
    /// Actuator-force error z3 = x3 − α2 (24) (N for cylinders, N·m for rotary).
    pub z3: SVector<T, N>,
    /// The diagonal of ρ (21) (1/rad); ones for the identity transform.
    pub rho: SVector<T, N>,
    /// Network output Δ̂d (29) (N·m); zero without the network.
    pub delta_hat: SVector<T, N>,
    /// Load force x3 = A1 P1 − A2 P2 from the measured pressures (13).
    pub x3: SVector<T, N>,
    /// Virtual control α2 (33).
    pub alpha2: SVector<T, N>,
    /// Its time derivative α̇2 (SPEC.md 2.6).
    pub alpha2_dot: SVector<T, N>,
    /// The joint acceleration q̈̂ that α̇2 was computed with (rad/s²): the
    /// configured estimate, or the supplied measurement (see
    /// [`crate::acceleration`]).
    pub ddq_hat: SVector<T, N>,
    /// ∂α̇2_i/∂q̈_i = −(ks_i + kr1_i)/J_ai: α̇2 is affine in the acceleration,
    /// so α̇2 at another acceleration a is `alpha2_dot + alpha2_dot_slope ⊙
    /// (a − ddq_hat)` (the error of the estimate, seen by (45)).
    pub alpha2_dot_slope: SVector<T, N>,
    /// First RISE integral ∫((ks + kr1) k2 z2 + β1 sign z2) of (33), before this step advanced it.
    pub rise1: SVector<T, N>,
    /// Second RISE integral ∫(kr2 k3 z3 + β2 sign z3) of (45), before this step advanced it.
    pub rise2: SVector<T, N>,
    /// Model-compensation part ua of (45) (V).
    pub u_a: SVector<T, N>,
    /// Feedback part us of (45) (V).
    pub u_s: SVector<T, N>,
    /// RISE part urise of (45) (V).
    pub u_rise: SVector<T, N>,
    /// The command before saturation, ua + urise + us (V).
    pub u_unsat: SVector<T, N>,
    /// What went wrong or was limited.
    pub flags: Flags<N>,
}

impl<T: Real, const N: usize> Default for Diagnostics<T, N> {
    fn default() -> Self {
        let z = SVector::zeros();
        Self {
            mu: T::one(),
            e: z,
            z1: z,
            z2: z,
            z3: z,
            rho: SVector::repeat(T::one()),
            delta_hat: z,
            x3: z,
            alpha2: z,
            alpha2_dot: z,
            ddq_hat: z,
            alpha2_dot_slope: z,
            rise1: z,
            rise2: z,
            u_a: z,
            u_s: z,
            u_rise: z,
            u_unsat: z,
            flags: Flags::default(),
        }
    }
}

/// The output of one control step: the command and the law's telemetry
/// `D` ([`Controller::Telemetry`](crate::Controller::Telemetry)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command<T: Real, const N: usize, D> {
    /// Valve command u (V), always finite and within the configured limit.
    pub u: SVector<T, N>,
    /// What the controller computed and what happened on this step.
    pub telemetry: D,
}

/// `true` if every element is finite.
pub(crate) fn all_finite<T: Real, const N: usize>(v: &SVector<T, N>) -> bool {
    finite_sum(&[v])
}

/// `true` if every element of every vector is finite, without a branch per
/// element: x·0 is ±0 for a finite x and NaN for ±∞ and NaN (IEEE 754, no
/// rounding), so the sum of the x·0 is ±0 exactly when all are finite, and
/// NaN otherwise (one multiply-add per element).
#[inline(always)]
fn finite_sum<T: Real, const N: usize, const K: usize>(vs: &[&SVector<T, N>; K]) -> bool {
    let zero = T::zero();
    let mut sum = zero;
    for v in vs {
        for &x in v.as_slice() {
            sum += x * zero;
        }
    }
    sum == zero
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::vec::Vec;

    /// The branch-free finiteness test agrees with `is_finite` element by
    /// element: every position, NaN and both infinities, next to the largest
    /// finite values and signed zeros (whose sum must not overflow).
    #[test]
    fn finite_sum_flags_every_nonfinite_element() {
        use nalgebra::Vector3;
        let base = Vector3::new(f32::MAX, -0.0, -f32::MAX);
        assert!(finite_sum(&[&base, &base]));
        assert!(all_finite(&Vector3::new(f64::MAX, f64::MIN_POSITIVE, -0.0)));
        for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            for k in 0..6 {
                let (mut a, mut b) = (base, base);
                if k < 3 {
                    a[k] = bad;
                } else {
                    b[k - 3] = bad;
                }
                assert!(!finite_sum(&[&a, &b]), "{bad} at {k}");
            }
        }
    }

    /// Naming the raised flags (the fault table, Python) yields each single
    /// bit once, in declaration order, never the composite SAFE_COMMAND.
    #[test]
    fn iter_names_yields_single_bits_only() {
        let all: Vec<&str> = StepFlags::all().iter_names().map(|(n, _)| n).collect();
        assert_eq!(
            all,
            [
                "NONFINITE_INPUT",
                "BAD_DT",
                "BAD_TIME",
                "NONFINITE_INTERNAL",
                "IMPLAUSIBLE_INPUT",
                "MODEL_SINGULAR",
                "ACCELERATION_MISSING",
                "REMARK1_VIOLATED",
            ]
        );
        let safe: Vec<&str> = StepFlags::SAFE_COMMAND
            .iter_names()
            .map(|(n, _)| n)
            .collect();
        assert!(
            !safe.contains(&"SAFE_COMMAND") && !safe.is_empty(),
            "{safe:?}"
        );
        let joint: Vec<&str> = JointFlags::all().iter_names().map(|(n, _)| n).collect();
        assert_eq!(joint.len(), 6, "{joint:?}");
    }
}
