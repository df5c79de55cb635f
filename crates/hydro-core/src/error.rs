//! Configuration errors: a small `Copy` enum naming the failing field [A1.3].
//!
//! Every check that can fail is done once, in `validate()`/`build()`; the
//! control step itself is infallible.

use core::fmt;

/// Why a configuration was rejected. Each variant carries the name of the
/// offending field as it appears in the configuration (and in the scenario
/// TOML files of hydro-sim), e.g. `"gains.k1"`.
///
/// ```
/// use hydro_core::ConfigError;
/// let e = ConfigError::NonPositive("ppf.mu_inf");
/// assert_eq!(e.field(), "ppf.mu_inf");
/// # #[cfg(feature = "std")]
/// assert_eq!(e.to_string(), "ppf.mu_inf: must be positive");
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum ConfigError {
    /// A value is NaN or infinite.
    NonFinite(&'static str),
    /// A value must be strictly positive.
    NonPositive(&'static str),
    /// A value must be non-negative.
    Negative(&'static str),
    /// A lower bound is not strictly below its upper bound (e.g. `mu0 <= mu_inf`,
    /// `w_min >= w_max`, `return >= supply` pressure).
    InvertedRange(&'static str),
    /// A value lies outside its admissible range.
    OutOfRange(&'static str),
    /// More items than the compile-time capacity allows (e.g. RBF nodes).
    Capacity(&'static str),
    /// The initial tracking error of a joint lies outside the prescribed
    /// envelope `-δ μ(0) < e(0) < δ̄ μ(0)` (Remark 1).
    InitialErrorOutsideEnvelope {
        /// Joint index (0-based).
        joint: usize,
    },
    /// A chamber volume V_i1 or V_i2 of (8) is not positive somewhere in the
    /// joint range (cylinder geometry and dead volumes disagree).
    ChamberVolumeNotPositive {
        /// Joint index (0-based).
        joint: usize,
    },
    /// The actuator Jacobian J_ai (7) vanishes or changes sign somewhere in
    /// the joint range: α2 (33) divides by ρ Ja.
    JacobianVanishes {
        /// Joint index (0-based).
        joint: usize,
    },
    /// A per-joint value broke `rule` on joint `joint`: what
    /// [`NonFinite`](Self::NonFinite), [`NonPositive`](Self::NonPositive) or
    /// [`Negative`](Self::Negative) would say of a scalar, with the joint
    /// (see [`in_joint`](Self::in_joint)). The checks of one joint's
    /// parameters ([`crate::HydraulicJoint::validate`]) and of every
    /// per-joint vector (gains, PPF bounds, friction, the arm, the valve
    /// limit, ...) report it.
    ///
    /// ```
    /// use hydro_core::{ConfigError, JointRule};
    /// let e = ConfigError::NonPositive("hydraulics.joints[].area_1").in_joint(1);
    /// assert_eq!(e, ConfigError::InJoint { joint: 1, field: "hydraulics.joints[].area_1", rule: JointRule::NonPositive });
    /// assert_eq!((e.field(), e.joint(), e.rule()), ("hydraulics.joints[].area_1", Some(1), "must be positive"));
    /// # #[cfg(feature = "std")]
    /// assert_eq!(e.to_string(), "hydraulics.joints[1].area_1: must be positive");
    /// ```
    InJoint {
        /// Joint index (0-based; u16 keeps the error 12 bytes on a 32-bit
        /// target, as before; saturated at `u16::MAX`, far beyond any arm).
        joint: u16,
        /// The offending field, as for the scalar variants.
        field: &'static str,
        /// Which rule.
        rule: JointRule,
    },
}

/// The rule a per-joint value broke ([`ConfigError::InJoint`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointRule {
    /// As [`ConfigError::NonFinite`].
    NonFinite,
    /// As [`ConfigError::NonPositive`].
    NonPositive,
    /// As [`ConfigError::Negative`].
    Negative,
}

impl ConfigError {
    /// The name of the offending field.
    pub fn field(&self) -> &'static str {
        match *self {
            ConfigError::NonFinite(f)
            | ConfigError::NonPositive(f)
            | ConfigError::Negative(f)
            | ConfigError::InvertedRange(f)
            | ConfigError::OutOfRange(f)
            | ConfigError::Capacity(f)
            | ConfigError::InJoint { field: f, .. } => f,
            ConfigError::InitialErrorOutsideEnvelope { .. } => "initial_state.q",
            ConfigError::ChamberVolumeNotPositive { .. } => "hydraulics.chamber_volume",
            ConfigError::JacobianVanishes { .. } => "hydraulics.jacobian",
        }
    }

    /// The rule that was broken, as a short phrase.
    pub fn rule(&self) -> &'static str {
        match *self {
            ConfigError::NonFinite(_)
            | ConfigError::InJoint {
                rule: JointRule::NonFinite,
                ..
            } => "must be finite",
            ConfigError::NonPositive(_)
            | ConfigError::InJoint {
                rule: JointRule::NonPositive,
                ..
            } => "must be positive",
            ConfigError::Negative(_)
            | ConfigError::InJoint {
                rule: JointRule::Negative,
                ..
            } => "must not be negative (nor -0.0)",
            ConfigError::InvertedRange(_) => "lower bound must be below upper bound",
            ConfigError::OutOfRange(_) => "out of range",
            ConfigError::Capacity(_) => "exceeds the compile-time capacity",
            ConfigError::InitialErrorOutsideEnvelope { .. } => {
                "initial error outside the prescribed envelope (Remark 1)"
            }
            ConfigError::ChamberVolumeNotPositive { .. } => {
                "chamber volume (8) must stay positive over the joint range"
            }
            ConfigError::JacobianVanishes { .. } => {
                "actuator Jacobian J_a (7) must not vanish or change sign over the joint range"
            }
        }
    }

    /// The joint the error concerns, for the errors that name one.
    pub fn joint(&self) -> Option<usize> {
        match *self {
            ConfigError::InitialErrorOutsideEnvelope { joint }
            | ConfigError::ChamberVolumeNotPositive { joint }
            | ConfigError::JacobianVanishes { joint } => Some(joint),
            ConfigError::InJoint { joint, .. } => Some(joint as usize),
            _ => None,
        }
    }

    /// The same error on joint `joint` (0-based): a per-joint rule
    /// ([`NonFinite`](Self::NonFinite), [`NonPositive`](Self::NonPositive),
    /// [`Negative`](Self::Negative)) becomes [`InJoint`](Self::InJoint); an
    /// error that names its joint already, or no rule of a value, is returned
    /// unchanged.
    #[must_use]
    pub const fn in_joint(self, joint: usize) -> Self {
        let (field, rule) = match self {
            ConfigError::NonFinite(f) => (f, JointRule::NonFinite),
            ConfigError::NonPositive(f) => (f, JointRule::NonPositive),
            ConfigError::Negative(f) => (f, JointRule::Negative),
            other => return other,
        };
        ConfigError::InJoint {
            joint: saturate(joint),
            field,
            rule,
        }
    }
}

/// A joint index as stored by [`ConfigError::InJoint`].
const fn saturate(joint: usize) -> u16 {
    if joint > u16::MAX as usize {
        u16::MAX
    } else {
        joint as u16
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            ConfigError::InitialErrorOutsideEnvelope { joint }
            | ConfigError::ChamberVolumeNotPositive { joint }
            | ConfigError::JacobianVanishes { joint } => {
                write!(f, "{}: joint {}: {}", self.field(), joint + 1, self.rule())
            }
            // A per-joint table's field names the joint by its index
            // (`hydraulics.joints[1].valve_gain`), as a scenario file does.
            ConfigError::InJoint { joint, .. } => match self.field().split_once("[]") {
                Some((table, key)) => write!(f, "{table}[{joint}]{key}: {}", self.rule()),
                None => write!(
                    f,
                    "{}: joint {}: {}",
                    self.field(),
                    joint as usize + 1,
                    self.rule()
                ),
            },
            _ => write!(f, "{}: {}", self.field(), self.rule()),
        }
    }
}

impl core::error::Error for ConfigError {}

/// Checks helpers used by every `validate()`; they return the first failure.
pub(crate) mod check {
    use super::{ConfigError, JointRule};
    use crate::real::Real;
    use nalgebra::SVector;

    pub fn finite<T: Real>(x: T, field: &'static str) -> Result<(), ConfigError> {
        if x.is_finite() {
            Ok(())
        } else {
            Err(ConfigError::NonFinite(field))
        }
    }

    pub fn positive<T: Real>(x: T, field: &'static str) -> Result<(), ConfigError> {
        finite(x, field)?;
        if x > T::zero() {
            Ok(())
        } else {
            Err(ConfigError::NonPositive(field))
        }
    }

    /// `x ≥ 0` with its sign bit clear: −0.0 is refused too (it compares
    /// equal to 0 but is no deliberate value of a mass or gain).
    pub fn non_negative<T: Real>(x: T, field: &'static str) -> Result<(), ConfigError> {
        finite(x, field)?;
        if x >= T::zero() && x.is_sign_positive() {
            Ok(())
        } else {
            Err(ConfigError::Negative(field))
        }
    }

    /// Every element of a per-joint vector finite; the error names the
    /// first failing joint ([`ConfigError::InJoint`]).
    pub fn all_finite<T: Real, const N: usize>(
        v: &SVector<T, N>,
        field: &'static str,
    ) -> Result<(), ConfigError> {
        first_failing(v, field, |_| true, JointRule::NonFinite)
    }

    /// Every element of a per-joint vector finite and positive (naming the
    /// joint).
    pub fn all_positive<T: Real, const N: usize>(
        v: &SVector<T, N>,
        field: &'static str,
    ) -> Result<(), ConfigError> {
        first_failing(v, field, |x| x > T::zero(), JointRule::NonPositive)
    }

    /// Every element of a per-joint vector finite and non-negative, −0.0
    /// refused as by [`non_negative`] (naming the joint).
    pub fn all_non_negative<T: Real, const N: usize>(
        v: &SVector<T, N>,
        field: &'static str,
    ) -> Result<(), ConfigError> {
        first_failing(
            v,
            field,
            |x| x >= T::zero() && x.is_sign_positive(),
            JointRule::Negative,
        )
    }

    /// The first joint whose element is not finite (`NonFinite`) or, finite,
    /// not `ok` (`broken`), element by element as the scalar checks.
    fn first_failing<T: Real, const N: usize>(
        v: &SVector<T, N>,
        field: &'static str,
        ok: impl Fn(T) -> bool,
        broken: JointRule,
    ) -> Result<(), ConfigError> {
        for (joint, &x) in v.iter().enumerate() {
            let rule = if !x.is_finite() {
                JointRule::NonFinite
            } else if ok(x) {
                continue;
            } else {
                broken
            };
            return Err(ConfigError::InJoint {
                joint: super::saturate(joint),
                field,
                rule,
            });
        }
        Ok(())
    }
}
