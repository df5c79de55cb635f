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
            | ConfigError::Capacity(f) => f,
            ConfigError::InitialErrorOutsideEnvelope { .. } => "initial_state.q",
            ConfigError::ChamberVolumeNotPositive { .. } => "hydraulics.chamber_volume",
            ConfigError::JacobianVanishes { .. } => "hydraulics.jacobian",
        }
    }

    /// The rule that was broken, as a short phrase.
    pub fn rule(&self) -> &'static str {
        match *self {
            ConfigError::NonFinite(_) => "must be finite",
            ConfigError::NonPositive(_) => "must be positive",
            ConfigError::Negative(_) => "must not be negative (nor -0.0)",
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
            _ => None,
        }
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
            _ => write!(f, "{}: {}", self.field(), self.rule()),
        }
    }
}

impl core::error::Error for ConfigError {}

/// Checks helpers used by every `validate()`; they return the first failure.
pub(crate) mod check {
    use super::ConfigError;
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

    pub fn all_finite<T: Real, const N: usize>(
        v: &SVector<T, N>,
        field: &'static str,
    ) -> Result<(), ConfigError> {
        v.iter().try_for_each(|&x| finite(x, field))
    }

    pub fn all_positive<T: Real, const N: usize>(
        v: &SVector<T, N>,
        field: &'static str,
    ) -> Result<(), ConfigError> {
        v.iter().try_for_each(|&x| positive(x, field))
    }

    pub fn all_non_negative<T: Real, const N: usize>(
        v: &SVector<T, N>,
        field: &'static str,
    ) -> Result<(), ConfigError> {
        v.iter().try_for_each(|&x| non_negative(x, field))
    }
}
