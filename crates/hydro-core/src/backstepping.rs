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
//! ([`Diagnostics::ddq_hat`]).
//!
//! # Fault policy
//! - Non-finite measurement, reference, `t` or `dt`, or negative `t`/`dt`:
//!   u = 0 V on every joint (the valve closes and the actuators hold their
//!   load up to leakage), no state advances, z2(0)/z3(0) are not latched,
//!   `flags.nonfinite_input`. A non-finite intermediate from finite inputs
//!   (overflow from absurd magnitudes) is treated the same way
//!   (`flags.nonfinite_internal`).
//! - Error outside the envelope (PPF only), with the restart policy
//!   (`PpfConfig::restart`, **on by default**; not in the paper): on the
//!   step where joint i's error is found where the clamp would act, that
//!   joint's performance function is restarted at μ_r0 = |e_i|/(λ_r δ) and
//!   decays back onto μ(t): μ_i(t) = μ(t) + A_i e^(−κ_r (t − t_r)), with
//!   exact μ̇_i, μ̈_i (see [`crate::ppc`]); λ_r = 0.3, κ_r = 4/s by default
//!   (configurable, `ppf.restart_lambda`/`ppf.restart_kappa` in a scenario).
//!   That step is flagged (`flags.envelope_violated` and
//!   `flags.envelope_restarted`) and holds the joint's integrals and
//!   weights; from the next step the joint runs the law unclamped on μ_i,
//!   with finite ρ, so the position feedback of (33) acts again. Two
//!   adjustments keep the adaptive parts at their nominal scale while
//!   μ_i > μ (σ_i = μ/μ_i < 1), since ρ ∝ 1/μ_i shrinks every gain that goes
//!   through z2: the network (34) and the first RISE integrand adapt with
//!   z2/σ_i, and the stored first RISE offset (ks + kr1) z2(0) − ∫ enters
//!   (33) times σ_i (its torque is then what it would be at the same λ in the
//!   nominal envelope); α̇2 includes σ̇_i. z2(0), z3(0) are not re-latched and
//!   no integral is reset. The bump is dropped once below one rounding of
//!   μ(t), after which the joint runs the paper's law exactly. There is no
//!   hysteresis or rate limit: with λ_r = 0.3 the error must grow 3.3× to
//!   leave again, and the measured restarts are few (1–12 per fault in
//!   `tests/faults.rs`, about 4 per minute in the 1-hour paper run).
//!
//!   Why these choices (measured on the paper scenario, faults at 14 times
//!   between 4 and 13.7 s): a restart alone, with the adaptation left in
//!   units of the restarted ρ, made the excursions larger than the clamp
//!   (up to 0.5–2 rad) and diverged in 3 of 42 runs: in a widened envelope
//!   the network and the first RISE integral adapt σ times slower and can
//!   no longer follow the time-varying disturbance (τ1 = 150 sin t), the
//!   RISE offset's torque is scaled by 1/σ, and the error oscillates with
//!   growing amplitude on the barrier of each new envelope. Re-latching
//!   z2(0), z3(0) at a restart (a previous attempt) moves the stored RISE
//!   offsets, (ks + kr1) z2(0) − ∫ and kr2 z3(0) − ∫, by whatever z2 and z3
//!   are at that restart, i.e. throws the learned compensation away at
//!   every restart, and fixes neither (with it, the −300 N·m pulse went to
//!   0.45 rad, and diverged at 5.4 s once the RISE offset was σ-scaled as
//!   well). Holding the adaptation while outside the nominal envelope
//!   lets the disturbance go uncompensated and the error drift to 1–2 rad.
//!   Smaller λ_r and faster κ_r recovered fastest (worst recovery 0.85 s
//!   over the 70 runs of the five recoverable faults).
//!
//!   What it does not fix: a fault that winds the first RISE integral and
//!   the network up against each other (a 600 N·m pulse beyond joint 2's
//!   authority) leaves that difference in place, since both integrate the
//!   same z2 and (33) has nothing that unwinds it; the error returns inside
//!   but leaves again every few seconds, each exit restarted. A sensor step
//!   is now acted on (the restarted envelope contains the wrong reading), so
//!   the true error leaves the envelope briefly, where with the clamp alone
//!   it did not. The measured outcomes are in the README's Reliability
//!   section.
//! - Without the restart policy (`restart.enabled = false`), or when the
//!   restart level would not be finite: λ is clamped into
//!   (−δ + εδ, δ̄ − εδ̄), ε = 1e-9 (f64), the command stays finite and is
//!   saturated like any other, and that joint's RISE integrals and weights
//!   are held while it is outside (`flags.envelope_violated`). At the clamp
//!   ρ ≈ 1/(2μεδ), the position feedback of (33) vanishes and the error is
//!   not brought back. The baselines have no domain to leave and never do
//!   either.
//! - Valve saturation: u is clipped to ±`valve_limit_v`; while a joint is
//!   clipped its two RISE integrals and its weights are held (anti-windup),
//!   `flags.saturated`. A run that never saturates and stays inside the
//!   envelope is exactly the paper's law.
//! - Pressures outside [P_r, P_s] are flagged (`flags.pressure_out_of_range`);
//!   φ1's square-root arguments are floored at 1 Pa so φ1 > 0 always, and a
//!   floored argument for the chosen sign of u is flagged
//!   (`flags.phi1_floored`: a chamber at P_s or P_r, the valve short of
//!   authority in that direction; the command then usually saturates).
//! - An advance of the RISE integrals that would overflow (finite inputs but
//!   an absurd `dt`) is not committed: the joint's integrals and weights
//!   keep their value, `flags.overflow_held`. The state therefore stays finite whatever
//!   the inputs, and normal control resumes as soon as they are sane.
//! - None of this changes a step that is inside the envelope, unsaturated
//!   and with finite inputs: every rule above acts only on a flagged step,
//!   and the restart policy only on the joint of a flagged step until its
//!   bump is gone. A run that never leaves the envelope is bit for bit the
//!   same with the restart policy on and off
//!   (`tests/faults.rs::restart_policy_changes_nothing_inside_the_envelope`).
//!
//! The command is therefore always finite and within ±`valve_limit_v`: the
//! clamp maps NaN to the lower limit, and a non-finite intermediate replaces
//! the command by 0 V (proptest over arbitrary bit patterns of every input,
//! and the `update` fuzz target, check this).

// Every index in this module ranges over the joints 0..N of a fixed-size
// vector, or over the active nodes 0..count with count <= H checked at build:
// in range by construction.
#![allow(clippy::indexing_slicing)]

use crate::acceleration::{self, AccelerationEstimator, AccelerationState};
use crate::control::Controller;
use crate::dynamics::ArmDynamics;
use crate::error::{check, ConfigError};
use crate::hydraulics::{Hydraulics, Kinematics};
use crate::ppc::{PpfConfig, PrescribedPerformance, RestartState, Transformed};
use crate::rbf::{RbfConfig, RbfNetwork};
use crate::real::{c, clamp, Real};
use crate::rise::Rise;
use crate::signals::{all_finite, Command, Diagnostics, Flags, Measurement, Reference};
use nalgebra::{SMatrix, SVector};

/// Floor of the square-root arguments of φ1 (SPEC.md 2.6), Pa.
pub const PRESSURE_FLOOR_PA: f64 = 1.0;

/// The diagonal gains of (33) and (45).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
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
pub enum ErrorTransform {
    /// The prescribed performance transform (20)–(21).
    Ppf,
    /// z1 = e, ρ = I (the baselines, SPEC.md 2.8).
    Identity,
}

/// The compensator switch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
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
}

impl<T: Real, const N: usize, const H: usize> ControllerConfig<T, N, H> {
    /// The same configuration with the switches of `variant`.
    pub fn with_variant(mut self, variant: Variant) -> Self {
        (self.transform, self.compensator) = variant.switches();
        self
    }

    /// The variant its switches select.
    pub fn variant(&self) -> Variant {
        match (self.transform, self.compensator) {
            (ErrorTransform::Ppf, _) => Variant::PpfRiseNn,
            (ErrorTransform::Identity, Compensator::Rbf) => Variant::RiseNn,
            (ErrorTransform::Identity, Compensator::None) => Variant::Rise,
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
        self.acceleration.validate()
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
    /// Per joint, the restart of the performance function in effect (the
    /// fault policy; all zero in a run that never left the envelope).
    pub restart: RestartState<T, N>,
    /// The acceleration estimator's state (see [`crate::acceleration`]).
    pub acceleration: AccelerationState<T, N>,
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
            restart: RestartState::default(),
            acceleration: AccelerationState::default(),
        }
    }
}

impl<T: Real, const N: usize, const H: usize> ControllerState<T, N, H> {
    /// Back to the state at t = 0: integrals and weights 0, z2(0), z3(0)
    /// cleared, no restarted envelope.
    pub fn reset(&mut self) {
        *self = Self::default();
    }
}

/// The step-1 quantities at one instant (internal, also used by the α̇2 test).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Step1<T: Real, const N: usize, const H: usize> {
    pub mu: T,
    pub mu_joint: SVector<T, N>,
    pub z1: SVector<T, N>,
    pub z2: SVector<T, N>,
    /// The adaptation signal of (34) and of the first RISE integrand: z2,
    /// or z2/σ on a joint with a restarted envelope.
    pub z2_adapt: SVector<T, N>,
    pub rho: SVector<T, N>,
    pub delta_hat: SVector<T, N>,
    pub alpha2: SVector<T, N>,
    pub alpha2_dot: SVector<T, N>,
    /// ∂α̇2_i/∂q̈_i (α̇2 is affine in the acceleration estimate).
    pub alpha2_dot_slope: SVector<T, N>,
    pub violated: [bool; N],
    pub remark1_violated: bool,
    pub restarted: [bool; N],
    /// The restart state after this step.
    pub restart: RestartState<T, N>,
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
/// assert!(cmd.diagnostics.flags.is_nominal());
/// assert_eq!(cmd.diagnostics.z1, Vector2::zeros()); // e = 0 ⇒ z1 = 0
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
        let (tr, lv, restart) = match &self.ppf {
            Some(ppf) => {
                let (lv, restart) = ppf.levels(&e, t, &s.restart); // (16), restart policy
                let tr = ppf.transform_with(&e, &de, &dde, &lv.mu, &lv.dmu, &lv.ddmu); // (20)–(21)
                (tr, Some(lv), restart)
            }
            None => (
                Transformed {
                    mu: SVector::repeat(T::one()),
                    z1: e,
                    dz1: de,
                    ddz1: dde,
                    rho: SVector::repeat(T::one()),
                    drho: SVector::zeros(),
                    violated: [false; N],
                },
                None,
                s.restart,
            ),
        };
        let (z1, dz1, ddz1, rho, drho) = (tr.z1, tr.dz1, tr.ddz1, tr.rho, tr.drho);
        let z2 = dz1 + g.k1.component_mul(&z1); // (24)
        let dz2 = ddz1 + g.k1.component_mul(&dz1);
        let z2_0 = if s.latched { s.z2_0 } else { z2 };
        // NOTE: fault policy, not the paper. On a joint whose envelope was
        // restarted, ρ ∝ 1/μ_i is σ times its nominal size, and so would be
        // every gain that goes through z2: adapt with z2/σ instead, so that
        // the network and the first RISE integral keep their nominal speed.
        let mut z2_adapt = z2;
        if let Some(lv) = &lv {
            for i in 0..N {
                if lv.active[i] {
                    z2_adapt[i] = z2[i] / lv.sigma[i];
                }
            }
        }

        // Nominal compensation on the desired trajectory (27): Fn = −ρ B.
        let (b, db) = self
            .model
            .inverse_dynamics_and_rate(&r.q, &r.dq, &r.ddq, &r.dddq);

        // Network output (29) and its rate (Ŵ̇ from (34), ḣ along χ̇).
        let (delta_hat, d_delta_hat) = match &self.rbf {
            Some(net) => {
                net.evaluate_into(&s.w_hat, &r.q, &r.dq, &r.ddq, &r.dddq, &z2_adapt, w_rate)
                // (29)–(36)
            }
            None => (SVector::zeros(), SVector::zeros()),
        };

        // α2 ρ Ja = α2a + α2s1 + α2s2 =: S (33), with α2a = −Fn − ρ Δ̂d = ρ (B − Δ̂d).
        let comp = b - delta_hat;
        let mut rise1_term = self.rise1.term(&z2, &z2_0, &s.rise1); // (33)
        let mut rise1_rate = self.rise1.term_rate(&z2, &dz2);
        if let Some(lv) = lv.filter(|lv| lv.active.iter().any(|&a| a)) {
            // NOTE: fault policy, not the paper. The stored part of the first
            // RISE term, (ks + kr1) z2(0) − ∫, is in units of the nominal ρ:
            // on a restarted joint it enters (33) times σ, so that the torque
            // it gives, σ (…)/ρ_i = (…) μ/g(λ), is what it would be at the
            // same λ in the nominal envelope.
            let integrand = self.rise1.integrand(&z2_adapt);
            for i in 0..N {
                if lv.active[i] {
                    let k_r = self.rise1.k_r[i];
                    let stored = k_r * z2_0[i] - s.rise1[i];
                    rise1_term[i] = -k_r * z2[i] + lv.sigma[i] * stored; // (33), scaled
                    rise1_rate[i] =
                        -k_r * dz2[i] - lv.sigma[i] * integrand[i] + lv.dsigma[i] * stored;
                }
            }
        }
        let s_sum = rho.component_mul(&comp) + rise1_term; // (33)
        let ds_sum =
            drho.component_mul(&comp) + rho.component_mul(&(db - d_delta_hat)) + rise1_rate;
        let ja = kin.ja;
        let dja = kin.ja_slope.component_mul(dq);
        let den = rho.component_mul(&ja);
        let dden = drho.component_mul(&ja) + rho.component_mul(&dja);
        let alpha2 = s_sum.component_div(&den); // (33)
                                                // q̈ enters α̇2 only through ë in z̈1 (coefficient ρ) inside the
                                                // −(ks + kr1) ż2 of the first RISE term: ∂α̇2/∂q̈ = −(ks + kr1) ρ / (ρ Ja).
        let alpha2_dot_slope = SVector::from_fn(|i, _| -self.rise1.k_r[i] * rho[i] / den[i]);
        let alpha2_dot =
            SVector::from_fn(|i, _| ds_sum[i] / den[i] - s_sum[i] * dden[i] / (den[i] * den[i]));
        let restarted = lv.map_or([false; N], |lv| lv.restarted);
        // A restarted joint left its envelope at this step: it is flagged
        // and held like a clamped one, for this one step.
        let violated: [bool; N] = core::array::from_fn(|i| tr.violated[i] || restarted[i]);
        let remark1_violated = !s.latched && violated.iter().any(|&v| v);
        Step1 {
            mu: lv.map_or(T::one(), |lv| lv.nominal),
            mu_joint: tr.mu,
            z1,
            z2,
            z2_adapt,
            rho,
            delta_hat,
            alpha2,
            alpha2_dot,
            alpha2_dot_slope,
            violated,
            remark1_violated,
            restarted,
            restart,
        }
    }

    fn safe_command(mut diagnostics: Diagnostics<T, N>) -> Command<T, N> {
        let flags = diagnostics.flags;
        diagnostics = Diagnostics {
            flags,
            ..Diagnostics::default()
        };
        Command {
            u: SVector::zeros(),
            diagnostics,
        }
    }
}

impl<T: Real, A: ArmDynamics<T, N>, const N: usize, const H: usize> Controller<T, N>
    for BacksteppingController<T, A, N, H>
{
    type State = ControllerState<T, N, H>;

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
    ) -> Command<T, N> {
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
    ) -> Command<T, N> {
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
    ) -> Command<T, N> {
        let mut diag = Diagnostics::<T, N>::default();
        let timing_ok = t.is_finite() && dt.is_finite() && t >= T::zero() && dt >= T::zero();
        let supplied_ok = supplied.is_none_or(all_finite);
        if !(m.is_finite() && r.is_finite() && timing_ok && supplied_ok) {
            diag.flags.nonfinite_input = true;
            return Self::safe_command(diag);
        }
        let g = &self.cfg.gains;
        let h = &self.cfg.hydraulics;

        let x3 = h.load_force(&m.p1, &m.p2); // (13)
                                             // Ja, ∂Ja/∂q and the chamber volumes once for the whole step.
        let kin = h.kinematics(&m.q);
        // The acceleration inside α̇2 (SPEC.md 2.6, crate::acceleration).
        let (estimate, obs_d_hat) = match supplied {
            Some(a) => (Some(*a), SVector::zeros()),
            None => self.estimate_with(s, m, r, t, dt, &kin.ja, &x3),
        };
        diag.flags.acceleration_missing =
            supplied.is_none() && self.cfg.acceleration == AccelerationEstimator::Measured;
        let ddq_hat = match estimate {
            Some(a) => a,
            None => {
                diag.flags.model_singular = true;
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
        let mut flags = Flags {
            envelope_violated: st1.violated,
            envelope_restarted: st1.restarted,
            remark1_violated: st1.remark1_violated,
            ..diag.flags
        };
        let (mut u_a, mut u_s, mut u_rise, mut u_unsat, mut u) = (
            SVector::zeros(),
            SVector::zeros(),
            SVector::zeros(),
            SVector::zeros(),
            SVector::zeros(),
        );
        let (ps, pr) = (h.supply.supply_pressure_pa, h.supply.return_pressure_pa);
        for i in 0..N {
            let model_part = st1.alpha2_dot[i] + phi2[i] + phi3[i];
            let feedback = -g.k3[i] * z3[i];
            let numerator = model_part + feedback + rise_term[i];
            // NOTE: φ1 depends on the sign of u (SPEC.md 1.7): take the sign
            // from the numerator, then divide by φ1 for that sign.
            let phi1 = h.phi1(&kin, i, m.p1[i], m.p2[i], numerator >= T::zero(), floor); // (13)
            u_a[i] = model_part / phi1; // (45)
            u_s[i] = feedback / phi1; // (45)
            u_rise[i] = rise_term[i] / phi1; // (45)
            u_unsat[i] = numerator / phi1; // (45)
            let lim = self.cfg.valve_limit_v[i];
            u[i] = clamp(u_unsat[i], -lim, lim);
            {
                flags.saturated[i] = u_unsat[i].abs() > lim || !u_unsat[i].is_finite();
                flags.pressure_out_of_range[i] =
                    !(m.p1[i] >= pr && m.p1[i] <= ps && m.p2[i] >= pr && m.p2[i] <= ps);
                let floor: T = c(PRESSURE_FLOOR_PA);
                flags.phi1_floored[i] = if numerator >= T::zero() {
                    ps - m.p1[i] < floor || m.p2[i] - pr < floor
                } else {
                    m.p1[i] - pr < floor || ps - m.p2[i] < floor
                };
            }
        }
        diag.flags = flags;
        // A non-finite weight rate Ŵ̇_ij reaches α̇2_i through Ŵ̇ᵀh (h ∈ [0, 1],
        // ∞·0 = NaN) and ρ_i > 0, so the check of α̇2 covers the weight rates.
        let internal_ok = all_finite(&u_unsat) && all_finite(&st1.alpha2_dot) && all_finite(&z3);
        if !internal_ok {
            diag.flags.nonfinite_internal = true;
            diag.flags.saturated = [false; N];
            // No state advances, so no restart is committed either.
            diag.flags.envelope_restarted = [false; N];
            return Self::safe_command(diag);
        }

        diag = Diagnostics {
            mu: st1.mu,
            mu_joint: st1.mu_joint,
            e: m.q - r.q,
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
            flags: diag.flags,
        };

        // Advance the controller's own states over dt (forward Euler).
        if !s.latched {
            s.z2_0 = st1.z2;
            s.z3_0 = z3;
            s.latched = true;
        }
        s.restart = st1.restart;
        // The estimator follows the plant whatever the law does (held or
        // saturated joints included): it is a filter of measured signals.
        // A pressure outside [P_r, P_s] is not a load force it can trust
        // (one reading of 1e300 Pa would drive v̂ to 1e290): such a step is
        // left out, and the observer re-primes with its last d̂.
        let pressures_ok = !diag.flags.pressure_out_of_range.iter().any(|&b| b);
        match (&self.cfg.acceleration, supplied) {
            (AccelerationEstimator::Observer { .. }, None) if !pressures_ok => {
                s.acceleration.primed = false;
            }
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
        let d1 = self.rise1.integrand(&st1.z2_adapt); // (33), z2/σ on a restarted joint
        let d2 = self.rise2.integrand(&z3);
        // Iterators over the N joints (no indexing, so no bounds check left
        // for the no-panic proof).
        let flags = &mut diag.flags;
        let joints = flags
            .envelope_violated
            .iter()
            .zip(flags.saturated.iter())
            .zip(flags.overflow_held.iter_mut())
            .zip(s.rise1.iter_mut().zip(s.rise2.iter_mut()))
            .zip(d1.iter().zip(d2.iter()))
            .enumerate();
        for (i, ((((&violated, &saturated), overflow), (r1, r2)), (&d1, &d2))) in joints {
            if violated || saturated {
                continue;
            }
            let rise1 = *r1 + d1 * dt; // (33)
            let rise2 = *r2 + d2 * dt; // (45)
            if !(rise1.is_finite() && rise2.is_finite()) {
                // NOTE: fault policy, not the paper: an advance that overflows
                // (absurd dt) would poison the state for good; hold it instead.
                *overflow = true;
                continue;
            }
            *r1 = rise1;
            *r2 = rise2;
            if let Some(net) = &self.rbf {
                net.advance_weights(&mut s.w_hat, &w_rate, i, dt); // (34), Property 5
            }
        }
        Command {
            u,
            diagnostics: diag,
        }
    }
}
