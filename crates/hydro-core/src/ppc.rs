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
//!
//! # Restarted performance functions (a fault policy, not in the paper)
//! With [`RestartConfig::enabled`] (the default), an exit of joint i at
//! time t_r restarts that joint's performance function instead of clamping:
//!
//! ```text
//! μ_i(t) = μ(t) + b_i(t),   b_i(t) = A_i e^(−κ_r (t − t_r)),
//! A_i = μ_r0 − μ(t_r),      μ_r0 = |e_i(t_r)| / (λ_r δ)   (δ̄ for e > 0)
//! ```
//!
//! so that right after the restart |λ_i| = λ_r, and μ_i decays smoothly back
//! onto the nominal μ(t) of (16) (μ̇_i = μ̇ − κ_r b_i, μ̈_i = μ̈ + κ_r² b_i, the
//! rates that (21) and α̇2 need). The bump is dropped once b_i ≤ ε_mach μ(t),
//! where adding it no longer changes μ_i by more than one rounding. σ_i =
//! μ(t)/μ_i(t) ∈ (0, 1] measures how far the envelope is widened; the
//! controller uses it to keep its adaptive parts at their nominal scale
//! (see the fault policy of [`crate::backstepping`]).
//!
//! | symbol | field | meaning | unit |
//! |---|---|---|---|
//! | λ_r | `restart.lambda` | \|λ\|/δ right after a restart, in (0, 1) | 1 |
//! | κ_r | `restart.kappa` | decay rate of the restart bump b_i | 1/s |
//! | A_i, t_r | [`RestartState`] | height and start of joint i's bump | 1, s |
//! | σ_i | [`Levels::sigma`] | μ(t)/μ_i(t) | 1 |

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

/// Default λ_r: a restart puts the error at 30 % of the envelope's half-width.
///
/// Measured on the paper scenario (`tests/faults.rs`, fault start times
/// from 4 to 13.7 s): 0.3 leaves room for an error that keeps growing while
/// the fault still acts (fewer restarts, each of which steps α2), and
/// recovered fastest of 0.3–0.8.
pub const RESTART_LAMBDA: f64 = 0.3;

/// Default κ_r (1/s), twice the paper's κ: the widened envelope, where ρ is
/// small and the PPF's gain is low, is left sooner; measured to recover
/// faster than κ_r = 1 or 2 and as fast as 8.
pub const RESTART_KAPPA: f64 = 4.0;

/// What an exit from the envelope does (a fault policy, not in the paper:
/// see the module docs and [`crate::backstepping`]).
///
/// ```
/// let r = hydro_core::ppc::RestartConfig::<f64>::default();
/// assert!(r.enabled);
/// assert_eq!((r.lambda, r.kappa), (0.3, 4.0));
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct RestartConfig<T: Real> {
    /// Restart a joint's performance function when its error leaves the
    /// envelope; `false` keeps the clamp of SPEC.md 2.6 alone.
    pub enabled: bool,
    /// λ_r ∈ (0, 1): |e|/(δ μ_i) right after a restart.
    pub lambda: T,
    /// κ_r > 0: decay rate of the restart bump (1/s).
    pub kappa: T,
}

impl<T: Real> Default for RestartConfig<T> {
    /// Enabled, λ_r = [`RESTART_LAMBDA`], κ_r = [`RESTART_KAPPA`].
    fn default() -> Self {
        Self {
            enabled: true,
            lambda: c(RESTART_LAMBDA),
            kappa: c(RESTART_KAPPA),
        }
    }
}

/// Per joint, the restart of the performance function in effect (part of
/// the controller's state).
///
/// ```
/// let s = hydro_core::ppc::RestartState::<f64, 2>::default();
/// assert!(!s.is_active(0) && !s.is_active(1));
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RestartState<T: Real, const N: usize> {
    /// A_i, the height of the bump b_i at its start (0: no restart).
    pub amplitude: SVector<T, N>,
    /// t_r, the time of joint i's last restart (s).
    pub t_r: SVector<T, N>,
}

impl<T: Real, const N: usize> Default for RestartState<T, N> {
    fn default() -> Self {
        Self {
            amplitude: SVector::zeros(),
            t_r: SVector::zeros(),
        }
    }
}

impl<T: Real, const N: usize> RestartState<T, N> {
    /// Whether joint i runs on a restarted performance function.
    pub fn is_active(&self, i: usize) -> bool {
        self.amplitude.get(i).is_some_and(|&a| a > T::zero())
    }
}

/// The performance functions of every joint at one instant, after the
/// restart rule (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Levels<T: Real, const N: usize> {
    /// μ(t) of (16), the nominal level.
    pub nominal: T,
    /// μ_i(t).
    pub mu: SVector<T, N>,
    /// μ̇_i(t).
    pub dmu: SVector<T, N>,
    /// μ̈_i(t).
    pub ddmu: SVector<T, N>,
    /// σ_i = μ(t)/μ_i(t) (1 without a bump).
    pub sigma: SVector<T, N>,
    /// σ̇_i.
    pub dsigma: SVector<T, N>,
    /// Joints with a bump (μ_i ≠ μ).
    pub active: [bool; N],
    /// Joints restarted at this instant.
    pub restarted: [bool; N],
}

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
    /// What an exit from the envelope does (not in the paper).
    pub restart: RestartConfig<T>,
}

impl<T: Real, const N: usize> PpfConfig<T, N> {
    /// The paper's Section V values: μ0 = 0.8, μ∞ = 0.05, κ = 2, δ = δ̄ = 0.2,
    /// with the default restart policy.
    pub fn paper() -> Self {
        Self {
            mu0: c(0.8),
            mu_inf: c(0.05),
            kappa: c(2.0),
            delta_low: SVector::repeat(c(0.2)),
            delta_up: SVector::repeat(c(0.2)),
            restart: RestartConfig::default(),
        }
    }

    /// Checks μ0 > μ∞ > 0 and κ, δ, δ̄ > 0 (16)–(17), and 0 < λ_r < 1,
    /// κ_r > 0 for the restart (checked also when it is disabled, so that
    /// switching it on cannot make a valid configuration invalid).
    ///
    /// # Errors
    /// `NonFinite`, `NonPositive` or `InvertedRange("ppf.mu0")` when μ0 ≤ μ∞;
    /// `OutOfRange("ppf.restart_lambda")` when λ_r ≥ 1.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check::positive(self.mu_inf, "ppf.mu_inf")?;
        check::positive(self.mu0, "ppf.mu0")?;
        check::positive(self.kappa, "ppf.kappa")?;
        check::all_positive(&self.delta_low, "ppf.delta_low")?;
        check::all_positive(&self.delta_up, "ppf.delta_up")?;
        if self.mu0 <= self.mu_inf {
            return Err(ConfigError::InvertedRange("ppf.mu0"));
        }
        check::positive(self.restart.lambda, "ppf.restart_lambda")?;
        if self.restart.lambda >= T::one() {
            return Err(ConfigError::OutOfRange("ppf.restart_lambda"));
        }
        check::positive(self.restart.kappa, "ppf.restart_kappa")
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
    /// μ_i(t) per joint (μ(t) on every joint for [`PrescribedPerformance::transform`]).
    pub mu: SVector<T, N>,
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
        self.transform_with(
            e,
            de,
            dde,
            &SVector::repeat(mu),
            &SVector::repeat(dmu),
            &SVector::repeat(ddmu),
        )
    }

    /// [`transform`](Self::transform) with a performance function per joint
    /// (μ_i, μ̇_i, μ̈_i), e.g. the [`Levels`] of [`levels`](Self::levels).
    /// With μ(t) on every joint it computes exactly what `transform` does.
    pub fn transform_with(
        &self,
        e: &SVector<T, N>,
        de: &SVector<T, N>,
        dde: &SVector<T, N>,
        mu: &SVector<T, N>,
        dmu: &SVector<T, N>,
        ddmu: &SVector<T, N>,
    ) -> Transformed<T, N> {
        let mut out = Transformed {
            mu: *mu,
            z1: SVector::zeros(),
            dz1: SVector::zeros(),
            ddz1: SVector::zeros(),
            rho: SVector::zeros(),
            drho: SVector::zeros(),
            violated: [false; N],
        };
        let one = T::one();
        for i in 0..N {
            let (mu, dmu, ddmu) = (mu[i], dmu[i], ddmu[i]);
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

    /// The performance function of every joint at time t for error e, and
    /// the restart state after this instant (see the module docs): an active
    /// bump decays (and is dropped once below ε_mach μ(t)); with the policy
    /// enabled, a joint whose error lies outside its envelope (where the
    /// clamp would act) is restarted at t so that |λ_i| = λ_r. A restart
    /// whose level would not be finite (|e| near the largest float) is not
    /// made, and that joint is clamped as without the policy.
    ///
    /// With the policy disabled, or a state without bumps and an error
    /// inside the envelope, every μ_i is μ(t) exactly.
    ///
    /// ```
    /// use hydro_core::{na::Vector2, ppc::RestartState, PpfConfig};
    /// let ppf = PpfConfig::<f64, 2>::paper().build()?;
    /// let t = 5.0; // μ(t) ≈ 0.05: the envelope is ±0.01 rad
    /// let (lv, s) = ppf.levels(&Vector2::new(0.03, 0.0), t, &RestartState::default());
    /// assert_eq!(lv.restarted, [true, false]);
    /// // |e| / (λ_r δ̄) = 0.03 / (0.3 · 0.2) = 0.5
    /// assert!((lv.mu[0] - 0.5).abs() < 1e-12 && lv.mu[1] == lv.nominal);
    /// // 0.1 s later the bump has decayed by e^(−κ_r 0.1)
    /// let (later, _) = ppf.levels(&Vector2::new(0.03, 0.0), t + 0.1, &s);
    /// let b = s.amplitude[0] * (-4.0_f64 * 0.1).exp();
    /// assert!((later.mu[0] - (later.nominal + b)).abs() < 1e-15);
    /// # Ok::<(), hydro_core::ConfigError>(())
    /// ```
    pub fn levels(
        &self,
        e: &SVector<T, N>,
        t: T,
        state: &RestartState<T, N>,
    ) -> (Levels<T, N>, RestartState<T, N>) {
        let (mu, dmu, ddmu) = self.mu(t); // (16)
        let rc = self.cfg.restart;
        let mut next = *state;
        let mut lv = Levels {
            nominal: mu,
            mu: SVector::repeat(mu),
            dmu: SVector::repeat(dmu),
            ddmu: SVector::repeat(ddmu),
            sigma: SVector::repeat(T::one()),
            dsigma: SVector::zeros(),
            active: [false; N],
            restarted: [false; N],
        };
        if !rc.enabled {
            return (lv, next);
        }
        let k = rc.kappa;
        for i in 0..N {
            // The bump b_i in effect before this instant's exit check.
            let mut b = T::zero();
            if next.amplitude[i] > T::zero() {
                let tau = (t - next.t_r[i]).max(T::zero());
                b = next.amplitude[i] * (-k * tau).exp();
                if b <= mu * T::default_epsilon() {
                    // Below one rounding of μ: back to the nominal function.
                    next.amplitude[i] = T::zero();
                    b = T::zero();
                }
            }
            if self.clamp_lambda(e[i] / (mu + b), i).1 {
                let a = self.restart_level(e[i], i) - mu;
                if a.is_finite() && a > T::zero() {
                    next.amplitude[i] = a;
                    next.t_r[i] = t;
                    b = a;
                    lv.restarted[i] = true;
                }
            }
            if b > T::zero() {
                let mu_i = mu + b;
                lv.active[i] = true;
                lv.mu[i] = mu_i;
                lv.dmu[i] = dmu - k * b;
                lv.ddmu[i] = ddmu + k * k * b;
                lv.sigma[i] = mu / mu_i;
                lv.dsigma[i] = (dmu * mu_i - mu * lv.dmu[i]) / (mu_i * mu_i);
            }
        }
        (lv, next)
    }

    /// μ_r0 = |e| / (λ_r δ), with the δ of e's side (δ̄ for e > 0).
    fn restart_level(&self, e: T, i: usize) -> T {
        let d = if e < T::zero() {
            self.cfg.delta_low[i]
        } else {
            self.cfg.delta_up[i]
        };
        e.abs() / (self.cfg.restart.lambda * d)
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
            restart: RestartConfig::default(),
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

    fn off(p: &PrescribedPerformance<f64, 2>) -> PrescribedPerformance<f64, 2> {
        let mut c = *p.config();
        c.restart.enabled = false;
        c.build().unwrap()
    }

    #[test]
    fn restart_validate_rules() {
        for (lambda, kappa, want) in [
            (0.0, 4.0, ConfigError::NonPositive("ppf.restart_lambda")),
            (1.0, 4.0, ConfigError::OutOfRange("ppf.restart_lambda")),
            (f64::NAN, 4.0, ConfigError::NonFinite("ppf.restart_lambda")),
            (0.3, 0.0, ConfigError::NonPositive("ppf.restart_kappa")),
            (
                0.3,
                f64::INFINITY,
                ConfigError::NonFinite("ppf.restart_kappa"),
            ),
        ] {
            let mut c = PpfConfig::<f64, 2>::paper();
            c.restart = RestartConfig {
                enabled: false, // checked even when off
                lambda,
                kappa,
            };
            assert_eq!(c.validate(), Err(want), "λ_r {lambda}, κ_r {kappa}");
        }
    }

    /// Without a bump, and inside the envelope, the levels are μ(t) and the
    /// transform is bit for bit the nominal one; the restart fires exactly
    /// where the clamp would.
    #[test]
    fn restart_fires_exactly_where_the_clamp_would() {
        let p = asym();
        let none = RestartState::default();
        let t = 2.0;
        let mu = p.mu(t).0;
        // Joint 1 (δ = δ̄ = 0.2) at the last λ the clamp lets through, and at
        // the next float beyond it.
        let hi = 0.2 * (1.0 - ENVELOPE_EPSILON);
        let inside = Vector2::new(hi * mu, 0.0);
        assert!(
            !p.transform(&inside, &Vector2::zeros(), &Vector2::zeros(), t)
                .violated[0]
        );
        let (lv, next) = p.levels(&inside, t, &none);
        assert_eq!(
            (lv.restarted, lv.active, next),
            ([false; 2], [false; 2], none)
        );
        assert_eq!(lv.mu, Vector2::repeat(mu));
        let (e, de, dde) = (inside, Vector2::new(0.3, -0.1), Vector2::new(1.0, 2.0));
        assert_eq!(
            p.transform_with(&e, &de, &dde, &lv.mu, &lv.dmu, &lv.ddmu),
            p.transform(&e, &de, &dde, t)
        );
        let mut outside = inside;
        outside[0] = f64::from_bits((hi * mu).to_bits() + 1) * (1.0 + 1e-15);
        assert!(p.transform(&outside, &de, &dde, t).violated[0]);
        let (lv, next) = p.levels(&outside, t, &none);
        assert_eq!(lv.restarted, [true, false]);
        assert!(next.is_active(0) && !next.is_active(1) && next.t_r[0] == t);
        // With the policy off: never.
        let (lv, next) = off(&p).levels(&Vector2::new(10.0, -10.0), t, &none);
        assert_eq!(
            (lv.restarted, lv.active, next),
            ([false; 2], [false; 2], none)
        );
    }

    /// A restart puts the error at λ_r of its side's bound, for either sign
    /// and asymmetric bounds, and the restarted transform is finite and
    /// unclamped.
    #[test]
    fn restart_contains_the_error_at_lambda_r() {
        let p = asym(); // joint 2: δ = 0.1, δ̄ = 0.4
        let t = 3.0;
        for e in [
            Vector2::new(0.05, -0.02),
            Vector2::new(-0.3, 0.5),
            Vector2::new(2.0, -1.0),
        ] {
            let (lv, _) = p.levels(&e, t, &RestartState::default());
            assert_eq!(lv.restarted, [true, true], "{e}");
            for i in 0..2 {
                let side = if e[i] < 0.0 {
                    p.config().delta_low[i]
                } else {
                    p.config().delta_up[i]
                };
                let lambda = e[i] / lv.mu[i] / side;
                assert!(
                    (lambda.abs() - RESTART_LAMBDA).abs() < 1e-12,
                    "{e}: λ/δ = {lambda}"
                );
                assert!(lv.sigma[i] > 0.0 && lv.sigma[i] < 1.0);
            }
            let tr = p.transform_with(
                &e,
                &Vector2::zeros(),
                &Vector2::zeros(),
                &lv.mu,
                &lv.dmu,
                &lv.ddmu,
            );
            assert_eq!(tr.violated, [false, false]);
            assert!(tr.z1.iter().chain(tr.rho.iter()).all(|x| x.is_finite()));
        }
        // A level that would overflow is not made: the clamp acts instead.
        let (lv, next) = p.levels(&Vector2::new(1e308, 0.0), t, &RestartState::default());
        assert_eq!((lv.restarted[0], next.is_active(0)), (false, false));
    }

    /// μ̇_i, μ̈_i and σ̇_i are the time derivatives of μ_i and σ_i along a
    /// restart (what ρ̇, z̈1 and α̇2 rely on).
    #[test]
    fn restarted_levels_rates_match_finite_difference() {
        let p = asym();
        let (_, state) = p.levels(&Vector2::new(0.08, -0.03), 1.5, &RestartState::default());
        assert!(state.is_active(0) && state.is_active(1));
        let e = Vector2::zeros(); // inside: no new restart along the stencil
        let h = 1e-6;
        for k in 0..30 {
            let t = 1.55 + 0.1 * k as f64; // after t_r = 1.5: the bump is one-sided there
            let at = |t: f64| p.levels(&e, t, &state).0;
            let (lp, lm, l0) = (at(t + h), at(t - h), at(t));
            for i in 0..2 {
                let rel = |have: f64, want: f64| (have - want).abs() / want.abs().max(1e-3);
                assert!(
                    rel(l0.dmu[i], (lp.mu[i] - lm.mu[i]) / (2.0 * h)) < 1e-7,
                    "μ̇ at {t}"
                );
                assert!(
                    rel(l0.ddmu[i], (lp.dmu[i] - lm.dmu[i]) / (2.0 * h)) < 1e-6,
                    "μ̈ at {t}"
                );
                assert!(
                    rel(l0.dsigma[i], (lp.sigma[i] - lm.sigma[i]) / (2.0 * h)) < 1e-6,
                    "σ̇ at {t}"
                );
                assert_eq!(l0.sigma[i], l0.nominal / l0.mu[i]);
            }
        }
    }

    /// The bump decays onto μ(t) and is dropped once below one rounding of
    /// μ: from then on the levels are exactly the nominal ones.
    #[test]
    fn restart_decays_back_to_the_nominal_function() {
        let p = asym();
        let (_, mut state) = p.levels(&Vector2::new(0.5, 0.0), 4.0, &RestartState::default());
        let a = state.amplitude[0];
        // b = A e^(−κ_r τ) ≤ ε μ∞ after τ = ln(A / (ε μ∞)) / κ_r.
        let gone = (a / (f64::EPSILON * 0.05)).ln() / RESTART_KAPPA;
        let (lv, next) = p.levels(&Vector2::zeros(), 4.0 + 0.99 * gone, &state);
        assert!(lv.active[0] && next.is_active(0));
        state = next;
        let t = 4.0 + 1.01 * gone;
        let (lv, next) = p.levels(&Vector2::zeros(), t, &state);
        assert!(!lv.active[0] && !next.is_active(0));
        assert_eq!(lv.mu, Vector2::repeat(p.mu(t).0));
        assert_eq!(
            (lv.sigma, lv.dsigma),
            (Vector2::repeat(1.0), Vector2::zeros())
        );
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
                delta_low: Vector2::new(0.2, 0.1), delta_up: Vector2::new(0.2, 0.4), restart: RestartConfig::default() }.build().unwrap();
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
