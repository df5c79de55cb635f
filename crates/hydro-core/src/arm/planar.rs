//! Rigid serial planar arm of N revolute links with a point payload at the
//! tip: the paper's 2-link arm (65)–(70) and its n-link generalisation
//! (SPEC.md 1.2).
//!
//! q_1 is measured from the horizontal, q_k (k > 1) relative to link k − 1;
//! gravity acts along −y. With absolute angles θ = S q (S the lower
//! triangular matrix of ones), the centre of gravity of link k is
//! p_k = Σ_s r_ks u(θ_s), r_ks = L_s (s < k), Lc_k (s = k), 0 (s > k), and the
//! kinetic energy is ½ θ̇ᵀ D(θ) θ̇ with
//!
//! ```text
//! D_st = K_st cos(θ_s − θ_t) + δ_st I_s,
//! K_st = Σ_k m_k r_ks r_kt + mL L_s L_t,
//! ```
//!
//! so that M(q) = Sᵀ D S. The Christoffel-symbol Coriolis matrix in absolute
//! coordinates is C̃_st = K_st sin(θ_s − θ_t) θ̇_t, which makes Ḋ − 2C̃ skew;
//! C = Sᵀ C̃ S inherits Property 2. Gravity: G = Sᵀ (g Gc ∘ cos θ),
//! Gc_s = Σ_k m_k r_ks + mL L_s. For N = 2 these are exactly (65)–(70) with
//! the corrections of SPEC.md 1.2 (c12 = −h (q̇1 + q̇2), c21 = h q̇1).
//!
//! | symbol | field | unit |
//! |---|---|---|
//! | L_k | `link_length_m` | m |
//! | Lc_k | `com_distance_m` (from joint k) | m |
//! | m_k | `mass_kg` | kg |
//! | I_k | `inertia_kgm2` (about the centre of gravity) | kg·m² |
//! | mL | `payload_kg` (at the tip of link N) | kg |
//! | g | `gravity_mps2` | m/s² |

// Indices here are links 0..N (and s - 1 for 1 <= s < N in the prefix sums
// of S and Sᵀ) into N-vectors and N × N matrices: in range by construction.
#![allow(clippy::indexing_slicing)]

use crate::dynamics::{ArmDynamics, Friction, TrigAnchor};
use crate::error::{check, ConfigError};
use crate::real::{sin_cos, sin_cos_near, Real};
use nalgebra::{SMatrix, SVector};

/// Physical parameters of an N-link planar arm (plain data, SI units).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct PlanarArmConfig<T: Real, const N: usize> {
    /// Link lengths L_k (m).
    pub link_length_m: SVector<T, N>,
    /// Distance of each link's centre of gravity from its joint, Lc_k (m).
    pub com_distance_m: SVector<T, N>,
    /// Link masses m_k (kg).
    pub mass_kg: SVector<T, N>,
    /// Link inertias about their centres of gravity, I_k (kg·m²).
    pub inertia_kgm2: SVector<T, N>,
    /// Point payload at the tip of the last link, mL (kg).
    pub payload_kg: T,
    /// Gravitational acceleration g (m/s²).
    pub gravity_mps2: T,
    /// Joint friction (2).
    pub friction: Friction<T, N>,
}

impl<T: Real, const N: usize> PlanarArmConfig<T, N> {
    /// Checks the parameters: lengths positive, centres of gravity on their
    /// links, masses/inertias/payload non-negative, g finite, M(0) positive
    /// definite, friction valid.
    ///
    /// # Errors
    /// The first failing rule, naming the field (`arm.mass_kg`, …).
    pub fn validate(&self) -> Result<(), ConfigError> {
        check::all_positive(&self.link_length_m, "arm.link_length_m")?;
        check::all_non_negative(&self.com_distance_m, "arm.com_distance_m")?;
        check::all_non_negative(&self.mass_kg, "arm.mass_kg")?;
        check::all_non_negative(&self.inertia_kgm2, "arm.inertia_kgm2")?;
        check::non_negative(self.payload_kg, "arm.payload_kg")?;
        check::finite(self.gravity_mps2, "arm.gravity_mps2")?;
        self.friction.validate()?;
        if self
            .com_distance_m
            .iter()
            .zip(self.link_length_m.iter())
            .any(|(lc, l)| lc > l)
        {
            return Err(ConfigError::OutOfRange("arm.com_distance_m"));
        }
        let arm = PlanarArm::new_unchecked(*self);
        if arm.mass_matrix(&SVector::zeros()).cholesky().is_none() {
            // Massless links with no inertia: M is singular.
            return Err(ConfigError::NonPositive("arm.inertia_kgm2"));
        }
        Ok(())
    }

    /// Validates and precomputes the model.
    ///
    /// # Errors
    /// As [`validate`](Self::validate).
    ///
    /// ```
    /// use hydro_core::{na::{Vector2, Matrix2}, arm::planar::PlanarArmConfig, ArmDynamics, Friction};
    /// let arm = PlanarArmConfig {
    ///     link_length_m: Vector2::new(0.7, 0.55), com_distance_m: Vector2::new(0.35, 0.275),
    ///     mass_kg: Vector2::new(8.0, 4.0), inertia_kgm2: Vector2::new(0.3266666666666667, 0.10083333333333334),
    ///     payload_kg: 2.5, gravity_mps2: 9.81, friction: Friction::zero(),
    /// }.build()?;
    /// // m22 = I2 + m2 Lc2² + mL L2²  (68)
    /// let m = arm.mass_matrix(&Vector2::new(1.0, 0.1));
    /// assert!((m[(1, 1)] - (0.10083333333333334 + 4.0 * 0.275_f64.powi(2) + 2.5 * 0.55_f64.powi(2))).abs() < 1e-12);
    /// # Ok::<(), hydro_core::ConfigError>(())
    /// ```
    pub fn build(&self) -> Result<PlanarArm<T, N>, ConfigError> {
        self.validate()?;
        Ok(PlanarArm::new_unchecked(*self))
    }

    /// The nominal model of Section V: every mass, inertia and the payload
    /// times `factor` (this scales M, C and G exactly) and the friction levels
    /// α1–α3 times `factor`; lengths, g and the friction shapes are known.
    pub fn scaled(&self, factor: T) -> Self {
        Self {
            mass_kg: self.mass_kg * factor,
            inertia_kgm2: self.inertia_kgm2 * factor,
            payload_kg: self.payload_kg * factor,
            friction: self.friction.scaled(factor),
            ..*self
        }
    }
}

/// A built planar arm: [`PlanarArmConfig`] plus the precomputed constants
/// K and Gc of the module docs (S, the lower-triangular ones, is applied
/// as running sums).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarArm<T: Real, const N: usize> {
    config: PlanarArmConfig<T, N>,
    /// K_st: pair coefficients of the kinetic energy.
    k: SMatrix<T, N, N>,
    /// g · Gc_s: gravity coefficients of the absolute angles.
    g_c: SVector<T, N>,
}

/// Trigonometry of the absolute angles, shared by M, C, G and their rates.
struct Trig<T: Real, const N: usize> {
    sin: SVector<T, N>,
    cos: SVector<T, N>,
}

/// θ = S v for the lower-triangular ones S of the module docs: running
/// sums, in the order S·v adds them, without the N² products.
#[inline]
fn absolute<T: Real, const N: usize>(v: &SVector<T, N>) -> SVector<T, N> {
    let mut out = *v;
    for s in 1..N {
        out[s] = out[s - 1] + v[s];
    }
    out
}

/// Sᵀ τ: (Sᵀ τ)_i = Σ_{s ≥ i} τ_s, summed in ascending s as the product does.
#[inline]
fn to_joint<T: Real, const N: usize>(tau: &SVector<T, N>) -> SVector<T, N> {
    SVector::from_fn(|i, _| (i + 1..N).fold(tau[i], |acc, s| acc + tau[s]))
}

/// Sᵀ A S: (Sᵀ A S)_ij = Σ_{t ≥ j} Σ_{s ≥ i} A_st, the inner sums first, as
/// (Sᵀ A) S adds them.
#[inline]
fn congruence<T: Real, const N: usize>(a: &SMatrix<T, N, N>) -> SMatrix<T, N, N> {
    let sta =
        SMatrix::<T, N, N>::from_fn(|i, t| (i + 1..N).fold(a[(i, t)], |acc, s| acc + a[(s, t)]));
    SMatrix::from_fn(|i, j| (j + 1..N).fold(sta[(i, j)], |acc, t| acc + sta[(i, t)]))
}

/// M⁻¹ r for a 2 × 2 `m` (its lower triangle, as the Cholesky reads it) by
/// its LDLᵀ factorisation, m = [1 0; l 1] diag(a, p) [1 l; 0 1] with
/// l = b/a and p = d − l b: no square root, backward stable as the
/// Cholesky factorisation is, with no product of two entries (so no
/// overflow or underflow where the Cholesky has none). `None` unless m is
/// positive definite (a > 0 and p > 0, as the Cholesky decides; NaN fails
/// both), and for N ≠ 2. For [`Real::FAST_FORMS`].
#[inline]
fn solve_spd2<T: Real, const N: usize>(
    m: &SMatrix<T, N, N>,
    r: &SVector<T, N>,
) -> Option<SVector<T, N>> {
    if N != 2 {
        return None;
    }
    let (&a, &b, &d) = (m.get((0, 0))?, m.get((1, 0))?, m.get((1, 1))?);
    let (&r0, &r1) = (r.get(0)?, r.get(1)?);
    if a > T::zero() {
        let l = b / a;
        let p = d - l * b;
        if p > T::zero() {
            let mut x = *r;
            let x1 = (r1 - l * r0) / p;
            *x.get_mut(1)? = x1;
            *x.get_mut(0)? = r0 / a - l * x1;
            return Some(x);
        }
    }
    None // not positive definite, or NaN
}

impl<T: Real, const N: usize> Trig<T, N> {
    #[inline]
    fn cos_diff(&self, s: usize, t: usize) -> T {
        // cos(θs − θt) = cos θs cos θt + sin θs sin θt
        self.cos[s] * self.cos[t] + self.sin[s] * self.sin[t]
    }
    #[inline]
    fn sin_diff(&self, s: usize, t: usize) -> T {
        // sin(θs − θt) = sin θs cos θt − cos θs sin θt
        self.sin[s] * self.cos[t] - self.cos[s] * self.sin[t]
    }
}

impl<T: Real, const N: usize> PlanarArm<T, N> {
    /// Builds without validation (for parameters already checked, e.g. the
    /// scaled copy of a valid model). Does not check positivity or that M is
    /// positive definite.
    pub fn new_unchecked(config: PlanarArmConfig<T, N>) -> Self {
        let l = config.link_length_m;
        let lc = config.com_distance_m;
        // r_ks: lever of absolute angle s in the centre of gravity of link k.
        let r = |k: usize, s: usize| {
            if s < k {
                l[s]
            } else if s == k {
                lc[k]
            } else {
                T::zero()
            }
        };
        let k = SMatrix::from_fn(|s, t| {
            let links = (0..N).fold(T::zero(), |acc, kk| {
                acc + config.mass_kg[kk] * r(kk, s) * r(kk, t)
            });
            links + config.payload_kg * l[s] * l[t]
        });
        let g_c = SVector::from_fn(|s, _| {
            let links = (0..N).fold(T::zero(), |acc, kk| acc + config.mass_kg[kk] * r(kk, s));
            config.gravity_mps2 * (links + config.payload_kg * l[s])
        });
        Self { config, k, g_c }
    }

    /// The parameters this model was built from.
    pub fn config(&self) -> &PlanarArmConfig<T, N> {
        &self.config
    }

    fn trig(&self, q: &SVector<T, N>) -> Trig<T, N> {
        let theta = absolute(q);
        let mut tr = Trig {
            sin: SVector::zeros(),
            cos: SVector::zeros(),
        };
        for (i, th) in theta.iter().enumerate() {
            (tr.sin[i], tr.cos[i]) = sin_cos(*th);
        }
        tr
    }

    /// D(θ) of the module docs.
    fn d_abs(&self, tr: &Trig<T, N>) -> SMatrix<T, N, N> {
        SMatrix::from_fn(|s, t| {
            let d = self.k[(s, t)] * tr.cos_diff(s, t);
            if s == t {
                d + self.config.inertia_kgm2[s]
            } else {
                d
            }
        })
    }

    /// Tip position (x, y) of the last link (m), for checks and plots.
    pub fn tip_position(&self, q: &SVector<T, N>) -> (T, T) {
        let tr = self.trig(q);
        let l = self.config.link_length_m;
        (l.dot(&tr.cos), l.dot(&tr.sin))
    }
}

impl<T: Real, const N: usize> ArmDynamics<T, N> for PlanarArm<T, N> {
    fn mass_matrix(&self, q: &SVector<T, N>) -> SMatrix<T, N, N> {
        let tr = self.trig(q);
        congruence(&self.d_abs(&tr)) // (68)
    }

    fn coriolis(&self, q: &SVector<T, N>, dq: &SVector<T, N>) -> SMatrix<T, N, N> {
        let tr = self.trig(q);
        let omega = absolute(dq);
        let c_abs = SMatrix::from_fn(|s, t| self.k[(s, t)] * tr.sin_diff(s, t) * omega[t]);
        congruence(&c_abs) // (69)
    }

    fn gravity(&self, q: &SVector<T, N>) -> SVector<T, N> {
        let tr = self.trig(q);
        to_joint(&self.g_c.component_mul(&tr.cos)) // (70)
    }

    fn friction(&self, dq: &SVector<T, N>) -> SVector<T, N> {
        self.config.friction.torque(dq) // (2)
    }

    fn inverse_dynamics(
        &self,
        q: &SVector<T, N>,
        dq: &SVector<T, N>,
        ddq: &SVector<T, N>,
    ) -> SVector<T, N> {
        // One evaluation of the trigonometry for M, C and G.
        let tr = self.trig(q);
        to_joint(&self.torque_abs(&tr, &absolute(dq), &absolute(ddq)))
            + self.config.friction.torque(dq)
    }

    fn inverse_dynamics_rate(
        &self,
        q: &SVector<T, N>,
        dq: &SVector<T, N>,
        ddq: &SVector<T, N>,
        dddq: &SVector<T, N>,
    ) -> SVector<T, N> {
        self.inverse_dynamics_and_rate(q, dq, ddq, dddq).1
    }

    fn inverse_dynamics_and_rate(
        &self,
        q: &SVector<T, N>,
        dq: &SVector<T, N>,
        ddq: &SVector<T, N>,
        dddq: &SVector<T, N>,
    ) -> (SVector<T, N>, SVector<T, N>) {
        let tr = self.trig(q);
        let (omega, alpha, jerk) = (absolute(dq), absolute(ddq), absolute(dddq));
        let (tf, tf_slope) = self.config.friction.torque_and_slope(dq);
        (
            to_joint(&self.torque_abs(&tr, &omega, &alpha)) + tf,
            to_joint(&self.rate_abs(&tr, &omega, &alpha, &jerk)) + tf_slope.component_mul(ddq),
        )
    }

    fn forward_dynamics(
        &self,
        q: &SVector<T, N>,
        dq: &SVector<T, N>,
        torque: &SVector<T, N>,
    ) -> Option<SVector<T, N>> {
        self.forward_with(&self.trig(q), dq, torque)
    }

    /// The absolute angles' sines and cosines by `sin_cos` at the first
    /// call, by [`sin_cos_near`] that anchor at the later ones (within
    /// 4 ε absolute of the exact values in f64, see there; `sin_cos` again
    /// for an angle more than 2⁻⁵ from its anchor).
    fn forward_dynamics_near(
        &self,
        q: &SVector<T, N>,
        dq: &SVector<T, N>,
        torque: &SVector<T, N>,
        anchor: &mut TrigAnchor<T, N>,
    ) -> Option<SVector<T, N>> {
        let tr = if anchor.set {
            let theta = absolute(q);
            let mut tr = Trig {
                sin: SVector::zeros(),
                cos: SVector::zeros(),
            };
            for i in 0..N {
                (tr.sin[i], tr.cos[i]) =
                    sin_cos_near(anchor.angle[i], anchor.sin[i], anchor.cos[i], theta[i]);
            }
            tr
        } else {
            let tr = self.trig(q);
            (anchor.angle, anchor.sin, anchor.cos) = (absolute(q), tr.sin, tr.cos);
            anchor.set = true;
            tr
        };
        self.forward_with(&tr, dq, torque)
    }
}

impl<T: Real, const N: usize> PlanarArm<T, N> {
    /// Forward dynamics (1) with the trigonometry given: one for M, C q̇
    /// and G, the bias torque being the inverse dynamics at zero
    /// acceleration.
    #[inline(always)]
    fn forward_with(
        &self,
        tr: &Trig<T, N>,
        dq: &SVector<T, N>,
        torque: &SVector<T, N>,
    ) -> Option<SVector<T, N>> {
        let bias = to_joint(&self.bias_abs(tr, &absolute(dq))) + self.config.friction.torque(dq);
        let m = congruence(&self.d_abs(tr));
        if T::FAST_FORMS && N == 2 {
            return solve_spd2(&m, &(torque - bias));
        }
        m.cholesky().map(|ch| ch.solve(&(torque - bias)))
    }
}

impl<T: Real, const N: usize> PlanarArm<T, N> {
    /// D α + c(θ, ω) + G in absolute coordinates (before Sᵀ and friction).
    fn torque_abs(
        &self,
        tr: &Trig<T, N>,
        omega: &SVector<T, N>,
        alpha: &SVector<T, N>,
    ) -> SVector<T, N> {
        SVector::from_fn(|s, _| {
            (0..N).fold(T::zero(), |acc, t| {
                let d = self.k[(s, t)] * tr.cos_diff(s, t);
                let inertia = if s == t {
                    self.config.inertia_kgm2[s]
                } else {
                    T::zero()
                };
                acc + (d + inertia) * alpha[t]
                    + self.k[(s, t)] * tr.sin_diff(s, t) * omega[t] * omega[t]
            }) + self.g_c[s] * tr.cos[s]
        })
    }

    /// [`torque_abs`](Self::torque_abs) at α = 0: c(θ, ω) + G, the bias
    /// torque of the forward dynamics (the same sums without the zero terms).
    fn bias_abs(&self, tr: &Trig<T, N>, omega: &SVector<T, N>) -> SVector<T, N> {
        SVector::from_fn(|s, _| {
            (0..N).fold(T::zero(), |acc, t| {
                acc + self.k[(s, t)] * tr.sin_diff(s, t) * omega[t] * omega[t]
            }) + self.g_c[s] * tr.cos[s]
        })
    }

    /// The time derivative of [`torque_abs`](Self::torque_abs) along (ω, α, j).
    fn rate_abs(
        &self,
        tr: &Trig<T, N>,
        omega: &SVector<T, N>,
        alpha: &SVector<T, N>,
        jerk: &SVector<T, N>,
    ) -> SVector<T, N> {
        let two = T::one() + T::one();
        SVector::from_fn(|s, _| {
            (0..N).fold(T::zero(), |acc, t| {
                let k = self.k[(s, t)];
                let (sd, cd) = (tr.sin_diff(s, t), tr.cos_diff(s, t));
                let inertia = if s == t {
                    self.config.inertia_kgm2[s]
                } else {
                    T::zero()
                };
                let dw = omega[s] - omega[t];
                // d/dt (D α) = Ḋ α + D j
                let d_alpha = -k * sd * dw * alpha[t] + (k * cd + inertia) * jerk[t];
                // d/dt (K_st sin(θs − θt) ω_t²)
                let d_cor = k * (cd * dw * omega[t] * omega[t] + two * sd * omega[t] * alpha[t]);
                acc + d_alpha + d_cor
            }) - self.g_c[s] * tr.sin[s] * omega[s]
        })
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use nalgebra::{Matrix2, Vector2, Vector3};

    pub(crate) fn paper_arm_l() -> PlanarArmConfig<f64, 2> {
        PlanarArmConfig {
            link_length_m: Vector2::new(0.70, 0.55),
            com_distance_m: Vector2::new(0.35, 0.275),
            mass_kg: Vector2::new(8.0, 4.0),
            inertia_kgm2: Vector2::new(0.32666666666666666, 0.10083333333333334),
            payload_kg: 2.5,
            gravity_mps2: 9.81,
            friction: Friction {
                alpha1: Vector2::new(5.0, 2.5),
                alpha2: Vector2::new(10.0, 5.0),
                alpha3: Vector2::new(20.0, 8.0),
                beta1: Vector2::new(100.0, 100.0),
                beta2: Vector2::new(10.0, 10.0),
                beta3: Vector2::new(100.0, 100.0),
            },
        }
    }

    /// (65)–(70) written out as in SPEC.md 1.2.
    #[allow(non_snake_case)]
    pub(crate) fn closed_form(
        p: &PlanarArmConfig<f64, 2>,
        q: Vector2<f64>,
        dq: Vector2<f64>,
    ) -> (Matrix2<f64>, Matrix2<f64>, Vector2<f64>) {
        let (L1, L2) = (p.link_length_m[0], p.link_length_m[1]);
        let (Lc1, Lc2) = (p.com_distance_m[0], p.com_distance_m[1]);
        let (m1, m2, mL) = (p.mass_kg[0], p.mass_kg[1], p.payload_kg);
        let (I1, I2, g) = (p.inertia_kgm2[0], p.inertia_kgm2[1], p.gravity_mps2);
        let c2 = q[1].cos();
        let m11 = I1
            + I2
            + m1 * Lc1 * Lc1
            + m2 * (L1 * L1 + Lc2 * Lc2 + 2.0 * L1 * Lc2 * c2)
            + mL * (L1 * L1 + L2 * L2 + 2.0 * L1 * L2 * c2);
        let m12 = I2 + m2 * (Lc2 * Lc2 + L1 * Lc2 * c2) + mL * (L2 * L2 + L1 * L2 * c2);
        let m22 = I2 + m2 * Lc2 * Lc2 + mL * L2 * L2;
        let h = (m2 * L1 * Lc2 + mL * L1 * L2) * q[1].sin();
        #[rustfmt::skip]
        let C = Matrix2::new(-h * dq[1], -h * (dq[0] + dq[1]),
                              h * dq[0],  0.0);
        let g2 = (m2 * Lc2 + mL * L2) * g * (q[0] + q[1]).cos();
        let g1 = (m1 * Lc1 + m2 * L1 + mL * L1) * g * q[0].cos() + g2;
        (Matrix2::new(m11, m12, m12, m22), C, Vector2::new(g1, g2))
    }

    fn rng_states(n: usize) -> impl Iterator<Item = [f64; 8]> {
        // Small deterministic LCG: the tests need spread, not statistics.
        let mut x: u64 = 0x2545_f491_4f6c_dd1d;
        (0..n).map(move |_| {
            core::array::from_fn(|_| {
                x = x
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((x >> 11) as f64 / (1u64 << 53) as f64) * 4.0 - 2.0
            })
        })
    }

    /// The 2 × 2 LDLᵀ solve of the fast forward dynamics agrees with the
    /// Cholesky solve, is backward stable (relative residual at rounding
    /// level up to cond 1e12, where Cramer's rule reached 1e-12 at cond
    /// 1e5), takes entries of any scale the Cholesky takes, and refuses
    /// what the Cholesky refuses.
    #[test]
    fn solve_spd2_matches_cholesky() {
        let mut worst: f64 = 0.0;
        for k in 0..20_000 {
            let t = f64::from(k) * 0.37;
            // Eigenvalues 1 and 10^-e (e up to 12), a rotation by t.
            let e = f64::from(k % 13);
            let (c, s) = (t.cos(), t.sin());
            let (l1, l2) = (1.0, 10f64.powf(-e));
            let m = Matrix2::new(
                l1 * c * c + l2 * s * s,
                (l1 - l2) * c * s,
                (l1 - l2) * c * s,
                l1 * s * s + l2 * c * c,
            );
            let r = Vector2::new((1.7 * t).cos(), (2.3 * t).sin());
            if let Some(x) = solve_spd2(&m, &r) {
                worst = worst.max((m * x - r).norm() / (m.norm() * x.norm()));
            }
        }
        assert!(worst < 2e-15, "relative residual {worst}");
        for scale in [1e200, 1e-300] {
            let m = Matrix2::new(2.0 * scale, 0.5 * scale, 0.5 * scale, scale);
            let r = Vector2::new(1.0, -1.0);
            let want = m.cholesky().unwrap().solve(&r);
            let have = solve_spd2(&m, &r).unwrap();
            assert!((have - want).norm() <= 1e-15 * want.norm(), "{scale}");
        }
        for k in 0..200 {
            let t = f64::from(k) * 0.37;
            let (a, d) = (1.0 + t.sin().abs() * 3.0, 0.2 + (1.3 * t).cos().powi(2));
            let b = 0.95 * (a * d).sqrt() * (0.7 * t).sin();
            let m = Matrix2::new(a, b, b, d);
            let r = Vector2::new(t.cos() * 10.0, -5.0 + t);
            let want = m.cholesky().unwrap().solve(&r);
            let have = solve_spd2(&m, &r).unwrap();
            let cond = m.norm() * m.try_inverse().unwrap().norm();
            assert!(
                (have - want).norm() <= 1e-14 * cond * want.norm().max(1.0),
                "{m} {r}"
            );
        }
        let r = Vector2::new(1.0, 1.0);
        for m in [
            Matrix2::new(1.0, 2.0, 2.0, 1.0),   // indefinite
            Matrix2::new(-1.0, 0.0, 0.0, -1.0), // negative definite
            Matrix2::new(1.0, 1.0, 1.0, 1.0),   // singular
            Matrix2::new(f64::NAN, 0.0, 0.0, 1.0),
        ] {
            assert!(
                m.cholesky().is_none() && solve_spd2(&m, &r).is_none(),
                "{m}"
            );
        }
        // The paper's nominal arm in f32: the accelerations of f64 to f32 accuracy.
        let arm64 = crate::paper::nominal_arm::<f64>();
        let arm32 = crate::paper::nominal_arm::<f32>();
        let (q, dq, tau) = (
            Vector2::new(1.1, 0.3),
            Vector2::new(0.2, -0.4),
            Vector2::new(80.0, -20.0),
        );
        let want = arm64.forward_dynamics(&q, &dq, &tau).unwrap();
        let have = arm32
            .forward_dynamics(&q.cast(), &dq.cast(), &tau.cast())
            .unwrap();
        assert!(
            (have.cast::<f64>() - want).norm() <= 1e-5 * want.norm(),
            "{have} {want}"
        );
    }

    #[test]
    fn two_link_matches_closed_form_65_70() {
        let p = paper_arm_l();
        let arm = p.build().unwrap();
        for s in rng_states(200) {
            let q = Vector2::new(s[0], s[1]);
            let dq = Vector2::new(s[2], s[3]);
            let (m, c, g) = closed_form(&p, q, dq);
            let have = arm.mass_matrix(&q);
            assert!((have - m).abs().max() < 1e-12, "M: have {have} want {m}");
            let have = arm.coriolis(&q, &dq);
            assert!((have - c).abs().max() < 1e-12, "C: have {have} want {c}");
            let have = arm.gravity(&q);
            assert!((have - g).abs().max() < 1e-12, "G: have {have} want {g}");
        }
    }

    fn three_link() -> PlanarArm<f64, 3> {
        PlanarArmConfig {
            link_length_m: Vector3::new(2.5, 1.6, 0.9),
            com_distance_m: Vector3::new(1.1, 0.7, 0.4),
            mass_kg: Vector3::new(400.0, 200.0, 150.0),
            inertia_kgm2: Vector3::new(210.0, 45.0, 12.0),
            payload_kg: 300.0,
            gravity_mps2: 9.81,
            friction: Friction::zero(),
        }
        .build()
        .unwrap()
    }

    /// Property 2: Ṁ − 2C is skew symmetric (Ṁ by central difference).
    fn check_skew<const N: usize>(
        arm: &PlanarArm<f64, N>,
        q: SVector<f64, N>,
        dq: SVector<f64, N>,
    ) {
        let h = 1e-6;
        let m_dot = (arm.mass_matrix(&(q + dq * h)) - arm.mass_matrix(&(q - dq * h))) / (2.0 * h);
        let n = m_dot - arm.coriolis(&q, &dq) * 2.0;
        let asym = (n + n.transpose()).abs().max();
        let scale = m_dot.abs().max().max(1.0);
        assert!(asym < 1e-7 * scale, "N + Nᵀ = {asym:e} (scale {scale:e})");
    }

    #[test]
    fn property_2_skew_symmetry() {
        let arm2 = paper_arm_l().build().unwrap();
        let arm3 = three_link();
        for s in rng_states(100) {
            check_skew(&arm2, Vector2::new(s[0], s[1]), Vector2::new(s[2], s[3]));
            check_skew(
                &arm3,
                Vector3::new(s[0], s[1], s[2]),
                Vector3::new(s[3], s[4], s[5]),
            );
        }
    }

    /// For n ≥ 3 the matrix C is not unique, the vector C q̇ is: compare it with
    /// the Lagrangian's Ṁ q̇ − ½ ∂(q̇ᵀ M q̇)/∂q, both from finite differences of M.
    #[test]
    fn coriolis_vector_matches_lagrangian() {
        let arm = three_link();
        let h = 1e-6;
        for s in rng_states(100) {
            let q = Vector3::new(s[0], s[1], s[2]);
            let dq = Vector3::new(s[3], s[4], s[5]);
            let m_dot =
                (arm.mass_matrix(&(q + dq * h)) - arm.mass_matrix(&(q - dq * h))) / (2.0 * h);
            let grad = Vector3::from_fn(|k, _| {
                let mut e = Vector3::zeros();
                e[k] = h;
                let ke = |qq: Vector3<f64>| (dq.transpose() * arm.mass_matrix(&qq) * dq)[0];
                (ke(q + e) - ke(q - e)) / (2.0 * h)
            });
            let want = m_dot * dq - grad * 0.5;
            let have = arm.coriolis(&q, &dq) * dq;
            assert!(
                (have - want).abs().max() < 1e-6 * want.abs().max().max(1.0),
                "C q̇ {have} vs {want}"
            );
        }
    }

    #[test]
    fn inverse_dynamics_matches_matrices() {
        let arm = three_link();
        for s in rng_states(50) {
            let q = Vector3::new(s[0], s[1], s[2]);
            let dq = Vector3::new(s[3], s[4], s[5]);
            let ddq = Vector3::new(s[6], s[7], s[0] * s[1]);
            let want = arm.mass_matrix(&q) * ddq
                + arm.coriolis(&q, &dq) * dq
                + arm.gravity(&q)
                + arm.friction(&dq);
            let have = arm.inverse_dynamics(&q, &dq, &ddq);
            assert!((have - want).abs().max() < 1e-9 * want.abs().max().max(1.0));
            let back = arm.forward_dynamics(&q, &dq, &have).unwrap();
            assert!(
                (back - ddq).abs().max() < 1e-9,
                "forward(inverse) = {back} want {ddq}"
            );
        }
    }

    /// The rate against a central difference along q(t) = q + t q̇ + t²/2 q̈ + t³/6 q⃛.
    #[test]
    fn inverse_dynamics_rate_matches_finite_difference() {
        let arm = paper_arm_l().build().unwrap();
        let arm3 = three_link();
        let h = 1e-5;
        for s in rng_states(100) {
            let (q, dq) = (Vector2::new(s[0], s[1]), Vector2::new(s[2], s[3]));
            let (a, j) = (Vector2::new(s[4], s[5]), Vector2::new(s[6], s[7]));
            let at = |t: f64| {
                let qt = q + dq * t + a * (t * t / 2.0) + j * (t * t * t / 6.0);
                let dqt = dq + a * t + j * (t * t / 2.0);
                let at = a + j * t;
                arm.inverse_dynamics(&qt, &dqt, &at)
            };
            let fd = (at(h) - at(-h)) / (2.0 * h);
            let have = arm.inverse_dynamics_rate(&q, &dq, &a, &j);
            let err = (have - fd).abs().max() / fd.abs().max().max(1.0);
            assert!(err < 1e-6, "rate {have} fd {fd} rel {err:e}");

            let (q3, dq3) = (
                Vector3::new(s[0], s[1], s[2]),
                Vector3::new(s[3], s[4], s[5]),
            );
            let (a3, j3) = (
                Vector3::new(s[6], s[7], s[0]),
                Vector3::new(s[1], s[2], s[3]),
            );
            let at3 = |t: f64| {
                arm3.inverse_dynamics(
                    &(q3 + dq3 * t + a3 * (t * t / 2.0) + j3 * (t * t * t / 6.0)),
                    &(dq3 + a3 * t + j3 * (t * t / 2.0)),
                    &(a3 + j3 * t),
                )
            };
            let fd = (at3(h) - at3(-h)) / (2.0 * h);
            let have = arm3.inverse_dynamics_rate(&q3, &dq3, &a3, &j3);
            let err = (have - fd).abs().max() / fd.abs().max().max(1.0);
            assert!(err < 1e-6, "3-link rate {have} fd {fd} rel {err:e}");
        }
    }

    #[test]
    fn scaled_model_scales_m_c_g_exactly() {
        let p = paper_arm_l();
        let (arm, nominal) = (p.build().unwrap(), p.scaled(0.6).build().unwrap());
        let (q, dq) = (Vector2::new(1.1, 0.3), Vector2::new(-0.4, 0.7));
        assert!(
            (nominal.mass_matrix(&q) - arm.mass_matrix(&q) * 0.6)
                .abs()
                .max()
                < 1e-12
        );
        assert!(
            (nominal.coriolis(&q, &dq) - arm.coriolis(&q, &dq) * 0.6)
                .abs()
                .max()
                < 1e-12
        );
        assert!((nominal.gravity(&q) - arm.gravity(&q) * 0.6).abs().max() < 1e-12);
        assert!(
            (nominal.friction(&dq) - arm.friction(&dq) * 0.6)
                .abs()
                .max()
                < 1e-12
        );
    }

    #[test]
    fn friction_slope_matches_finite_difference() {
        let f = paper_arm_l().friction;
        for s in rng_states(100) {
            let v = Vector2::new(s[0] * 0.1, s[1]);
            let h = 1e-7;
            let fd = (f.torque(&v.add_scalar(h)) - f.torque(&v.add_scalar(-h))) / (2.0 * h);
            let have = f.slope(&v);
            assert!(
                (have - fd).abs().max() < 1e-5 * fd.abs().max().max(1.0),
                "{have} vs {fd}"
            );
        }
    }

    #[test]
    fn validation_names_the_field() {
        let mut p = paper_arm_l();
        p.link_length_m[1] = 0.0;
        assert_eq!(
            p.validate(),
            Err(ConfigError::NonPositive("arm.link_length_m").in_joint(1))
        );
        let mut p = paper_arm_l();
        p.com_distance_m[0] = 0.8;
        assert_eq!(
            p.validate(),
            Err(ConfigError::OutOfRange("arm.com_distance_m"))
        );
        let mut p = paper_arm_l();
        p.payload_kg = f64::NAN;
        assert_eq!(p.validate(), Err(ConfigError::NonFinite("arm.payload_kg")));
        let mut p = paper_arm_l();
        p.friction.alpha3[0] = -1.0;
        assert_eq!(
            p.validate(),
            Err(ConfigError::Negative("arm.friction.alpha3").in_joint(0))
        );
    }
}
