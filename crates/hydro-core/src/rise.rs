//! The two RISE terms: robust integral of the sign of the error, in the
//! virtual control (33) and in the valve command (45) (SPEC.md 2.5–2.6).
//!
//! Both have the shape
//!
//! ```text
//! −k_r (z − z(0)) − ∫₀ᵗ ( k_r k z + β sign(z) ) dτ
//! ```
//!
//! with (k_r, k, β, z) = (ks + kr1, k2, β1, z2) in (33) and
//! (kr2, k3, β2, z3) in (45). sign(0) = 0 (SPEC.md 2.6).
//!
//! | symbol | field | meaning | unit |
//! |---|---|---|---|
//! | k_r | `k_r` | proportional RISE gain | torque or force per unit z |
//! | k | `k` | the filter rate of the error | 1/s |
//! | β | `beta` | sign-term gain | torque or force per s |

// The RISE term indexes its per-joint gains and integrals by joint 0..N: in
// range by construction.
#![allow(clippy::indexing_slicing)]

use crate::real::{sign, Real};
use nalgebra::SVector;

/// One RISE term with diagonal gains.
///
/// ```
/// use hydro_core::{na::Vector1, Rise};
/// let rise: Rise<f64, 1> = Rise { k_r: Vector1::new(101.0), k: Vector1::new(10.0), beta: Vector1::new(0.05) };
/// // integrand k_r k z + β sign(z)
/// assert!((rise.integrand(&Vector1::new(0.1))[0] - (101.0 * 10.0 * 0.1 + 0.05)).abs() < 1e-12);
/// // the term itself, with z(0) = 0.1 and the integral at 2
/// assert_eq!(rise.term(&Vector1::new(0.1), &Vector1::new(0.1), &Vector1::new(2.0))[0], -2.0);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rise<T: Real, const N: usize> {
    /// Proportional gain k_r (ks + kr1 in (33), kr2 in (45)).
    pub k_r: SVector<T, N>,
    /// Rate k (k2 in (33), k3 in (45)).
    pub k: SVector<T, N>,
    /// Sign gain β (β1 in (33), β2 in (45)).
    pub beta: SVector<T, N>,
}

impl<T: Real, const N: usize> Rise<T, N> {
    /// The integrand k_r k z + β sign(z) of (33)/(45).
    pub fn integrand(&self, z: &SVector<T, N>) -> SVector<T, N> {
        SVector::from_fn(|i, _| self.k_r[i] * self.k[i] * z[i] + self.beta[i] * sign(z[i]))
        // (33), (45)
    }

    /// The term −k_r (z − z(0)) − integral.
    pub fn term(
        &self,
        z: &SVector<T, N>,
        z0: &SVector<T, N>,
        integral: &SVector<T, N>,
    ) -> SVector<T, N> {
        -self.k_r.component_mul(&(z - z0)) - integral // (33), (45)
    }

    /// Its time derivative for a given ż: −k_r ż − integrand(z).
    pub fn term_rate(&self, z: &SVector<T, N>, dz: &SVector<T, N>) -> SVector<T, N> {
        -self.k_r.component_mul(dz) - self.integrand(z)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    #[test]
    fn sign_of_zero_is_zero() {
        let r = Rise {
            k_r: Vector2::new(1.0, 1.0),
            k: Vector2::new(1.0, 1.0),
            beta: Vector2::new(5.0, 5.0),
        };
        assert_eq!(r.integrand(&Vector2::new(0.0, -0.0)), Vector2::zeros());
        assert_eq!(
            r.integrand(&Vector2::new(1e-300, -1e-300)),
            Vector2::new(5.0 + 1e-300, -5.0 - 1e-300)
        );
    }

    #[test]
    fn term_rate_matches_finite_difference() {
        let r = Rise {
            k_r: Vector2::new(101.0, 8.0),
            k: Vector2::new(10.0, 20.0),
            beta: Vector2::new(0.05, 0.1),
        };
        let (z0, z, dz) = (
            Vector2::new(0.3, -0.2),
            Vector2::new(0.5, -0.1),
            Vector2::new(2.0, 0.7),
        );
        let integral = Vector2::new(1.5, -0.4);
        let h = 1e-6;
        let at = |s: f64| r.term(&(z + dz * s), &z0, &(integral + r.integrand(&z) * s));
        let fd = (at(h) - at(-h)) / (2.0 * h);
        assert!((r.term_rate(&z, &dz) - fd).abs().max() < 1e-6);
    }
}
