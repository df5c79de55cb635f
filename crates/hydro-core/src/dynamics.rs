//! The rigid-arm model shared by the controller (nominal) and the simulator
//! (true plant): the trait [`ArmDynamics`] and the friction law (2).
//!
//! Paper Section II, (1)–(2):
//! ```text
//! M(q) q̈ + C(q, q̇) q̇ + G(q) + Tf(q̇) + τ1 = T
//! ```
//!
//! | symbol | meaning | unit |
//! |---|---|---|
//! | M | inertia matrix, symmetric positive definite (Property 1) | kg·m² |
//! | C | Coriolis/centrifugal matrix with Ṁ − 2C skew (Property 2) | kg·m²/s |
//! | G | gravity torque | N·m |
//! | Tf | friction torque (2) | N·m |
//! | α1, α2, α3 | friction levels (Stribeck, Coulomb, viscous) | N·m, N·m, N·m·s/rad |
//! | β1, β2, β3 | friction shape coefficients | s/rad |

// Friction indexes its per-joint coefficients by joint 0..N: in range by
// construction.
#![allow(clippy::indexing_slicing)]

use crate::error::{check, ConfigError};
use crate::real::{c, tanh, Real};
use nalgebra::{SMatrix, SVector};

/// Rigid-body dynamics of an N-joint arm.
///
/// The controller evaluates it as its nominal model (M0, C0, G0, Tf0 of
/// (27)); hydro-sim evaluates the same implementation, with the true
/// parameters, as the plant. The equations are written once.
pub trait ArmDynamics<T: Real, const N: usize> {
    /// Inertia matrix M(q).
    fn mass_matrix(&self, q: &SVector<T, N>) -> SMatrix<T, N, N>;

    /// Coriolis/centrifugal matrix C(q, q̇), chosen so that Ṁ − 2C is skew
    /// symmetric (Property 2).
    fn coriolis(&self, q: &SVector<T, N>, dq: &SVector<T, N>) -> SMatrix<T, N, N>;

    /// Gravity torque G(q).
    fn gravity(&self, q: &SVector<T, N>) -> SVector<T, N>;

    /// Friction torque Tf(q̇) (2).
    fn friction(&self, dq: &SVector<T, N>) -> SVector<T, N>;

    /// Inverse dynamics M q̈ + C q̇ + G + Tf: the torque that produces `ddq`.
    fn inverse_dynamics(
        &self,
        q: &SVector<T, N>,
        dq: &SVector<T, N>,
        ddq: &SVector<T, N>,
    ) -> SVector<T, N> {
        self.mass_matrix(q) * ddq + self.coriolis(q, dq) * dq + self.gravity(q) + self.friction(dq)
    }

    /// Exact time derivative of [`inverse_dynamics`](Self::inverse_dynamics)
    /// along a trajectory with the given first three derivatives. The
    /// controller needs it for the rate of the nominal compensation (27)
    /// inside α̇2 (SPEC.md 2.6).
    fn inverse_dynamics_rate(
        &self,
        q: &SVector<T, N>,
        dq: &SVector<T, N>,
        ddq: &SVector<T, N>,
        dddq: &SVector<T, N>,
    ) -> SVector<T, N>;

    /// Inverse dynamics and its rate together (the controller needs both on
    /// the desired trajectory every step); implementations may share work.
    fn inverse_dynamics_and_rate(
        &self,
        q: &SVector<T, N>,
        dq: &SVector<T, N>,
        ddq: &SVector<T, N>,
        dddq: &SVector<T, N>,
    ) -> (SVector<T, N>, SVector<T, N>) {
        (
            self.inverse_dynamics(q, dq, ddq),
            self.inverse_dynamics_rate(q, dq, ddq, dddq),
        )
    }

    /// Forward dynamics: q̈ = M⁻¹ (torque − C q̇ − G − Tf), by Cholesky.
    /// Returns `None` when M(q) is not positive definite [A2.4].
    fn forward_dynamics(
        &self,
        q: &SVector<T, N>,
        dq: &SVector<T, N>,
        torque: &SVector<T, N>,
    ) -> Option<SVector<T, N>> {
        let rhs = torque - self.coriolis(q, dq) * dq - self.gravity(q) - self.friction(dq);
        self.mass_matrix(q).cholesky().map(|ch| ch.solve(&rhs))
    }

    /// [`forward_dynamics`](Self::forward_dynamics) at one of several
    /// nearby configurations evaluated in turn (the stages of an
    /// integration step): the first call (an unset `anchor`) keeps what
    /// the later ones may start from, they read it. Implementations may
    /// round differently from [`forward_dynamics`](Self::forward_dynamics)
    /// within a stated bound; this default ignores the anchor.
    fn forward_dynamics_near(
        &self,
        q: &SVector<T, N>,
        dq: &SVector<T, N>,
        torque: &SVector<T, N>,
        anchor: &mut TrigAnchor<T, N>,
    ) -> Option<SVector<T, N>> {
        let _ = anchor;
        self.forward_dynamics(q, dq, torque)
    }
}

/// What [`ArmDynamics::forward_dynamics_near`] keeps of its first call:
/// angles and their sines and cosines (for [`crate::PlanarArm`], the
/// absolute link angles θ), the anchor of
/// [`crate::real::sin_cos_near`] for the later calls.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrigAnchor<T: Real, const N: usize> {
    /// Whether the fields below hold an evaluation.
    pub set: bool,
    /// The angles (rad).
    pub angle: SVector<T, N>,
    /// Their sines.
    pub sin: SVector<T, N>,
    /// Their cosines.
    pub cos: SVector<T, N>,
}

impl<T: Real, const N: usize> Default for TrigAnchor<T, N> {
    /// Unset.
    fn default() -> Self {
        let z = SVector::zeros();
        Self {
            set: false,
            angle: z,
            sin: z,
            cos: z,
        }
    }
}

/// Per-joint friction of Makkar et al., (2):
/// Tf_i = α1_i (tanh(β1_i q̇_i) − tanh(β2_i q̇_i)) + α2_i tanh(β3_i q̇_i) + α3_i q̇_i.
///
/// ```
/// use hydro_core::{na::Vector1, Friction};
/// let f: Friction<f64, 1> = Friction { alpha1: Vector1::new(5.0), alpha2: Vector1::new(10.0),
///                    alpha3: Vector1::new(20.0), beta1: Vector1::new(100.0),
///                    beta2: Vector1::new(10.0), beta3: Vector1::new(100.0) };
/// // far from zero velocity the tanh terms saturate: 5 (1 - 1) + 10 + 20 v
/// assert!((f.torque(&Vector1::new(2.0))[0] - 50.0).abs() < 1e-6);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct Friction<T: Real, const N: usize> {
    /// α1 (N·m): Stribeck level.
    pub alpha1: SVector<T, N>,
    /// α2 (N·m): Coulomb level.
    pub alpha2: SVector<T, N>,
    /// α3 (N·m·s/rad): viscous coefficient.
    pub alpha3: SVector<T, N>,
    /// β1 (s/rad).
    pub beta1: SVector<T, N>,
    /// β2 (s/rad).
    pub beta2: SVector<T, N>,
    /// β3 (s/rad).
    pub beta3: SVector<T, N>,
}

impl<T: Real, const N: usize> Friction<T, N> {
    /// No friction at all.
    pub fn zero() -> Self {
        let z = SVector::zeros();
        Self {
            alpha1: z,
            alpha2: z,
            alpha3: z,
            beta1: z,
            beta2: z,
            beta3: z,
        }
    }

    /// Checks that every coefficient is finite and non-negative.
    ///
    /// # Errors
    /// [`ConfigError::NonFinite`] or [`ConfigError::Negative`] naming the
    /// coefficient by its path in a [`PlanarArmConfig`](crate::PlanarArmConfig)
    /// (`arm.friction.alpha1`, as the arm names its own fields `arm.mass_kg`),
    /// which is also its key in a scenario file.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check::all_non_negative(&self.alpha1, "arm.friction.alpha1")?;
        check::all_non_negative(&self.alpha2, "arm.friction.alpha2")?;
        check::all_non_negative(&self.alpha3, "arm.friction.alpha3")?;
        check::all_non_negative(&self.beta1, "arm.friction.beta1")?;
        check::all_non_negative(&self.beta2, "arm.friction.beta2")?;
        check::all_non_negative(&self.beta3, "arm.friction.beta3")
    }

    /// The same law with the levels α1, α2, α3 multiplied by `factor` (the
    /// shape coefficients β stay: the paper's nominal model knows them).
    pub fn scaled(&self, factor: T) -> Self {
        Self {
            alpha1: self.alpha1 * factor,
            alpha2: self.alpha2 * factor,
            alpha3: self.alpha3 * factor,
            ..*self
        }
    }

    /// Friction torque (2).
    pub fn torque(&self, dq: &SVector<T, N>) -> SVector<T, N> {
        SVector::from_fn(|i, _| {
            let (t1, t2, t3) = self.tanhs(i, dq[i]);
            self.alpha1[i] * (t1 - t2) + self.alpha2[i] * t3 + self.alpha3[i] * dq[i]
            // (2)
        })
    }

    /// (tanh β1 v, tanh β2 v, tanh β3 v) of joint `i` (2). When β3 = β1, as
    /// in the paper's scenarios, one evaluation serves both: the same value
    /// bit for bit, one tanh fewer.
    #[inline]
    fn tanhs(&self, i: usize, v: T) -> (T, T, T) {
        let (b1, b2, b3) = (self.beta1[i], self.beta2[i], self.beta3[i]);
        let t1 = tanh(b1 * v);
        let t3 = if b3 == b1 { t1 } else { tanh(b3 * v) };
        (t1, tanh(b2 * v), t3)
    }

    /// Slope ∂Tf_i/∂q̇_i (the law is diagonal), for Tḟ = (∂Tf/∂q̇) q̈.
    pub fn slope(&self, dq: &SVector<T, N>) -> SVector<T, N> {
        self.torque_and_slope(dq).1
    }

    /// Torque (2) and slope together, each tanh evaluated once
    /// (sech² = 1 − tanh²).
    pub fn torque_and_slope(&self, dq: &SVector<T, N>) -> (SVector<T, N>, SVector<T, N>) {
        let mut torque = SVector::zeros();
        let mut slope = SVector::zeros();
        let one = T::one();
        for i in 0..N {
            let v = dq[i];
            let (b1, b2, b3) = (self.beta1[i], self.beta2[i], self.beta3[i]);
            let (t1, t2, t3) = self.tanhs(i, v);
            torque[i] = self.alpha1[i] * (t1 - t2) + self.alpha2[i] * t3 + self.alpha3[i] * v; // (2)
            slope[i] = self.alpha1[i] * (b1 * (one - t1 * t1) - b2 * (one - t2 * t2))
                + self.alpha2[i] * b3 * (one - t3 * t3)
                + self.alpha3[i];
        }
        (torque, slope)
    }
}

/// Half, as the scalar type (used by several modules).
#[inline(always)]
pub(crate) fn half<T: Real>() -> T {
    c(0.5)
}
