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
//! Outside the envelope (20) is undefined. What the transform does there is
//! the [`EdgePolicy`] (not in the paper):
//!
//! - **Relaxed** (the default): a relaxed barrier. Each logarithm of (20),
//!   ln x with x = λ + δ or δ̄ − λ, is kept for x ≥ k = m δ (m the margin:
//!   within (1 − m) of each bound) and continued below k by
//!
//!   ```text
//!   L(x) = ln k − 2s + 1 − e^(−s),   s = (k − x)/k ≥ 0,
//!   L'(x) = (2 − e^(−s))/k,          L''(x) = −e^(−s)/k²,
//!   ```
//!
//!   which matches ln x with its first two derivatives at x = k (so z1, ż1,
//!   z̈1 and ρ, ρ̇ are continuous: α̇2 stays exact), is defined for every x,
//!   and has a slope between 1/k and 2/k. So z1 is a strictly increasing,
//!   C² function of e for every error, ρ (21) is bounded by
//!   (1/k_lo + 1/k_up)/μ for every error (each slope is at most 2/k), and
//!   z1 grows linearly beyond the threshold: the law's position feedback,
//!   k1 z1/ρ in (33), keeps growing with the error instead of vanishing as
//!   it does at the clamp. Inside the threshold the transform is (20)–(21)
//!   exactly, bit for bit.
//! - **Clamp**: SPEC.md 2.6's policy: λ is clamped into (−δ + εδ, δ̄ − εδ̄)
//!   (ε = 1e-9 in f64) and the joint is flagged; the controller holds the
//!   joint's adaptation while it is outside.
//!
//! | symbol | field | meaning | unit |
//! |---|---|---|---|
//! | m | `EdgePolicy::Relaxed::margin` | the relaxed barrier starts at \|λ\| = (1 − m) δ | 1 |
//! | k | | m δ_i (lower bound) or m δ̄_i (upper) | 1 |
//!
//! The choice of the default and what was measured with it are in
//! `docs/edge-safety.md`.

// The envelope indexes its per-joint bounds, thresholds and shifts by
// joint 0..N: in range by construction.
#![allow(clippy::indexing_slicing)]

use crate::dynamics::half;
use crate::error::{check, ConfigError};
use crate::real::{c, exp, Real};
use nalgebra::SVector;

/// ε of the envelope clamp (SPEC.md 2.6) for f64.
pub const ENVELOPE_EPSILON: f64 = 1e-9;

/// Default margin m of the relaxed barrier: (20) is kept for |λ| up to
/// (1 − m) δ (see the module docs and `docs/edge-safety.md`).
pub const RELAXED_MARGIN: f64 = 0.2;

/// The smallest margin m accepted: ρ stays below 2/(m δ μ∞), 200/(δ μ∞).
pub const RELAXED_MARGIN_MIN: f64 = 0.01;

/// The largest margin m accepted: the paper's law is kept up to half the
/// envelope.
pub const RELAXED_MARGIN_MAX: f64 = 0.5;

/// What the transform does at and beyond the envelope's edge (not in the
/// paper: see the module docs).
///
/// ```
/// use hydro_core::ppc::EdgePolicy;
/// assert_eq!(EdgePolicy::<f64>::default(), EdgePolicy::Relaxed { margin: 0.2 });
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(rename_all = "kebab-case", deny_unknown_fields)
)]
pub enum EdgePolicy<T: Real> {
    /// The relaxed barrier: (20) continued beyond |λ| = (1 − m) δ so that z1
    /// and ρ are finite, C² and of bounded slope for every error.
    Relaxed {
        /// m ∈ (0, 1).
        margin: T,
    },
    /// SPEC.md 2.6's clamp of λ by ε, with the joint's adaptation held.
    Clamp,
}

impl<T: Real> Default for EdgePolicy<T> {
    /// `Relaxed` with [`RELAXED_MARGIN`].
    fn default() -> Self {
        EdgePolicy::Relaxed {
            margin: c(RELAXED_MARGIN),
        }
    }
}

/// Parameters of the prescribed performance function (dimensionless, the
/// paper's names).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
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
    /// What the transform does at the envelope's edge (not in the paper);
    /// the relaxed barrier at [`RELAXED_MARGIN`] if a file leaves it out.
    #[cfg_attr(feature = "serde", serde(default = "EdgePolicy::default"))]
    pub edge: EdgePolicy<T>,
}

impl<T: Real, const N: usize> PpfConfig<T, N> {
    /// The paper's Section V values: μ0 = 0.8, μ∞ = 0.05, κ = 2, δ = δ̄ = 0.2,
    /// with the default edge policy.
    pub fn paper() -> Self {
        Self {
            mu0: c(0.8),
            mu_inf: c(0.05),
            kappa: c(2.0),
            delta_low: SVector::repeat(c(0.2)),
            delta_up: SVector::repeat(c(0.2)),
            edge: EdgePolicy::default(),
        }
    }

    /// Checks μ0 > μ∞ > 0 and κ, δ, δ̄ > 0 (16)–(17), and
    /// [`RELAXED_MARGIN_MIN`] ≤ m ≤ [`RELAXED_MARGIN_MAX`] for the relaxed
    /// barrier (a smaller m brings back the near-singular ρ of the clamp:
    /// ρ ≤ 2/(m δ μ∞) grows without bound as m → 0).
    ///
    /// # Errors
    /// `NonFinite`, `NonPositive` or `InvertedRange("ppf.mu_inf")` when
    /// μ∞ ≥ μ0 (the final width, the lower bound, names the error: raising
    /// `mu_inf` to or above `mu0` is the usual way to get there);
    /// `OutOfRange("ppf.edge.relaxed.margin")` when m is outside its range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check::positive(self.mu_inf, "ppf.mu_inf")?;
        check::positive(self.mu0, "ppf.mu0")?;
        check::positive(self.kappa, "ppf.kappa")?;
        check::all_positive(&self.delta_low, "ppf.delta_low")?;
        check::all_positive(&self.delta_up, "ppf.delta_up")?;
        if self.mu0 <= self.mu_inf {
            return Err(ConfigError::InvertedRange("ppf.mu_inf"));
        }
        if let EdgePolicy::Relaxed { margin } = self.edge {
            check::positive(margin, "ppf.edge.relaxed.margin")?;
            if margin < c(RELAXED_MARGIN_MIN) || margin > c(RELAXED_MARGIN_MAX) {
                return Err(ConfigError::OutOfRange("ppf.edge.relaxed.margin"));
            }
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
        let m = match self.edge {
            EdgePolicy::Relaxed { margin } => margin,
            EdgePolicy::Clamp => T::zero(),
        };
        Ok(PrescribedPerformance {
            cfg: *self,
            lambda_lo: self.delta_low.map(|d| -d * (one - eps)),
            lambda_hi: self.delta_up.map(|d| d * (one - eps)),
            k_lo: self.delta_low * m,
            k_up: self.delta_up * m,
            shift: self
                .delta_low
                .zip_map(&self.delta_up, |lo, up| half::<T>() * (lo / up).ln()),
        })
    }
}

/// The error transform and its first two time derivatives, per joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transformed<T: Real, const N: usize> {
    /// μ(t) (16).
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
    /// Joints whose error lay at or outside the envelope (17).
    pub violated: [bool; N],
    /// Joints beyond the relaxed barrier's threshold |λ| = (1 − m) δ, where
    /// (20) is continued (never with [`EdgePolicy::Clamp`]).
    pub relaxed: [bool; N],
    /// The envelope's use per joint: λ/δ̄ for e ≥ 0, −λ/δ below (1 at the
    /// bound, beyond 1 outside; of the measured error, before any clamp).
    pub usage: SVector<T, N>,
}

/// A validated prescribed performance function (built from [`PpfConfig`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PrescribedPerformance<T: Real, const N: usize> {
    cfg: PpfConfig<T, N>,
    lambda_lo: SVector<T, N>,
    lambda_hi: SVector<T, N>,
    /// The relaxed barrier's thresholds k = m δ, m δ̄ (zero for the clamp).
    k_lo: SVector<T, N>,
    k_up: SVector<T, N>,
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

    /// z1 (20) alone (with the edge policy).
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
        SVector::from_fn(|i, _| self.shape(e[i] / mu, i).z1)
    }

    /// The inverse of (20) inside the envelope: the error e with transformed
    /// error z1 at time t (the relaxed continuation is not inverted).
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

    /// z1 and its first two derivatives in λ for joint i, under the edge
    /// policy (see the module docs).
    #[inline]
    fn shape(&self, lambda: T, i: usize) -> Shape<T> {
        let (lo, up) = (self.cfg.delta_low[i], self.cfg.delta_up[i]);
        let one = T::one();
        let violated = !(lambda > -lo && lambda < up);
        let (x1, x2) = (lambda + lo, up - lambda);
        let (k1, k2) = (self.k_lo[i], self.k_up[i]);
        let relaxed =
            matches!(self.cfg.edge, EdgePolicy::Relaxed { .. }) && !(x1 >= k1 && x2 >= k2);
        if relaxed {
            let (l1, d1, dd1) = relaxed_ln(x1, k1);
            let (l2, d2, dd2) = relaxed_ln(x2, k2);
            return Shape {
                z1: half::<T>() * (l1 - l2) - self.shift[i], // (20), relaxed
                g: half::<T>() * (d1 + d2),                  // dz1/dλ
                dg: half::<T>() * (dd1 - dd2),               // d²z1/dλ²
                violated,
                relaxed: true,
            };
        }
        // The paper's (20) and its derivatives (λ clamped for the clamp
        // policy; inside the threshold for the relaxed one, where the clamp
        // never acts).
        let (lambda, clamped) = self.clamp_lambda(lambda, i);
        let (a, b) = (one / (lambda + lo), one / (up - lambda));
        Shape {
            z1: half::<T>() * ((lambda + lo) / (up - lambda)).ln() - self.shift[i], // (20), SPEC.md 2.1 shift
            g: half::<T>() * (a + b),                                               // dz1/dλ
            dg: half::<T>() * (b * b - a * a),                                      // d²z1/dλ²
            violated: violated || clamped,
            relaxed: false,
        }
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
        let (mu, dmu, ddmu) = self.mu(t); // (16)
        let j: [Joint<T>; N] = core::array::from_fn(|i| {
            let lambda = e[i] / mu;
            let sh = self.shape(lambda, i);
            let usage = if lambda >= T::zero() {
                lambda / self.cfg.delta_up[i]
            } else {
                -lambda / self.cfg.delta_low[i]
            };
            let (g, dg) = (sh.g, sh.dg); // dz1/dλ, d²z1/dλ²
            let rho = g / mu; // (21)
                              // v = ė − e μ̇/μ, so that ż1 = ρ v (21) and λ̇ = v/μ.
            let v = de[i] - e[i] * dmu / mu;
            let dv = dde[i] - (de[i] * dmu + e[i] * ddmu) / mu + e[i] * dmu * dmu / (mu * mu);
            let dlambda = v / mu;
            let drho = (dg * dlambda * mu - g * dmu) / (mu * mu);
            Joint {
                z1: sh.z1, // (20)
                rho,
                drho,
                dz1: rho * v, // (21)
                ddz1: drho * v + rho * dv,
                usage,
                violated: sh.violated,
                relaxed: sh.relaxed,
            }
        });
        Transformed {
            mu,
            z1: SVector::from_fn(|i, _| j[i].z1),
            dz1: SVector::from_fn(|i, _| j[i].dz1),
            ddz1: SVector::from_fn(|i, _| j[i].ddz1),
            rho: SVector::from_fn(|i, _| j[i].rho),
            drho: SVector::from_fn(|i, _| j[i].drho),
            violated: core::array::from_fn(|i| j[i].violated),
            relaxed: core::array::from_fn(|i| j[i].relaxed),
            usage: SVector::from_fn(|i, _| j[i].usage),
        }
    }
}

/// One joint's part of [`Transformed`] (internal).
#[derive(Debug, Clone, Copy)]
struct Joint<T> {
    z1: T,
    dz1: T,
    ddz1: T,
    rho: T,
    drho: T,
    usage: T,
    violated: bool,
    relaxed: bool,
}

/// z1 and its derivatives in λ at one instant (internal).
#[derive(Debug, Clone, Copy)]
struct Shape<T> {
    z1: T,
    g: T,
    dg: T,
    violated: bool,
    relaxed: bool,
}

/// ln x and its first two derivatives for x ≥ k, and the relaxed barrier's
/// continuation below k (module docs): L = ln k − 2s + 1 − e^(−s),
/// L' = (2 − e^(−s))/k, L'' = −e^(−s)/k², s = (k − x)/k.
#[inline]
fn relaxed_ln<T: Real>(x: T, k: T) -> (T, T, T) {
    let one = T::one();
    if x >= k {
        let r = one / x;
        return (x.ln(), r, -r * r);
    }
    let s = (k - x) / k;
    let q = exp(-s);
    let two: T = c(2.0);
    (k.ln() - two * s + one - q, (two - q) / k, -q / (k * k))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;
    use proptest::prelude::*;

    fn asym_with(edge: EdgePolicy<f64>) -> PrescribedPerformance<f64, 2> {
        PpfConfig {
            mu0: 0.8,
            mu_inf: 0.05,
            kappa: 2.0,
            delta_low: Vector2::new(0.2, 0.1),
            delta_up: Vector2::new(0.2, 0.4),
            edge,
        }
        .build()
        .unwrap()
    }

    fn asym() -> PrescribedPerformance<f64, 2> {
        asym_with(EdgePolicy::default())
    }

    fn clamp() -> PrescribedPerformance<f64, 2> {
        asym_with(EdgePolicy::Clamp)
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
            // Beyond the relaxed barrier's threshold (λ/δ = 0.95, −1.4) and
            // far beyond the envelope (λ/δ̄ = 3, −8).
            (
                Vector2::new(0.95 * 0.2 * 0.26, -1.4 * 0.1 * 0.26),
                Vector2::new(0.02, -0.05),
                Vector2::new(0.3, 0.1),
                0.8,
            ),
            (
                Vector2::new(-8.0 * 0.2 * 0.0632, 3.0 * 0.4 * 0.0632),
                Vector2::new(-0.3, 0.2),
                Vector2::new(1.0, -2.0),
                2.0,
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
        let p = clamp();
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
            assert_eq!(tr.relaxed, [false, false], "{e}");
        }
        // And in f32, where ε = 1e-9 would round away.
        let p32 = PpfConfig::<f32, 2> {
            edge: EdgePolicy::Clamp,
            ..PpfConfig::paper()
        }
        .build()
        .unwrap();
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
        assert_eq!(c.validate(), Err(ConfigError::InvertedRange("ppf.mu_inf")));
        // Issue 13: μ∞ raised above μ0 blamed `ppf.mu0`.
        let mut c = PpfConfig::<f64, 2>::paper();
        c.mu_inf = 0.9;
        assert_eq!(c.validate(), Err(ConfigError::InvertedRange("ppf.mu_inf")));
        let mut c = PpfConfig::<f64, 2>::paper();
        c.delta_up[1] = 0.0;
        assert_eq!(
            c.validate(),
            Err(ConfigError::NonPositive("ppf.delta_up").in_joint(1))
        );
        let mut c = PpfConfig::<f64, 2>::paper();
        c.kappa = f64::INFINITY;
        assert_eq!(c.validate(), Err(ConfigError::NonFinite("ppf.kappa")));
        for (m, err) in [
            (0.0, ConfigError::NonPositive("ppf.edge.relaxed.margin")),
            (1.0, ConfigError::OutOfRange("ppf.edge.relaxed.margin")),
            (0.6, ConfigError::OutOfRange("ppf.edge.relaxed.margin")),
            (5e-324, ConfigError::OutOfRange("ppf.edge.relaxed.margin")),
            (1e-12, ConfigError::OutOfRange("ppf.edge.relaxed.margin")),
            (f64::NAN, ConfigError::NonFinite("ppf.edge.relaxed.margin")),
        ] {
            let c = PpfConfig::<f64, 2> {
                edge: EdgePolicy::Relaxed { margin: m },
                ..PpfConfig::paper()
            };
            assert_eq!(c.validate(), Err(err), "m = {m}");
        }
    }

    /// Inside the relaxed barrier's threshold the transform is the paper's
    /// (the clamp policy's, which does not act there), bit for bit.
    #[test]
    fn relaxed_is_the_paper_inside_the_threshold() {
        let (r, c) = (asym(), clamp());
        for k in 0..=400 {
            let inside = 0.999 * (1.0 - RELAXED_MARGIN);
            let l = -inside + 2.0 * inside * k as f64 / 400.0; // λ/δ inside the threshold
            let t = 0.01 * k as f64;
            let mu = r.mu(t).0;
            let e = Vector2::new(l * 0.2 * mu, if l < 0.0 { l * 0.1 } else { l * 0.4 } * mu);
            let (de, dde) = (Vector2::new(0.3, -0.2), Vector2::new(1.0, 2.0));
            let (a, b) = (r.transform(&e, &de, &dde, t), c.transform(&e, &de, &dde, t));
            assert_eq!(a, b, "λ/δ = {l}");
            assert_eq!(a.relaxed, [false, false]);
        }
    }

    /// The continuation matches ln x with its first two derivatives at the
    /// threshold (C²), has a slope between 1/k and 2/k, and keeps z1 finite
    /// and increasing for any error.
    #[test]
    fn relaxed_barrier_is_c2_monotone_and_of_bounded_slope() {
        for k in [0.02f64, 1e-3, 0.3] {
            let (below, at) = (relaxed_ln(k * (1.0 - 1e-9), k), relaxed_ln(k, k));
            assert!((below.0 - at.0).abs() < 1e-8, "value at {k}");
            assert!((below.1 - at.1).abs() < 1e-7 * at.1, "slope at {k}");
            assert!(
                (below.2 - at.2).abs() < 1e-6 * at.2.abs(),
                "curvature at {k}"
            );
            let mut last = f64::INFINITY;
            for j in 0..2000 {
                let x = k - 1e-3 * (j as f64).powi(3); // down to −8 k·1e6
                let (l, d, dd) = relaxed_ln(x, k);
                assert!(l.is_finite() && l < last, "{x}");
                assert!(d >= 1.0 / k && d <= 2.0 / k, "slope {d} at {x}");
                assert!(dd <= 0.0 && dd >= -(1.0 + 1e-12) / (k * k));
                last = l;
            }
        }
        let p = asym();
        let t = 5.0;
        let mu = p.mu(t).0;
        let mut last = f64::NEG_INFINITY;
        for j in -2000..=2000 {
            let e = 1e-3 * j as f64; // up to ±2 rad, 100× the envelope
            let tr = p.transform(&Vector2::new(e, e), &Vector2::zeros(), &Vector2::zeros(), t);
            assert!(tr.z1[0] > last, "z1 not increasing at e = {e}");
            last = tr.z1[0];
            // ρ ≤ (1/(2μ)) (2/k + 2/k) with k = m δ on joint 1.
            assert!(
                tr.rho[0] <= 2.0 / (mu * RELAXED_MARGIN * 0.2) && tr.rho[0] > 0.0,
                "ρ {} at {e}",
                tr.rho[0]
            );
            assert_eq!(
                tr.relaxed[0],
                (e / mu).abs() > (1.0 - RELAXED_MARGIN) * 0.2,
                "e = {e}"
            );
            assert_eq!(tr.violated[0], (e / mu).abs() >= 0.2, "e = {e}");
        }
        // Absurd errors stay finite.
        let tr = p.transform(
            &Vector2::new(1e300, -1e300),
            &Vector2::new(1.0, 1.0),
            &Vector2::zeros(),
            t,
        );
        assert!(
            tr.z1
                .iter()
                .chain(tr.rho.iter())
                .chain(tr.dz1.iter())
                .all(|x| x.is_finite()),
            "{tr:?}"
        );
    }

    proptest! {
        /// Round trip e → z1 → e inside the envelope, for f64 and f32.
        #[test]
        fn round_trip(l1 in -0.999f64..0.999, l2 in -0.999f64..0.999, t in 0.0f64..10.0) {
            // (20) itself, over the whole envelope: the clamp policy.
            let p = clamp();
            let mu = p.mu(t).0;
            // map l ∈ (−1, 1) into (−δ, δ̄)
            let e = Vector2::new(l1 * 0.2 * mu, if l2 < 0.0 { l2 * 0.1 } else { l2 * 0.4 } * mu);
            let back = p.inverse(&p.z1(&e, t), t);
            prop_assert!((back - e).abs().max() < 1e-12, "e {} back {}", e, back);

            let p32 = PpfConfig::<f32, 2> { mu0: 0.8, mu_inf: 0.05, kappa: 2.0,
                delta_low: Vector2::new(0.2, 0.1), delta_up: Vector2::new(0.2, 0.4), edge: EdgePolicy::Clamp }.build().unwrap();
            let e32 = e.map(|x| x as f32);
            let back = p32.inverse(&p32.z1(&e32, t as f32), t as f32);
            prop_assert!((back - e32).abs().max() < 1e-5 * mu as f32 + 1e-7, "f32 e {} back {}", e32, back);
        }

        /// z1 is finite and grows monotonically with e; with the clamp it is
        /// bounded outside the envelope.
        #[test]
        fn z1_finite_and_monotone(e in -5.0f64..5.0, t in 0.0f64..10.0) {
            let r = asym();
            let z = r.z1(&Vector2::new(e, e), t);
            let z2 = r.z1(&Vector2::new(e + 1e-6, e + 1e-6), t);
            prop_assert!(z.iter().chain(z2.iter()).all(|x| x.is_finite()));
            prop_assert!(z2[0] > z[0] && z2[1] > z[1]);
            let p = clamp();
            let z = p.z1(&Vector2::new(e, e), t);
            let z2 = p.z1(&Vector2::new(e + 1e-6, e + 1e-6), t);
            prop_assert!(z.iter().all(|x| x.is_finite()));
            prop_assert!(z2[0] >= z[0] && z2[1] >= z[1]);
            prop_assert!(z.abs().max() < 12.0, "clamped |z1| ≤ ½ ln(2/ε) ≈ 10.7: {}", z);
        }
    }
}
