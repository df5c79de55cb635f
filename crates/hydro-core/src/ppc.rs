//! Prescribed performance: the performance function μ(t) (16), the envelope
//! (17), the error transform z1 (20) and its gain ρ (21) (paper Section III-A,
//! SPEC.md 2.1).
//!
//! | symbol | field | meaning | unit |
//! |---|---|---|---|
//! | μ0, μ∞, κ | `mu0`, `mu_inf`, `kappa` | μ(t) = (μ0 − μ∞) e^(−κt) + μ∞ | 1, 1, 1/s |
//! | δ_i, δ̄_i | `delta_low`, `delta_up` | envelope −δ μ < e < δ̄ μ (17) | 1 |
//! | λ_i | | e_i / μ | 1 |
//! | z1_i | | ½ ln((λ+δ)/(δ̄−λ)) − ½ ln(δ/δ̄) (20) with the SPEC.md 2.1 shift | 1 |
//! | ρ_i | | (1/(2μ)) (1/(λ+δ) − 1/(λ−δ̄)) (21) | 1/rad |
//!
//! The shift −½ ln(δ/δ̄) makes z1 = 0 ⟺ e = 0 for asymmetric bounds; it is
//! zero for the paper's symmetric bounds and changes neither ż1 nor ρ.
//!
//! Outside the envelope (20) is undefined: λ is clamped into
//! (−δ + εδ, δ̄ − εδ̄) and the joint is flagged (SPEC.md 2.6).

// Every index in this module ranges over the joints 0..N of a fixed-size
// vector, or over the active nodes 0..count with count <= H checked at build:
// in range by construction.
#![allow(clippy::indexing_slicing)]

use crate::dynamics::half;
use crate::error::{check, ConfigError};
use crate::real::{c, exp, Real};
use nalgebra::SVector;

/// ε of the envelope clamp (SPEC.md 2.6) for f64.
pub const ENVELOPE_EPSILON: f64 = 1e-9;

/// Parameters of the prescribed performance function (dimensionless, the
/// paper's names).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct PpfConfig<T: Real, const N: usize> {
    /// μ0 = μ(0) (16).
    pub mu0: T,
    /// μ∞ = lim μ(t) (16), 0 < μ∞ < μ0.
    pub mu_inf: T,
    /// κ, the decay rate of μ (1/s) (16).
    pub kappa: T,
    /// δ_i: lower envelope factor (17).
    pub delta_low: SVector<T, N>,
    /// δ̄_i: upper envelope factor (17).
    pub delta_up: SVector<T, N>,
}

impl<T: Real, const N: usize> PpfConfig<T, N> {
    /// The paper's Section V values: μ0 = 0.8, μ∞ = 0.05, κ = 2, δ = δ̄ = 0.2.
    pub fn paper() -> Self {
        Self {
            mu0: c(0.8),
            mu_inf: c(0.05),
            kappa: c(2.0),
            delta_low: SVector::repeat(c(0.2)),
            delta_up: SVector::repeat(c(0.2)),
        }
    }

    /// Checks μ0 > μ∞ > 0 and κ, δ, δ̄ > 0 (16)–(17).
    ///
    /// # Errors
    /// `NonFinite`, `NonPositive` or `InvertedRange("ppf.mu0")` when μ0 ≤ μ∞.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check::positive(self.mu_inf, "ppf.mu_inf")?;
        check::positive(self.mu0, "ppf.mu0")?;
        check::positive(self.kappa, "ppf.kappa")?;
        check::all_positive(&self.delta_low, "ppf.delta_low")?;
        check::all_positive(&self.delta_up, "ppf.delta_up")?;
        if self.mu0 <= self.mu_inf {
            return Err(ConfigError::InvertedRange("ppf.mu0"));
        }
        Ok(())
    }

    /// Validates and precomputes.
    ///
    /// # Errors
    /// As [`validate`](Self::validate).
    pub fn build(&self) -> Result<PrescribedPerformance<T, N>, ConfigError> {
        self.validate()?;
        // NOTE: SPEC.md fixes ε = 1e-9. In f32, δ̄ − 1e-9·δ̄ rounds to δ̄ and the
        // logarithm of (20) would be infinite, so ε is raised to 8 machine
        // epsilons where the scalar cannot resolve 1e-9 (f32: 9.5e-7).
        let eps = c::<T>(ENVELOPE_EPSILON).max(T::default_epsilon() * c(8.0));
        let one = T::one();
        Ok(PrescribedPerformance {
            cfg: *self,
            lambda_lo: self.delta_low.map(|d| -d * (one - eps)),
            lambda_hi: self.delta_up.map(|d| d * (one - eps)),
            shift: self
                .delta_low
                .zip_map(&self.delta_up, |lo, up| half::<T>() * (lo / up).ln()),
        })
    }
}

/// The error transform and its first two time derivatives, per joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transformed<T: Real, const N: usize> {
    /// μ(t).
    pub mu: T,
    /// z1 (20).
    pub z1: SVector<T, N>,
    /// ż1 = ρ (ė − e μ̇/μ) (21).
    pub dz1: SVector<T, N>,
    /// z̈1, with the ë supplied by the caller.
    pub ddz1: SVector<T, N>,
    /// ρ (21), the diagonal.
    pub rho: SVector<T, N>,
    /// ρ̇.
    pub drho: SVector<T, N>,
    /// Joints whose error lay outside the envelope (λ clamped).
    pub violated: [bool; N],
}

/// A validated prescribed performance function (built from [`PpfConfig`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PrescribedPerformance<T: Real, const N: usize> {
    cfg: PpfConfig<T, N>,
    lambda_lo: SVector<T, N>,
    lambda_hi: SVector<T, N>,
    shift: SVector<T, N>,
}

impl<T: Real, const N: usize> PrescribedPerformance<T, N> {
    /// The configuration it was built from.
    pub fn config(&self) -> &PpfConfig<T, N> {
        &self.cfg
    }

    /// μ(t), μ̇(t), μ̈(t) of (16).
    ///
    /// ```
    /// let ppf = hydro_core::PpfConfig::<f64, 2>::paper().build()?;
    /// let (mu, dmu, _) = ppf.mu(0.0);
    /// assert_eq!(mu, 0.8);
    /// assert!((dmu + 2.0 * 0.75).abs() < 1e-15); // μ̇(0) = −κ (μ0 − μ∞)
    /// assert!((ppf.mu(100.0).0 - 0.05).abs() < 1e-15);
    /// # Ok::<(), hydro_core::ConfigError>(())
    /// ```
    pub fn mu(&self, t: T) -> (T, T, T) {
        let a = (self.cfg.mu0 - self.cfg.mu_inf) * exp(-self.cfg.kappa * t);
        let k = self.cfg.kappa;
        (a + self.cfg.mu_inf, -k * a, k * k * a) // (16)
    }

    /// Per joint, whether e lies strictly inside the envelope (17) at time t
    /// (Remark 1 at t = 0).
    pub fn contains(&self, e: &SVector<T, N>, t: T) -> [bool; N] {
        let (mu, _, _) = self.mu(t);
        core::array::from_fn(|i| {
            let (lo, up, ei) = (self.cfg.delta_low[i], self.cfg.delta_up[i], e[i]);
            -lo * mu < ei && ei < up * mu
        })
    }

    /// The envelope's bounds at t: (−δ μ(t), δ̄ μ(t)) per joint.
    pub fn bounds(&self, t: T) -> (SVector<T, N>, SVector<T, N>) {
        let (mu, _, _) = self.mu(t);
        (-self.cfg.delta_low * mu, self.cfg.delta_up * mu)
    }

    /// z1 (20) alone (with the clamp).
    ///
    /// ```
    /// use hydro_core::na::Vector2;
    /// let ppf = hydro_core::PpfConfig::<f64, 2>::paper().build()?;
    /// let z1 = ppf.z1(&Vector2::new(0.0, 0.08), 0.0);
    /// assert_eq!(z1[0], 0.0);
    /// // λ = 0.1: ½ ln(0.3 / 0.1)
    /// assert!((z1[1] - 0.5 * 3.0_f64.ln()).abs() < 1e-15);
    /// # Ok::<(), hydro_core::ConfigError>(())
    /// ```
    pub fn z1(&self, e: &SVector<T, N>, t: T) -> SVector<T, N> {
        let (mu, _, _) = self.mu(t);
        SVector::from_fn(|i, _| {
            let lambda = self.clamp_lambda(e[i] / mu, i).0;
            self.z1_of_lambda(lambda, i)
        })
    }

    /// The inverse of (20): the error e with transformed error z1 at time t.
    pub fn inverse(&self, z1: &SVector<T, N>, t: T) -> SVector<T, N> {
        let (mu, _, _) = self.mu(t);
        let two: T = c(2.0);
        SVector::from_fn(|i, _| {
            let (lo, up) = (self.cfg.delta_low[i], self.cfg.delta_up[i]);
            let w = exp(two * (z1[i] + self.shift[i]));
            // (λ + δ) = w (δ̄ − λ)  ⇒  λ = (w δ̄ − δ)/(1 + w); written with
            // 1/w for large w so that it stays finite.
            let lambda = if w > T::one() {
                (up - lo / w) / (T::one() + T::one() / w)
            } else {
                (w * up - lo) / (T::one() + w)
            };
            lambda * mu
        })
    }

    #[inline]
    fn clamp_lambda(&self, lambda: T, i: usize) -> (T, bool) {
        let (lo, hi) = (self.lambda_lo[i], self.lambda_hi[i]);
        if lambda < lo {
            (lo, true)
        } else if lambda > hi {
            (hi, true)
        } else {
            (lambda, false)
        }
    }

    #[inline]
    fn z1_of_lambda(&self, lambda: T, i: usize) -> T {
        let (lo, up) = (self.cfg.delta_low[i], self.cfg.delta_up[i]);
        half::<T>() * ((lambda + lo) / (up - lambda)).ln() - self.shift[i] // (20), SPEC.md 2.1 shift
    }

    /// z1, ż1, z̈1, ρ and ρ̇ at time t for error e with rates ė, ë.
    ///
    /// ```
    /// use hydro_core::na::Vector1;
    /// let ppf = hydro_core::PpfConfig::<f64, 1>::paper().build()?;
    /// let tr = ppf.transform(&Vector1::zeros(), &Vector1::new(1.0), &Vector1::zeros(), 0.0);
    /// // In the middle of a symmetric envelope ρ = 2/(μ (δ + δ̄)) (Property 3's minimum).
    /// assert!((tr.rho[0] - 2.0 / (0.8 * 0.4)).abs() < 1e-12);
    /// assert!((tr.dz1[0] - tr.rho[0]).abs() < 1e-12); // ż1 = ρ ė at e = 0
    /// # Ok::<(), hydro_core::ConfigError>(())
    /// ```
    pub fn transform(
        &self,
        e: &SVector<T, N>,
        de: &SVector<T, N>,
        dde: &SVector<T, N>,
        t: T,
    ) -> Transformed<T, N> {
        let (mu, dmu, ddmu) = self.mu(t);
        let mut out = Transformed {
            mu,
            z1: SVector::zeros(),
            dz1: SVector::zeros(),
            ddz1: SVector::zeros(),
            rho: SVector::zeros(),
            drho: SVector::zeros(),
            violated: [false; N],
        };
        let one = T::one();
        for i in 0..N {
            let (lo, up) = (self.cfg.delta_low[i], self.cfg.delta_up[i]);
            let (lambda, violated) = self.clamp_lambda(e[i] / mu, i);
            {
                out.violated[i] = violated;
            }
            let (a, b) = (one / (lambda + lo), one / (up - lambda));
            let g = half::<T>() * (a + b); // dz1/dλ
            let dg = half::<T>() * (b * b - a * a); // d²z1/dλ²
            let rho = g / mu; // (21)
                              // v = ė − e μ̇/μ, so that ż1 = ρ v (21) and λ̇ = v/μ.
            let v = de[i] - e[i] * dmu / mu;
            let dv = dde[i] - (de[i] * dmu + e[i] * ddmu) / mu + e[i] * dmu * dmu / (mu * mu);
            let dlambda = v / mu;
            let drho = (dg * dlambda * mu - g * dmu) / (mu * mu);
            out.z1[i] = self.z1_of_lambda(lambda, i); // (20)
            out.rho[i] = rho;
            out.drho[i] = drho;
            out.dz1[i] = rho * v; // (21)
            out.ddz1[i] = drho * v + rho * dv;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;
    use proptest::prelude::*;

    fn asym() -> PrescribedPerformance<f64, 2> {
        PpfConfig {
            mu0: 0.8,
            mu_inf: 0.05,
            kappa: 2.0,
            delta_low: Vector2::new(0.2, 0.1),
            delta_up: Vector2::new(0.2, 0.4),
        }
        .build()
        .unwrap()
    }

    #[test]
    fn mu_rates_match_finite_difference() {
        let p = asym();
        for k in 0..40 {
            let t = 0.1 * k as f64;
            let h = 1e-5;
            let fd1 = (p.mu(t + h).0 - p.mu(t - h).0) / (2.0 * h);
            let fd2 = (p.mu(t + h).1 - p.mu(t - h).1) / (2.0 * h);
            assert!((p.mu(t).1 - fd1).abs() < 1e-8, "μ̇ at {t}");
            assert!((p.mu(t).2 - fd2).abs() < 1e-8, "μ̈ at {t}");
        }
    }

    /// ρ against dz1/dt along e(t) = e0 + t ė + t²/2 ë, and ż1, z̈1 too.
    #[test]
    fn rho_and_rates_match_finite_difference() {
        let p = asym();
        let h = 1e-6;
        for (e0, de, dde, t) in [
            (
                Vector2::new(0.05, -0.02),
                Vector2::new(0.3, 0.1),
                Vector2::new(-1.0, 2.0),
                0.3,
            ),
            (
                Vector2::new(-0.1, 0.1),
                Vector2::new(-0.2, 0.4),
                Vector2::new(0.5, 0.0),
                0.1,
            ),
            (
                Vector2::new(0.004, -0.003),
                Vector2::new(0.01, 0.02),
                Vector2::new(0.1, 0.2),
                3.0,
            ),
        ] {
            let at = |s: f64| {
                p.transform(
                    &(e0 + de * s + dde * (s * s / 2.0)),
                    &(de + dde * s),
                    &dde,
                    t + s,
                )
            };
            let (tp, tm, t0) = (at(h), at(-h), at(0.0));
            let dz1_fd = (tp.z1 - tm.z1) / (2.0 * h);
            let ddz1_fd = (tp.dz1 - tm.dz1) / (2.0 * h);
            let drho_fd = (tp.rho - tm.rho) / (2.0 * h);
            for i in 0..2 {
                let rel = |have: f64, want: f64| (have - want).abs() / want.abs().max(1e-3);
                assert!(
                    rel(t0.dz1[i], dz1_fd[i]) < 1e-6,
                    "ż1: have {} want {}",
                    t0.dz1[i],
                    dz1_fd[i]
                );
                assert!(
                    rel(t0.ddz1[i], ddz1_fd[i]) < 1e-5,
                    "z̈1: have {} want {}",
                    t0.ddz1[i],
                    ddz1_fd[i]
                );
                assert!(
                    rel(t0.drho[i], drho_fd[i]) < 1e-5,
                    "ρ̇: have {} want {}",
                    t0.drho[i],
                    drho_fd[i]
                );
                // ρ is ∂z1/∂e: check it directly too.
                let mut ep = e0;
                ep[i] += 1e-7;
                let mut em = e0;
                em[i] -= 1e-7;
                let dz_de = (p.z1(&ep, t)[i] - p.z1(&em, t)[i]) / 2e-7;
                assert!(
                    rel(t0.rho[i], dz_de) < 1e-6,
                    "ρ: have {} want {}",
                    t0.rho[i],
                    dz_de
                );
            }
        }
    }

    #[test]
    fn shift_makes_zero_error_zero_z1() {
        let p = asym();
        let z1 = p.z1(&Vector2::zeros(), 1.0);
        assert!(z1.abs().max() < 1e-15, "{z1}");
    }

    #[test]
    fn property_3_minimum_of_rho() {
        // ρ_i ≥ 2/(μ (δ_i + δ̄_i)), with equality at the middle of the envelope.
        let p = asym();
        let t = 0.5;
        let mu = p.mu(t).0;
        for k in 1..200 {
            let lambda = -0.1 + 0.5 * k as f64 / 200.0; // spans (−δ, δ̄) of joint 2
            let e = Vector2::new(0.0, lambda * mu);
            let tr = p.transform(&e, &Vector2::zeros(), &Vector2::zeros(), t);
            assert!(
                tr.rho[1] >= 2.0 / (mu * 0.5) * (1.0 - 1e-12),
                "λ {lambda}: ρ {}",
                tr.rho[1]
            );
        }
    }

    #[test]
    fn clamp_outside_envelope_is_finite_and_flagged() {
        let p = asym();
        for e in [
            Vector2::new(10.0, -10.0),
            Vector2::new(0.16, -0.08),
            Vector2::new(-1e300, 1e300),
        ] {
            let tr = p.transform(&e, &Vector2::new(1.0, 1.0), &Vector2::zeros(), 0.0);
            assert!(
                tr.z1.iter().chain(tr.rho.iter()).all(|x| x.is_finite()),
                "{e}: {tr:?}"
            );
            assert_eq!(tr.violated, [true, true], "{e}");
        }
        // And in f32, where ε = 1e-9 would round away.
        let p32 = PpfConfig::<f32, 2>::paper().build().unwrap();
        let tr = p32.transform(
            &Vector2::new(5.0, -5.0),
            &Vector2::zeros(),
            &Vector2::zeros(),
            0.0,
        );
        assert!(
            tr.z1.iter().chain(tr.rho.iter()).all(|x| x.is_finite()),
            "{tr:?}"
        );
    }

    #[test]
    fn validate_rules() {
        let mut c = PpfConfig::<f64, 2>::paper();
        c.mu0 = 0.05;
        assert_eq!(c.validate(), Err(ConfigError::InvertedRange("ppf.mu0")));
        let mut c = PpfConfig::<f64, 2>::paper();
        c.delta_up[1] = 0.0;
        assert_eq!(c.validate(), Err(ConfigError::NonPositive("ppf.delta_up")));
        let mut c = PpfConfig::<f64, 2>::paper();
        c.kappa = f64::INFINITY;
        assert_eq!(c.validate(), Err(ConfigError::NonFinite("ppf.kappa")));
    }

    proptest! {
        /// Round trip e → z1 → e inside the envelope, for f64 and f32.
        #[test]
        fn round_trip(l1 in -0.999f64..0.999, l2 in -0.999f64..0.999, t in 0.0f64..10.0) {
            let p = asym();
            let mu = p.mu(t).0;
            // map l ∈ (−1, 1) into (−δ, δ̄)
            let e = Vector2::new(l1 * 0.2 * mu, if l2 < 0.0 { l2 * 0.1 } else { l2 * 0.4 } * mu);
            let back = p.inverse(&p.z1(&e, t), t);
            prop_assert!((back - e).abs().max() < 1e-12, "e {} back {}", e, back);

            let p32 = PpfConfig::<f32, 2> { mu0: 0.8, mu_inf: 0.05, kappa: 2.0,
                delta_low: Vector2::new(0.2, 0.1), delta_up: Vector2::new(0.2, 0.4) }.build().unwrap();
            let e32 = e.map(|x| x as f32);
            let back = p32.inverse(&p32.z1(&e32, t as f32), t as f32);
            prop_assert!((back - e32).abs().max() < 1e-5 * mu as f32 + 1e-7, "f32 e {} back {}", e32, back);
        }

        /// Inside the envelope z1 is finite and grows monotonically with e; it is
        /// bounded by the clamp outside.
        #[test]
        fn z1_finite_and_monotone(e in -5.0f64..5.0, t in 0.0f64..10.0) {
            let p = asym();
            let z = p.z1(&Vector2::new(e, e), t);
            let z2 = p.z1(&Vector2::new(e + 1e-6, e + 1e-6), t);
            prop_assert!(z.iter().all(|x| x.is_finite()));
            prop_assert!(z2[0] >= z[0] && z2[1] >= z[1]);
            prop_assert!(z.abs().max() < 12.0, "clamped |z1| ≤ ½ ln(2/ε) ≈ 10.7: {}", z);
        }
    }
}
