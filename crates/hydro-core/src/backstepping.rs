//! The backstepping controller of the paper: virtual control (33), actual
//! control (45), with the PPF, the RBF network and the two RISE terms as
//! parts (paper Section III, SPEC.md 2.2–2.8).
//!
//! One controller with two switches gives the paper's three controllers
//! (SPEC.md 2.8):
//!
//! | [`Variant`] | error transform | compensator |
//! |---|---|---|
//! | PPF-RISE-NN | PPF (20)–(21) | RBF network (29) |
//! | RISE-NN | identity (z1 = e, ρ = I) | RBF network |
//! | RISE | identity | none (Δ̂d = 0) |
//!
//! | symbol | meaning | unit |
//! |---|---|---|
//! | z2 = ż1 + k1 z1 | filtered error (24) | 1/s (PPF), rad/s (identity) |
//! | z3 = x3 − α2 | force error (24) | N (N·m rotary) |
//! | Fn = −ρ (M0 ẍ1d + C0 ẋ1d + G0 + Tf0) | nominal compensation (27) | ρ·N·m |
//! | α2 = ρ⁻¹ Ja⁻¹ (α2a + α2s1 + α2s2) | virtual control (33) | N |
//! | u = ua + urise + us | valve command (45) | V |
//! | k1, k2, k3, kr2 | rates | 1/s |
//! | ks, kr1, β1 | torque-level gains (under the PPF per unit of ρ, 1/rad) | N·m·s, N·m·s, N·m/s |
//! | β2 | force-level sign gain | N/s² (N·m/s² rotary) |
//!
//! # Sampling
//! At each call the command is computed from the current measurement and
//! state; then the two RISE integrals and the weights Ŵ advance over `dt`
//! by forward Euler (the reference behaviour of SPEC.md 2.6), and Ŵ is
//! clamped into [W_min, W_max].
//!
//! # α̇2
//! α̇2 is the exact time derivative of (33) (SPEC.md 2.6): by the chain
//! rule through μ(t), ρ(e, t), Ja(q), the reference up to x⃛1d, Ŵ̇ of (34)
//! and the RISE integrand, with q̈ replaced by the configured estimate
//! ([`ControllerConfig::acceleration`], see [`crate::acceleration`]; a
//! measured q̈ through `update_with_acceleration`). α̇2 is affine in that
//! estimate with slope ∂α̇2_i/∂q̈_i = −(ks_i + kr1_i)/J_ai, reported in
//! [`Diagnostics::alpha2_dot_slope`] with the estimate itself
//! ([`Diagnostics::ddq_hat`]). It is exact along the law's own integrator
//! dynamics, inside and beyond the relaxed barrier's threshold; on a
//! saturated joint the back-calculation adds z3/T to the rate of α2 and
//! holds the weights, which α̇2 (computed before the saturation is known)
//! does not include.
//!
//! # Fault policy (not in the paper)
//! The law itself is (33) and (45) as above; four parts around it decide
//! what happens at the edge and under faults. Rationale and measurements:
//! `docs/edge-safety.md`.
//!
//! - **Non-finite input** (measurement, reference, `t`, a supplied
//!   acceleration): u = 0 V on every joint (the valve closes and the
//!   actuators hold their load up to leakage), no state advances,
//!   z2(0)/z3(0) are not latched, `StepFlags::NONFINITE_INPUT`. The same for a
//!   `dt` that is not finite, negative or above [`MAX_DT_S`]
//!   (`StepFlags::BAD_DT`), and for a `t` that is negative or not later than the
//!   previous update's on this state (`StepFlags::BAD_TIME`: two loops driving
//!   one state, or a new run without [`ControllerState::reset`]). A
//!   non-finite intermediate from finite inputs (overflow from absurd
//!   magnitudes) is treated the same way (`StepFlags::NONFINITE_INTERNAL`).
//! - **The envelope's edge** is the transform's [`EdgePolicy`]
//!   ([`crate::ppc`]). Relaxed (default): beyond |λ| = (1 − m) δ, (20) is
//!   continued as a C² function of bounded slope, so ρ stays finite and the
//!   law acts unchanged (`JointFlags::EDGE_RELAXED`; `JointFlags::ENVELOPE_VIOLATED`
//!   where the error is outside (17)). Clamp (SPEC.md 2.6): λ is clamped by
//!   ε and the joint's integrals and weights are held while outside.
//! - **Valve saturation**: u is clipped to ±`valve_limit_v`
//!   (`JointFlags::SATURATED`) and the [`AntiWindup`] acts on that joint: with
//!   back-calculation (default) the two RISE integrands get the terms of
//!   `windup_excess`: the second integral is driven so that the excess
//!   decays with T_aw, the first so that α2 follows the force the
//!   saturated actuator delivers; the weights are held. With `Hold`, all
//!   three are held.
//! - **The supervisor** ([`crate::supervisor`], on by default) latches a
//!   safe stop when the envelope cannot be regained; the latching step and
//!   every step after it return the safe mode's command, no state of the
//!   law advances, and `flags.latched` names the criterion, until
//!   [`ControllerState::reset`].
//! - **Implausible input**: a pressure farther than P_s − P_r outside
//!   [P_r, P_s] is no reading of any circuit (a sensor fault): the step is
//!   treated like a non-finite input (u = 0 V, no state advances,
//!   `StepFlags::IMPLAUSIBLE_INPUT`); through M0⁻¹ it would corrupt every joint's
//!   acceleration estimate.
//! - Pressures outside [P_r, P_s] are flagged (`JointFlags::PRESSURE_OUT_OF_RANGE`);
//!   φ1's square-root arguments are floored at 1 Pa so φ1 > 0 always, and a
//!   floored argument for the chosen sign of u is flagged
//!   (`JointFlags::PHI1_FLOORED`: a chamber at P_s or P_r, the valve short of
//!   authority in that direction; the command then usually saturates).
//! - An advance of the RISE integrals that would overflow (finite inputs but
//!   an absurd `dt`) is not committed: the joint's integrals and weights
//!   keep their value, `JointFlags::OVERFLOW_HELD`. The state therefore stays
//!   finite whatever the inputs, and normal control resumes as soon as they
//!   are sane.
//!
//! None of this changes a step that is inside the relaxed barrier's
//! threshold, unsaturated, with finite inputs and no latch: such a run is
//! the paper's law bit for bit
//! (`tests/faults.rs::edge_parts_change_nothing_inside_the_threshold`).
//!
//! The command is therefore always finite and within ±`valve_limit_v`: the
//! clamp maps NaN to the lower limit, and a non-finite intermediate replaces
//! the command by 0 V (proptest over arbitrary bit patterns of every input,
//! and the `update` fuzz target, check this).

// Indices here are joints 0..N into the fixed-size vectors of the gains,
// the state and the telemetry (the network's node indices stay in rbf.rs):
// in range by construction.
#![allow(clippy::indexing_slicing)]

use crate::acceleration::{self, AccelerationEstimator, AccelerationState};
use crate::control::Controller;
use crate::dynamics::ArmDynamics;
use crate::error::{check, ConfigError};
use crate::hydraulics::{Hydraulics, Kinematics};
use crate::ppc::{EdgePolicy, PpfConfig, PrescribedPerformance, Transformed};
use crate::rbf::{RbfConfig, RbfNetwork};
use crate::real::{c, clamp, Real};
use crate::rise::Rise;
use crate::signals::{
    all_finite, Command, Diagnostics, Flags, JointFlags, Measurement, Reference, StepFlags,
};
use crate::supervisor::{Latch, Observation, SupervisorConfig, SupervisorState, EXIT_CAPACITY};
use nalgebra::{SMatrix, SVector};

/// Floor of the square-root arguments of φ1 (SPEC.md 2.6), Pa.
pub const PRESSURE_FLOOR_PA: f64 = 1.0;

/// The largest `dt` (s) an update accepts (`StepFlags::BAD_DT` above it). The
/// paper samples at 1 ms, the shipped scenarios at 0.1 ms; a hydraulic servo
/// loop sampled slower than once a second is no sampled-data controller of
/// (8), and one forward-Euler advance of the RISE integrals over an absurd
/// `dt` (1e300) would carry them to magnitudes that overflow on the next
/// step. A limit rather than a gain-dependent bound: the scenario's own
/// validation bounds T_s against the gains (`docs/limits.md`).
pub const MAX_DT_S: f64 = 1.0;

/// The diagonal gains of (33) and (45).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct Gains<T: Real, const N: usize> {
    /// k1 (24), 1/s.
    pub k1: SVector<T, N>,
    /// k2 (24), 1/s.
    pub k2: SVector<T, N>,
    /// k3 (24), 1/s.
    pub k3: SVector<T, N>,
    /// ks (33), N·m·s.
    pub ks: SVector<T, N>,
    /// kr1 (33), N·m·s.
    pub kr1: SVector<T, N>,
    /// kr2 (45), 1/s.
    pub kr2: SVector<T, N>,
    /// β1 (33), N·m/s.
    pub beta1: SVector<T, N>,
    /// β2 (45), N/s² (N·m/s² for rotary).
    pub beta2: SVector<T, N>,
}

impl<T: Real> Gains<T, 2> {
    /// The paper's Section V gains, verbatim (SPEC.md 3).
    pub fn paper() -> Self {
        let v = |a: f64, b: f64| SVector::<T, 2>::new(c(a), c(b));
        Self {
            k1: v(5.0, 5.0),
            k2: v(10.0, 10.0),
            k3: v(20.0, 20.0),
            ks: v(1.0, 1.0),
            kr1: v(100.0, 100.0),
            kr2: v(8.0, 55.0),
            beta1: v(0.05, 0.01),
            beta2: v(0.1, 0.1),
        }
    }
}

impl<T: Real, const N: usize> Gains<T, N> {
    /// Checks every gain is finite and positive (the Theorem's assumptions).
    ///
    /// # Errors
    /// `NonFinite("gains.k1")`, `NonPositive("gains.beta2")`, ….
    pub fn validate(&self) -> Result<(), ConfigError> {
        check::all_positive(&self.k1, "gains.k1")?;
        check::all_positive(&self.k2, "gains.k2")?;
        check::all_positive(&self.k3, "gains.k3")?;
        check::all_positive(&self.ks, "gains.ks")?;
        check::all_positive(&self.kr1, "gains.kr1")?;
        check::all_positive(&self.kr2, "gains.kr2")?;
        check::all_positive(&self.beta1, "gains.beta1")?;
        check::all_positive(&self.beta2, "gains.beta2")
    }
}

/// The error transform switch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum ErrorTransform {
    /// The prescribed performance transform (20)–(21).
    Ppf,
    /// z1 = e, ρ = I (the baselines, SPEC.md 2.8).
    Identity,
}

/// The compensator switch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum Compensator {
    /// The RBF network (29) with the update law (34).
    Rbf,
    /// No network: Δ̂d = 0.
    None,
}

/// The paper's three controllers, as settings of the two switches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Variant {
    /// PPF + RBF network + RISE: the proposed controller.
    PpfRiseNn,
    /// RBF network + RISE, no PPF.
    RiseNn,
    /// RISE alone.
    Rise,
}

impl Variant {
    /// All three, in the paper's order.
    pub const ALL: [Variant; 3] = [Variant::PpfRiseNn, Variant::RiseNn, Variant::Rise];

    /// The command-line name: `ppf-rise-nn`, `rise-nn`, `rise`.
    ///
    /// ```
    /// use hydro_core::Variant;
    /// assert_eq!(Variant::RiseNn.name(), "rise-nn");
    /// assert_eq!(Variant::from_name("ppf-rise-nn"), Some(Variant::PpfRiseNn));
    /// ```
    pub fn name(self) -> &'static str {
        match self {
            Variant::PpfRiseNn => "ppf-rise-nn",
            Variant::RiseNn => "rise-nn",
            Variant::Rise => "rise",
        }
    }

    /// Parses a command-line name.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|v| v.name() == name)
    }

    /// The two switches of this variant.
    pub fn switches(self) -> (ErrorTransform, Compensator) {
        match self {
            Variant::PpfRiseNn => (ErrorTransform::Ppf, Compensator::Rbf),
            Variant::RiseNn => (ErrorTransform::Identity, Compensator::Rbf),
            Variant::Rise => (ErrorTransform::Identity, Compensator::None),
        }
    }
}

/// Everything the controller needs, in SI units (plain data).
///
/// `H` is the compile-time capacity of nodes per joint's network.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct ControllerConfig<T: Real, const N: usize, const H: usize> {
    /// Gains of (33) and (45).
    pub gains: Gains<T, N>,
    /// Error transform switch.
    pub transform: ErrorTransform,
    /// Compensator switch.
    pub compensator: Compensator,
    /// PPF parameters (validated only when `transform` is `Ppf`).
    pub ppf: PpfConfig<T, N>,
    /// Network layout and update law (validated only when `compensator` is `Rbf`).
    pub rbf: RbfConfig<T, N, H>,
    /// Nominal hydraulic parameters for φ1, φ2, φ3 and Ja.
    pub hydraulics: Hydraulics<T, N>,
    /// Valve command limit per joint (V): u ∈ [−limit, limit].
    pub valve_limit_v: SVector<T, N>,
    /// Where α̇2 takes the joint acceleration q̈ from (SPEC.md 2.6; see
    /// [`crate::acceleration`]).
    pub acceleration: AccelerationEstimator<T, N>,
    /// What a saturated valve does to the RISE integrals (not in the paper).
    pub anti_windup: AntiWindup<T>,
    /// The latched safe stop (not in the paper; see [`crate::supervisor`]).
    pub supervisor: SupervisorConfig<T, N>,
}

/// Default anti-windup time T_aw (s) of [`AntiWindup::BackCalculation`].
pub const ANTI_WINDUP_S: f64 = 0.05;

/// The largest saturation excess the back-calculation acts on, as a multiple
/// of the valve limit: beyond it the excess decays linearly, at
/// `WINDUP_EXCESS_CAP × limit / T_aw`.
pub const WINDUP_EXCESS_CAP: f64 = 10.0;

/// What a saturated valve does to the two RISE integrals (SPEC.md 2.6 asks
/// that it change nothing in a run that never saturates; both do so).
///
/// ```
/// use hydro_core::backstepping::AntiWindup;
/// assert_eq!(AntiWindup::<f64>::default(), AntiWindup::BackCalculation { time_s: 0.05 });
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(rename_all = "kebab-case", deny_unknown_fields)
)]
pub enum AntiWindup<T: Real> {
    /// Hold both integrals and the weights while the joint is saturated
    /// (the first version's rule: a wound-up state stays wound up).
    Hold,
    /// Back-calculation [Åström & Hägglund, 2006], in cascade form: the
    /// second RISE integral is driven so that the saturation excess decays
    /// with the time constant `time_s`, the first so that α2 follows the
    /// force the saturated actuator delivers; the weights are held.
    BackCalculation {
        /// T_aw (s), positive.
        time_s: T,
    },
}

impl<T: Real> Default for AntiWindup<T> {
    /// Back-calculation with T_aw = [`ANTI_WINDUP_S`].
    fn default() -> Self {
        AntiWindup::BackCalculation {
            time_s: c(ANTI_WINDUP_S),
        }
    }
}

impl<T: Real, const N: usize, const H: usize> ControllerConfig<T, N, H> {
    /// The same configuration with the switches of `variant`.
    pub fn with_variant(mut self, variant: Variant) -> Self {
        (self.transform, self.compensator) = variant.switches();
        self
    }

    /// The paper's variant its switches select, or `None` for the one
    /// combination that is none of the three: the PPF without the network
    /// (`ErrorTransform::Ppf`, `Compensator::None`), which is valid and
    /// runs but is not PPF-RISE-NN.
    ///
    /// ```
    /// use hydro_core::{paper, Compensator, Variant};
    /// let cfg = paper::controller_config::<f64>();
    /// assert_eq!(cfg.variant(), Some(Variant::PpfRiseNn));
    /// let ppf_alone = hydro_core::ControllerConfig { compensator: Compensator::None, ..cfg };
    /// assert_eq!(ppf_alone.variant(), None);
    /// ```
    pub fn variant(&self) -> Option<Variant> {
        match (self.transform, self.compensator) {
            (ErrorTransform::Ppf, Compensator::Rbf) => Some(Variant::PpfRiseNn),
            (ErrorTransform::Ppf, Compensator::None) => None,
            (ErrorTransform::Identity, Compensator::Rbf) => Some(Variant::RiseNn),
            (ErrorTransform::Identity, Compensator::None) => Some(Variant::Rise),
        }
    }

    /// Checks gains, the enabled parts, the hydraulics and the valve limit.
    ///
    /// Does not check Remark 1 (it needs the initial state: see
    /// [`BacksteppingController::check_remark1`]) nor the Theorem's gain
    /// conditions.
    ///
    /// # Errors
    /// The first failing rule, naming the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.gains.validate()?;
        if self.transform == ErrorTransform::Ppf {
            self.ppf.validate()?;
        }
        if self.compensator == Compensator::Rbf {
            self.rbf.validate()?;
        }
        self.hydraulics.validate()?;
        check::all_positive(&self.valve_limit_v, "valve_limit_v")?;
        self.acceleration.validate()?;
        if let AntiWindup::BackCalculation { time_s } = self.anti_windup {
            check::positive(time_s, "anti_windup.back-calculation.time_s")?;
        }
        self.supervisor.validate()
    }

    /// Validates, precomputes and pairs the configuration with the nominal
    /// arm model `model` (M0, C0, G0, Tf0).
    ///
    /// # Errors
    /// As [`validate`](Self::validate).
    pub fn build<A: ArmDynamics<T, N>>(
        &self,
        model: A,
    ) -> Result<BacksteppingController<T, A, N, H>, ConfigError> {
        self.validate()?;
        let g = &self.gains;
        let ppf = match self.transform {
            ErrorTransform::Ppf => Some(self.ppf.build()?),
            ErrorTransform::Identity => None,
        };
        let rbf = match self.compensator {
            Compensator::Rbf => Some(self.rbf.build()?),
            Compensator::None => None,
        };
        Ok(BacksteppingController {
            cfg: *self,
            model,
            ppf,
            rbf,
            rise1: Rise {
                k_r: g.ks + g.kr1,
                k: g.k2,
                beta: g.beta1,
            },
            rise2: Rise {
                k_r: g.kr2,
                k: g.k3,
                beta: g.beta2,
            },
        })
    }
}

/// The controller's mutable state, owned by the caller.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct ControllerState<T: Real, const N: usize, const H: usize> {
    /// ∫₀ᵗ ((ks + kr1) k2 z2 + β1 sign z2) dτ, so α2s2 = −rise1 (33).
    pub rise1: SVector<T, N>,
    /// ∫₀ᵗ (kr2 k3 z3 + β2 sign z3) dτ of (45).
    pub rise2: SVector<T, N>,
    /// Network weights Ŵ, column i = joint i (29).
    pub w_hat: SMatrix<T, H, N>,
    /// z2(0), latched at the first update with finite inputs.
    pub z2_0: SVector<T, N>,
    /// z3(0), latched with z2(0).
    pub z3_0: SVector<T, N>,
    /// Whether z2(0) and z3(0) hold values.
    pub latched: bool,
    /// The supervisor's state, with its latch (see [`crate::supervisor`]).
    pub supervisor: SupervisorState<T, N>,
    /// The acceleration estimator's state (see [`crate::acceleration`]).
    pub acceleration: AccelerationState<T, N>,
    /// The `t` of the last update whose measurement, reference, `t` and `dt`
    /// were accepted (latched and implausible-pressure steps included); the
    /// next update's `t` must be later (`StepFlags::BAD_TIME`).
    pub last_t: Option<T>,
}

impl<T: Real, const N: usize, const H: usize> Default for ControllerState<T, N, H> {
    fn default() -> Self {
        Self {
            rise1: SVector::zeros(),
            rise2: SVector::zeros(),
            w_hat: SMatrix::zeros(),
            z2_0: SVector::zeros(),
            z3_0: SVector::zeros(),
            latched: false,
            supervisor: SupervisorState::default(),
            acceleration: AccelerationState::default(),
            last_t: None,
        }
    }
}

impl<T: Real, const N: usize, const H: usize> ControllerState<T, N, H> {
    /// Back to the state at t = 0: integrals and weights 0, z2(0), z3(0)
    /// cleared, the supervisor's latch cleared (the only way to clear it).
    pub fn reset(&mut self) {
        *self = Self::default();
    }

    /// The first field of a state that no run of [`update`](Controller::update)
    /// can produce from finite inputs, or `None` if there is none: for a
    /// state that comes from outside (a checkpoint, flash), checked before
    /// it is used.
    ///
    /// Refused: a non-finite integral, weight, z2(0), z3(0), observer value
    /// or time; a negative duration (`outside_s`, `window_s`, `fault_s`,
    /// `last_dt`, an exit's age); a share outside [0, 1]; a ring slot
    /// outside the ring; a latch on a joint the arm does not have, or with
    /// a non-finite time or hold position; a last update time that is
    /// negative or non-finite.
    ///
    /// ```
    /// use hydro_core::ControllerState;
    /// let mut s = ControllerState::<f64, 2, 4>::default();
    /// assert_eq!(s.invalid_field(), None);
    /// s.rise1[1] = f64::NAN;
    /// assert_eq!(s.invalid_field(), Some("rise1"));
    /// ```
    pub fn invalid_field(&self) -> Option<&'static str> {
        fn finite<T: Real>(v: &[T]) -> bool {
            v.iter().all(|x| x.is_finite())
        }
        fn duration<T: Real>(v: &[T]) -> bool {
            v.iter().all(|x| x.is_finite() && *x >= T::zero())
        }
        fn share<T: Real>(v: &[T]) -> bool {
            v.iter().all(|x| *x >= T::zero() && *x <= T::one())
        }
        let sup = &self.supervisor;
        let acc = &self.acceleration;
        let checks: [(&'static str, bool); 19] = [
            ("rise1", finite(self.rise1.as_slice())),
            ("rise2", finite(self.rise2.as_slice())),
            ("w_hat", finite(self.w_hat.as_slice())),
            ("z2_0", finite(self.z2_0.as_slice())),
            ("z3_0", finite(self.z3_0.as_slice())),
            (
                "supervisor.latch",
                sup.latch.is_none_or(|l| {
                    l.reason.joint() < N && l.t.is_finite() && finite(l.q_hold.as_slice())
                }),
            ),
            ("supervisor.outside_s", duration(sup.outside_s.as_slice())),
            ("supervisor.window_s", duration(sup.window_s.as_slice())),
            ("supervisor.window_use", finite(sup.window_use.as_slice())),
            (
                "supervisor.exits",
                sup.exits.iter().all(|ring| duration(ring.as_slice())),
            ),
            (
                "supervisor.next_exit",
                sup.next_exit.iter().all(|&k| k < EXIT_CAPACITY),
            ),
            (
                "supervisor.outside_share",
                share(sup.outside_share.as_slice()),
            ),
            (
                "supervisor.saturated_share",
                share(sup.saturated_share.as_slice()),
            ),
            ("supervisor.fault_s", duration(&[sup.fault_s])),
            ("supervisor.last_dt", duration(&[sup.last_dt])),
            ("acceleration.v_hat", finite(acc.v_hat.as_slice())),
            ("acceleration.d_hat", finite(acc.d_hat.as_slice())),
            ("acceleration.t_next", acc.t_next.is_finite()),
            (
                "last_t",
                self.last_t.is_none_or(|t| t.is_finite() && t >= T::zero()),
            ),
        ];
        checks.iter().find(|(_, ok)| !ok).map(|(name, _)| *name)
    }
}

/// The step-1 quantities at one instant (internal, also used by the α̇2 test).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Step1<T: Real, const N: usize, const H: usize> {
    pub mu: T,
    pub z1: SVector<T, N>,
    pub z2: SVector<T, N>,
    pub rho: SVector<T, N>,
    /// ρ Ja, the divisor of (33).
    pub den: SVector<T, N>,
    pub delta_hat: SVector<T, N>,
    pub alpha2: SVector<T, N>,
    pub alpha2_dot: SVector<T, N>,
    /// ∂α̇2_i/∂q̈_i (α̇2 is affine in the acceleration estimate).
    pub alpha2_dot_slope: SVector<T, N>,
    pub violated: [bool; N],
    pub relaxed: [bool; N],
    /// The envelope's use per joint (1 at the bound).
    pub usage: SVector<T, N>,
    pub remark1_violated: bool,
    /// Per joint, what the weight advance needs to skip its clamp
    /// (`RbfNetwork::advance_weights_within`); `None` without a network.
    pub slack: [Option<T>; N],
}

/// The paper's controller, built from a [`ControllerConfig`] and a nominal
/// model `A`.
///
/// ```
/// # use hydro_core::doc_example::*;
/// use hydro_core::{Controller, Measurement, Reference, Variant};
/// let ctrl = paper_config().with_variant(Variant::PpfRiseNn).build(paper_nominal_arm())?;
/// let mut state = ctrl.init_state();
/// let m = Measurement { q: Vector2::new(1.0, 0.2), dq: Vector2::zeros(),
///                       p1: Vector2::new(5e6, 5e6), p2: Vector2::new(4e6, 5e6) };
/// let cmd = ctrl.update(&mut state, &m, &Reference::constant(Vector2::new(1.0, 0.2)), 0.0, 1e-4);
/// assert!(cmd.u.iter().all(|u| u.abs() <= 10.0));
/// assert!(cmd.telemetry.flags.is_nominal());
/// assert_eq!(cmd.telemetry.z1, Vector2::zeros()); // e = 0 ⇒ z1 = 0
/// # Ok::<(), hydro_core::ConfigError>(())
/// ```
#[derive(Debug, Clone, Copy)]
pub struct BacksteppingController<T: Real, A, const N: usize, const H: usize> {
    cfg: ControllerConfig<T, N, H>,
    model: A,
    ppf: Option<PrescribedPerformance<T, N>>,
    rbf: Option<RbfNetwork<T, N, H>>,
    pub(crate) rise1: Rise<T, N>,
    pub(crate) rise2: Rise<T, N>,
}

impl<T: Real, A: ArmDynamics<T, N>, const N: usize, const H: usize>
    BacksteppingController<T, A, N, H>
{
    /// The configuration it was built from.
    pub fn config(&self) -> &ControllerConfig<T, N, H> {
        &self.cfg
    }

    /// The nominal model.
    pub fn model(&self) -> &A {
        &self.model
    }

    /// The PPF, when the transform is `Ppf`.
    pub fn ppf(&self) -> Option<&PrescribedPerformance<T, N>> {
        self.ppf.as_ref()
    }

    /// The network, when the compensator is `Rbf`.
    pub fn network(&self) -> Option<&RbfNetwork<T, N, H>> {
        self.rbf.as_ref()
    }

    /// Remark 1: the initial error e(0) = q(0) − x1d(0) must lie inside the
    /// envelope at t = 0. Always `Ok` for the identity transform.
    ///
    /// # Errors
    /// [`ConfigError::InitialErrorOutsideEnvelope`] for the first joint outside.
    pub fn check_remark1(
        &self,
        q0: &SVector<T, N>,
        qd0: &SVector<T, N>,
    ) -> Result<(), ConfigError> {
        match &self.ppf {
            None => Ok(()),
            Some(ppf) => match ppf
                .contains(&(q0 - qd0), T::zero())
                .iter()
                .position(|inside| !inside)
            {
                None => Ok(()),
                Some(joint) => Err(ConfigError::InitialErrorOutsideEnvelope { joint }),
            },
        }
    }

    /// The nominal model's acceleration under the measured load force,
    /// a0 = M0⁻¹(q)(Ja x3 − C0 q̇ − G0 − Tf0(q̇)) (SPEC.md 2.6); `None` if
    /// M0(q) is not positive definite.
    pub fn nominal_acceleration(&self, m: &Measurement<T, N>) -> Option<SVector<T, N>> {
        let h = &self.cfg.hydraulics;
        let ja = h.jacobian(&m.q);
        self.model
            .forward_dynamics(&m.q, &m.dq, &ja.component_mul(&h.load_force(&m.p1, &m.p2)))
    }

    /// The acceleration estimate q̈̂ the next [`Controller::update`] at time
    /// `t` over `dt` would put into α̇2, from state `s` (which is not
    /// changed); see [`crate::acceleration`]. `None` if M0(q) is not
    /// positive definite (the update then uses 0 and flags `model_singular`).
    pub fn acceleration_estimate(
        &self,
        s: &ControllerState<T, N, H>,
        m: &Measurement<T, N>,
        r: &Reference<T, N>,
        t: T,
        dt: T,
    ) -> Option<SVector<T, N>> {
        let h = &self.cfg.hydraulics;
        let ja = h.jacobian(&m.q);
        self.estimate_with(s, m, r, t, dt, &ja, &h.load_force(&m.p1, &m.p2))
            .0
    }

    /// q̈̂ for the configured estimator and, for the observer, its d̂.
    #[allow(clippy::too_many_arguments)] // the estimator's inputs, kept apart for readability
    fn estimate_with(
        &self,
        s: &ControllerState<T, N, H>,
        m: &Measurement<T, N>,
        r: &Reference<T, N>,
        t: T,
        dt: T,
        ja: &SVector<T, N>,
        x3: &SVector<T, N>,
    ) -> (Option<SVector<T, N>>, SVector<T, N>) {
        let torque = ja.component_mul(x3); // (11)
        let nominal = || self.model.forward_dynamics(&m.q, &m.dq, &torque); // SPEC.md 2.6
        match &self.cfg.acceleration {
            AccelerationEstimator::Nominal | AccelerationEstimator::Measured => {
                (nominal(), SVector::zeros())
            }
            AccelerationEstimator::Desired => (Some(r.ddq), SVector::zeros()),
            AccelerationEstimator::NominalNetwork => (
                self.model
                    .forward_dynamics(&m.q, &m.dq, &(torque + s.acceleration.d_hat)),
                SVector::zeros(),
            ),
            AccelerationEstimator::Observer { bandwidth_rad_s } => {
                let d_hat = acceleration::observer_disturbance(
                    bandwidth_rad_s,
                    &s.acceleration,
                    &m.dq,
                    t,
                    dt,
                );
                (nominal().map(|a0| a0 + d_hat), d_hat)
            }
        }
    }

    /// Step 1 of the design: z1, z2, ρ, Δ̂d, α2 (33) and α̇2, for joint state
    /// (q, q̇) with acceleration estimate `ddq`.
    #[cfg(test)]
    pub(crate) fn step1(
        &self,
        s: &ControllerState<T, N, H>,
        q: &SVector<T, N>,
        dq: &SVector<T, N>,
        ddq: &SVector<T, N>,
        r: &Reference<T, N>,
        t: T,
    ) -> (Step1<T, N, H>, SMatrix<T, H, N>) {
        let kin = self.cfg.hydraulics.kinematics(q);
        let mut w_rate = SMatrix::zeros();
        let st1 = self.step1_with(s, q, dq, ddq, r, t, &kin, &mut w_rate);
        (st1, w_rate)
    }

    /// [`step1`](Self::step1) with the actuator kinematics at `q` precomputed;
    /// the weight rate Ŵ̇ goes to `w_rate`.
    #[allow(clippy::too_many_arguments)] // the paper's signals, kept apart for readability
    #[inline(always)] // one call per update; keeps the firmware's update in one frame
    fn step1_with(
        &self,
        s: &ControllerState<T, N, H>,
        q: &SVector<T, N>,
        dq: &SVector<T, N>,
        ddq: &SVector<T, N>,
        r: &Reference<T, N>,
        t: T,
        kin: &Kinematics<T, N>,
        w_rate: &mut SMatrix<T, H, N>,
    ) -> Step1<T, N, H> {
        let g = &self.cfg.gains;
        let e = q - r.q; // (15)
        let de = dq - r.dq;
        let dde = ddq - r.ddq;
        let tr = match &self.ppf {
            Some(ppf) => ppf.transform(&e, &de, &dde, t), // (16), (20)–(21), edge policy
            None => Transformed {
                mu: T::one(),
                z1: e,
                dz1: de,
                ddz1: dde,
                rho: SVector::repeat(T::one()),
                drho: SVector::zeros(),
                violated: [false; N],
                relaxed: [false; N],
                usage: SVector::zeros(),
            },
        };
        let (z1, dz1, ddz1, rho, drho) = (tr.z1, tr.dz1, tr.ddz1, tr.rho, tr.drho);
        let z2 = dz1 + g.k1.component_mul(&z1); // (24)
        let dz2 = ddz1 + g.k1.component_mul(&dz1);
        let z2_0 = if s.latched { s.z2_0 } else { z2 };

        // Nominal compensation on the desired trajectory (27): Fn = −ρ B.
        let (b, db) = self
            .model
            .inverse_dynamics_and_rate(&r.q, &r.dq, &r.ddq, &r.dddq);

        // Network output (29) and its rate (Ŵ̇ from (34), ḣ along χ̇).
        let (delta_hat, d_delta_hat, slack) = match &self.rbf {
            Some(net) => {
                net.evaluate_for_step(&s.w_hat, &r.q, &r.dq, &r.ddq, &r.dddq, &z2, w_rate)
                // (29)–(36)
            }
            None => (SVector::zeros(), SVector::zeros(), [None; N]),
        };

        // α2 ρ Ja = α2a + α2s1 + α2s2 =: S (33), with α2a = −Fn − ρ Δ̂d = ρ (B − Δ̂d).
        let comp = b - delta_hat;
        let rise1_term = self.rise1.term(&z2, &z2_0, &s.rise1); // α2s1 + α2s2 (33)
        let rise1_rate = self.rise1.term_rate(&z2, &dz2);
        let s_sum = rho.component_mul(&comp) + rise1_term; // (33)
        let ds_sum =
            drho.component_mul(&comp) + rho.component_mul(&(db - d_delta_hat)) + rise1_rate;
        let ja = kin.ja;
        let dja = kin.ja_slope.component_mul(dq);
        let den = rho.component_mul(&ja);
        let dden = drho.component_mul(&ja) + rho.component_mul(&dja);
        let alpha2 = s_sum.component_div(&den); // (33)
        let alpha2_dot =
            SVector::from_fn(|i, _| ds_sum[i] / den[i] - s_sum[i] * dden[i] / (den[i] * den[i]));
        // q̈ enters α̇2 only through ë in z̈1 (coefficient ρ) inside the
        // −(ks + kr1) ż2 of the first RISE term: ∂α̇2/∂q̈ = −(ks + kr1) ρ / (ρ Ja).
        let alpha2_dot_slope = SVector::from_fn(|i, _| -self.rise1.k_r[i] * rho[i] / den[i]);
        let remark1_violated = !s.latched && tr.violated.iter().any(|&v| v);
        Step1 {
            mu: tr.mu,
            z1,
            z2,
            rho,
            den,
            delta_hat,
            alpha2,
            alpha2_dot,
            alpha2_dot_slope,
            violated: tr.violated,
            relaxed: tr.relaxed,
            usage: tr.usage,
            remark1_violated,
            slack,
        }
    }

    /// The safe command of a faulty step (non-finite or implausible input,
    /// non-finite intermediate), counted by the supervisor: faults that last
    /// longer than its T_f latch it (`LatchReason::InputFault`).
    fn faulty_step(
        &self,
        s: &mut ControllerState<T, N, H>,
        mut flags: Flags<N>,
        q: &SVector<T, N>,
        t: T,
        dt: T,
    ) -> Command<T, N, Diagnostics<T, N>> {
        if self.cfg.supervisor.enabled && s.supervisor.latch.is_none() {
            if let Some(reason) = self.cfg.supervisor.observe_fault(&mut s.supervisor, dt) {
                s.supervisor.latch = Some(Latch {
                    reason,
                    t,
                    q_hold: *q,
                });
                flags.latched = Some(reason);
            }
        }
        Self::safe_command(flags)
    }

    fn safe_command(flags: Flags<N>) -> Command<T, N, Diagnostics<T, N>> {
        Command {
            u: SVector::zeros(),
            telemetry: Diagnostics {
                flags,
                ..Diagnostics::default()
            },
        }
    }
}

impl<T: Real, A: ArmDynamics<T, N>, const N: usize, const H: usize> Controller<T, N>
    for BacksteppingController<T, A, N, H>
{
    type State = ControllerState<T, N, H>;
    type Telemetry = Diagnostics<T, N>;

    fn init_state(&self) -> Self::State {
        ControllerState::default()
    }

    /// One step of (33) and (45) with the configured acceleration estimate
    /// in α̇2; see the module docs for the sampling rule and the fault
    /// policy.
    ///
    /// # Panics
    /// Never.
    fn update(
        &self,
        s: &mut Self::State,
        m: &Measurement<T, N>,
        r: &Reference<T, N>,
        t: T,
        dt: T,
    ) -> Command<T, N, Diagnostics<T, N>> {
        self.step(s, m, r, t, dt, None)
    }

    /// One step of (33) and (45) with the measured joint acceleration `ddq`
    /// in α̇2, whatever the configured estimator (which does not advance on
    /// this step). A non-finite `ddq` is a non-finite input.
    ///
    /// # Panics
    /// Never.
    fn update_with_acceleration(
        &self,
        s: &mut Self::State,
        m: &Measurement<T, N>,
        r: &Reference<T, N>,
        t: T,
        dt: T,
        ddq: &SVector<T, N>,
    ) -> Command<T, N, Diagnostics<T, N>> {
        self.step(s, m, r, t, dt, Some(ddq))
    }
}

impl<T: Real, A: ArmDynamics<T, N>, const N: usize, const H: usize>
    BacksteppingController<T, A, N, H>
{
    /// The control step behind both `update`s: `supplied` is a measured q̈.
    fn step(
        &self,
        s: &mut ControllerState<T, N, H>,
        m: &Measurement<T, N>,
        r: &Reference<T, N>,
        t: T,
        dt: T,
        supplied: Option<&SVector<T, N>>,
    ) -> Command<T, N, Diagnostics<T, N>> {
        // The flags so far; the diagnostics are built once, at the end (or
        // with the defaults on an early return).
        let mut pre = Flags {
            latched: s.supervisor.latch.map(|l| l.reason),
            ..Flags::default()
        };
        let supplied_ok = supplied.is_none_or(all_finite);
        let bad_input = !(m.is_finite() && r.is_finite() && t.is_finite() && supplied_ok);
        let bad_dt = !(dt.is_finite() && dt >= T::zero() && dt <= c(MAX_DT_S));
        // NOTE: not the paper. The time must move forward on one state: a
        // second loop on the same state (or a restart without reset) would
        // otherwise advance its integrals twice per sample, silently.
        // A repeated t counts only while the clock can still tell samples
        // apart: an f32 clock at 10 kHz stops advancing every sample after
        // about 17 min (ulp(t) > T_s / 2), and that is not a second loop.
        let resolvable = t + dt * c(0.5) != t;
        let after_last = s
            .last_t
            .is_none_or(|last| t > last || (t == last && !resolvable));
        let bad_time = t.is_finite() && !(t >= T::zero() && after_last);
        pre.step = StepFlags::when(bad_input, StepFlags::NONFINITE_INPUT)
            | StepFlags::when(bad_dt, StepFlags::BAD_DT)
            | StepFlags::when(bad_time, StepFlags::BAD_TIME);
        if bad_input || bad_dt || bad_time {
            // A faulty step counts towards the supervisor's T_f only over a
            // sane dt (its last one otherwise).
            let dt = if bad_dt { T::zero() } else { dt };
            return self.faulty_step(s, pre, &m.q, t, dt);
        }
        s.last_t = Some(t);
        let h = &self.cfg.hydraulics;
        let (ps, pr) = (h.supply.supply_pressure_pa, h.supply.return_pressure_pa);
        // NOTE: fault policy, not the paper. A pressure farther than P_s − P_r
        // outside [P_r, P_s] is no reading of any hydraulic circuit (a sensor
        // fault): like a non-finite one, it gets the safe command. Through
        // M0⁻¹ it would corrupt every joint's acceleration estimate.
        let band = ps - pr;
        let plausible = |p: &SVector<T, N>| p.iter().all(|&x| x >= pr - band && x <= ps + band);
        if !(plausible(&m.p1) && plausible(&m.p2)) {
            pre.step |= StepFlags::IMPLAUSIBLE_INPUT;
            return self.faulty_step(s, pre, &m.q, t, dt);
        }
        if let Some(latch) = &s.supervisor.latch {
            // Latched: the safe mode's command, nothing of the law advances.
            return Command {
                u: self.cfg.supervisor.safe_command(latch, &m.q, &m.dq),
                telemetry: Diagnostics {
                    e: m.q - r.q,
                    flags: pre,
                    ..Diagnostics::default()
                },
            };
        }
        let g = &self.cfg.gains;

        let x3 = h.load_force(&m.p1, &m.p2); // (13)
                                             // Ja, ∂Ja/∂q and the chamber volumes once for the whole step.
        let kin = h.kinematics(&m.q);
        // The acceleration inside α̇2 (SPEC.md 2.6, crate::acceleration).
        let (estimate, obs_d_hat) = match supplied {
            Some(a) => (Some(*a), SVector::zeros()),
            None => self.estimate_with(s, m, r, t, dt, &kin.ja, &x3),
        };
        pre.step |= StepFlags::when(
            supplied.is_none() && self.cfg.acceleration == AccelerationEstimator::Measured,
            StepFlags::ACCELERATION_MISSING,
        );
        let ddq_hat = match estimate {
            Some(a) => a,
            None => {
                pre.step |= StepFlags::MODEL_SINGULAR;
                SVector::zeros()
            }
        };
        let mut w_rate = SMatrix::<T, H, N>::zeros();
        let st1 = self.step1_with(s, &m.q, &m.dq, &ddq_hat, r, t, &kin, &mut w_rate);
        let z3 = x3 - st1.alpha2; // (24)
        let z3_0 = if s.latched { s.z3_0 } else { z3 };

        // Step 2 (45): u φ1 = α̇2 + φ2 + φ3 − k3 z3 + urise φ1.
        let (phi2, phi3) = h.phi2_phi3(&kin, &m.dq, &m.p1, &m.p2); // (13)
        let floor: T = c(PRESSURE_FLOOR_PA);
        let rise_term = self.rise2.term(&z3, &z3_0, &s.rise2); // (45)
        let mut flags = pre;
        flags.step |= StepFlags::when(st1.remark1_violated, StepFlags::REMARK1_VIOLATED);
        let (mut u_a, mut u_s, mut u_rise, mut u_unsat, mut u, mut phi1) = (
            SVector::zeros(),
            SVector::zeros(),
            SVector::zeros(),
            SVector::zeros(),
            SVector::zeros(),
            SVector::zeros(),
        );
        for i in 0..N {
            let model_part = st1.alpha2_dot[i] + phi2[i] + phi3[i];
            let feedback = -g.k3[i] * z3[i];
            let numerator = model_part + feedback + rise_term[i];
            // NOTE: φ1 depends on the sign of u (SPEC.md 1.7): take the sign
            // from the numerator, then divide by φ1 for that sign.
            phi1[i] = h.phi1(&kin, i, m.p1[i], m.p2[i], numerator >= T::zero(), floor); // (13)
            u_a[i] = model_part / phi1[i]; // (45)
            u_s[i] = feedback / phi1[i]; // (45)
            u_rise[i] = rise_term[i] / phi1[i]; // (45)
            u_unsat[i] = numerator / phi1[i]; // (45)
            let lim = self.cfg.valve_limit_v[i];
            u[i] = clamp(u_unsat[i], -lim, lim);
            {
                let floor: T = c(PRESSURE_FLOOR_PA);
                let phi1_floored = if numerator >= T::zero() {
                    ps - m.p1[i] < floor || m.p2[i] - pr < floor
                } else {
                    m.p1[i] - pr < floor || ps - m.p2[i] < floor
                };
                // The joint's flags in one store (no flag of this joint is
                // set before this point).
                let bit = JointFlags::when;
                flags.joint[i] = bit(st1.violated[i], JointFlags::ENVELOPE_VIOLATED)
                    | bit(st1.relaxed[i], JointFlags::EDGE_RELAXED)
                    | bit(
                        u_unsat[i].abs() > lim || !u_unsat[i].is_finite(),
                        JointFlags::SATURATED,
                    )
                    | bit(
                        !(m.p1[i] >= pr && m.p1[i] <= ps && m.p2[i] >= pr && m.p2[i] <= ps),
                        JointFlags::PRESSURE_OUT_OF_RANGE,
                    )
                    | bit(phi1_floored, JointFlags::PHI1_FLOORED);
            }
        }
        // A non-finite weight rate Ŵ̇_ij reaches α̇2_i through Ŵ̇ᵀh (h ∈ [0, 1],
        // ∞·0 = NaN) and ρ_i > 0, so the check of α̇2 covers the weight rates.
        let internal_ok = all_finite(&u_unsat) && all_finite(&st1.alpha2_dot) && all_finite(&z3);
        if !internal_ok {
            flags.step |= StepFlags::NONFINITE_INTERNAL;
            for j in flags.joint.iter_mut() {
                j.remove(JointFlags::SATURATED);
            }
            return self.faulty_step(s, flags, &m.q, t, dt);
        }
        let e = m.q - r.q;

        // The supervisor sees the step before anything advances; a latch
        // replaces this step's command already (crate::supervisor).
        if self.cfg.supervisor.enabled {
            let seen = Observation {
                e: &e,
                q: &m.q,
                usage: &st1.usage,
                joints: &flags.joint,
            };
            if let Some(reason) = self.cfg.supervisor.observe(&mut s.supervisor, &seen, t, dt) {
                let latch = Latch {
                    reason,
                    t,
                    q_hold: m.q,
                };
                s.supervisor.latch = Some(latch);
                flags.latched = Some(reason);
                return Command {
                    u: self.cfg.supervisor.safe_command(&latch, &m.q, &m.dq),
                    telemetry: Diagnostics {
                        e,
                        flags,
                        ..Diagnostics::default()
                    },
                };
            }
        }

        let mut diag = Diagnostics {
            mu: st1.mu,
            e,
            z1: st1.z1,
            z2: st1.z2,
            z3,
            rho: st1.rho,
            delta_hat: st1.delta_hat,
            x3,
            alpha2: st1.alpha2,
            alpha2_dot: st1.alpha2_dot,
            ddq_hat,
            alpha2_dot_slope: st1.alpha2_dot_slope,
            rise1: s.rise1,
            rise2: s.rise2,
            u_a,
            u_s,
            u_rise,
            u_unsat,
            flags,
        };

        // Advance the controller's own states over dt (forward Euler).
        if !s.latched {
            s.z2_0 = st1.z2;
            s.z3_0 = z3;
            s.latched = true;
        }
        // The estimator follows the plant whatever the law does (held or
        // saturated joints included): it is a filter of measured signals.
        match (&self.cfg.acceleration, supplied) {
            (AccelerationEstimator::Observer { bandwidth_rad_s }, None) => {
                acceleration::observer_advance(
                    bandwidth_rad_s,
                    &mut s.acceleration,
                    &m.dq,
                    &obs_d_hat,
                    &ddq_hat,
                    t,
                    dt,
                );
            }
            (AccelerationEstimator::Observer { .. }, Some(_)) => s.acceleration.primed = false,
            (AccelerationEstimator::NominalNetwork, _) => s.acceleration.d_hat = st1.delta_hat,
            _ => {}
        }
        let d1 = self.rise1.integrand(&st1.z2); // (33)
        let d2 = self.rise2.integrand(&z3); // (45)
        let excess = self.windup_excess(&u_unsat, &u, &phi1, &st1.den, &z3, dt);
        let clamp_holds = self
            .ppf
            .as_ref()
            .is_some_and(|p| p.config().edge == EdgePolicy::Clamp);

        let hold_on_saturation = self.cfg.anti_windup == AntiWindup::Hold;
        // Iterators over the N joints (no indexing, so no bounds check left
        // for the no-panic proof).
        let joints = diag
            .flags
            .joint
            .iter_mut()
            .zip(
                s.rise1
                    .as_mut_slice()
                    .iter_mut()
                    .zip(s.rise2.as_mut_slice()),
            )
            .zip(d1.as_slice().iter().zip(d2.as_slice()))
            .zip(excess.0.as_slice().iter().zip(excess.1.as_slice()))
            .enumerate();
        for (i, (((flags, (r1, r2)), (&d1, &d2)), (&a1, &a2))) in joints {
            let violated = flags.contains(JointFlags::ENVELOPE_VIOLATED);
            let saturated = flags.contains(JointFlags::SATURATED);
            // NOTE: fault policy, not the paper. SPEC.md 2.6's clamp holds a
            // joint's adaptation while outside; the relaxed barrier does not
            // need to (ρ stays finite). On a saturated joint the anti-windup
            // holds it, or drives the integrals back (a1, a2).
            if (violated && clamp_holds) || (saturated && hold_on_saturation) {
                continue;
            }
            let rise1 = *r1 + (d1 + a1) * dt; // (33), + back-calculation
            let rise2 = *r2 + (d2 + a2) * dt; // (45), + back-calculation
            if !(rise1.is_finite() && rise2.is_finite()) {
                // NOTE: fault policy, not the paper: an advance that overflows
                // (absurd dt) would poison the state for good; hold it instead.
                *flags |= JointFlags::OVERFLOW_HELD;
                continue;
            }
            *r1 = rise1;
            *r2 = rise2;
            if saturated {
                // The weights are bounded by their projection and not driven
                // back: held while the valve is saturated.
                continue;
            }
            if let Some(net) = &self.rbf {
                let slack = st1.slack.get(i).copied().flatten();
                net.advance_weights_within(&mut s.w_hat, &w_rate, i, dt, slack);
                // (34), Property 5
            }
        }
        Command { u, telemetry: diag }
    }

    /// The back-calculation terms (a1, a2) added to the integrands of the
    /// two RISE integrals on saturated joints (zero elsewhere, and for
    /// [`AntiWindup::Hold`]), the cascade form of back-calculation: with
    /// Δu = u_unsat − u the saturation excess and T = max(T_aw, dt) (so that
    /// one step removes at most the whole excess, whatever dt),
    ///
    /// ```text
    /// a2 = φ1 Δu / T,     a1 = −ρ Ja z3 / T.
    /// ```
    ///
    /// a2 lowers u_unsat φ1 (which contains −rise2, (45)) at the rate φ1 Δu/T,
    /// so the inner excess decays with T_aw; a1 moves α2 (which contains
    /// −rise1/(ρ Ja), (33)) towards the force x3 the saturated actuator
    /// actually delivers (z3 → 0 with T_aw), so the outer stage does not ask
    /// for more than the inner one can give. Δu and the z3 of a1 are capped
    /// at [`WINDUP_EXCESS_CAP`] times the valve limit (z3 at the force whose
    /// feedback (k3 + kr2) z3/φ1 is that voltage): an excess of absurd size
    /// comes from an absurd input, not from the integrals, and one step
    /// never moves them by more than that bound times dt/T.
    fn windup_excess(
        &self,
        u_unsat: &SVector<T, N>,
        u: &SVector<T, N>,
        phi1: &SVector<T, N>,
        den: &SVector<T, N>,
        z3: &SVector<T, N>,
        dt: T,
    ) -> (SVector<T, N>, SVector<T, N>) {
        let AntiWindup::BackCalculation { time_s } = self.cfg.anti_windup else {
            return (SVector::zeros(), SVector::zeros());
        };
        let span = crate::real::max(dt, time_s);
        let cap: T = c(WINDUP_EXCESS_CAP);
        let g = &self.cfg.gains;
        let mut a1 = SVector::zeros();
        let mut a2 = SVector::zeros();
        for i in 0..N {
            let raw = u_unsat[i] - u[i];
            // Not saturated, or not finite (NaN compares false).
            if raw.abs().partial_cmp(&T::zero()) != Some(core::cmp::Ordering::Greater) {
                continue;
            }
            let lim = cap * self.cfg.valve_limit_v[i];
            let du = clamp(raw, -lim, lim);
            // The z3 whose feedback (k3 + kr2) z3/φ1 is as large as the cap.
            let z3_cap = lim * phi1[i] / (g.k3[i] + g.kr2[i]);
            a2[i] = phi1[i] * du / span;
            a1[i] = -den[i] * clamp(z3[i], -z3_cap, z3_cap) / span;
        }
        (a1, a2)
    }
}
