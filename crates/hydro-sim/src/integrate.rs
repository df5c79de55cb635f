//! Integrators: fixed-step explicit Euler and classical Runge–Kutta 4 for
//! the sampled closed loop, and an adaptive, error-controlled
//! Dormand–Prince 5(4) for reference solutions [Dormand & Prince, 1980].
//!
//! All integrate with the input held constant (zero-order hold).

use crate::plant::{OdeState, Plant};

/// A fixed-step one-step method.
pub trait Integrator {
    /// Advances `x` from `t` to `t + h` with input `u` held.
    fn step<P: Plant>(&self, p: &P, t: f64, x: &P::State, u: &P::Input, h: f64) -> P::State;
}

/// Explicit Euler (first order).
#[derive(Debug, Clone, Copy, Default)]
pub struct Euler;

impl Integrator for Euler {
    fn step<P: Plant>(&self, p: &P, t: f64, x: &P::State, u: &P::Input, h: f64) -> P::State {
        x.add_scaled(h, &p.derivative(t, x, u))
    }
}

/// Classical fourth-order Runge–Kutta.
#[derive(Debug, Clone, Copy, Default)]
pub struct Rk4;

impl Integrator for Rk4 {
    fn step<P: Plant>(&self, p: &P, t: f64, x: &P::State, u: &P::Input, h: f64) -> P::State {
        p.rk4_step(t, x, u, h)
    }
}

/// The stage times of [`rk4`] as indices into (t, t + h/2, t + h): stages 2
/// and 3 share t + h/2.
pub const RK4_STAGE_TIMES: [usize; 4] = [0, 1, 1, 2];

/// One classical RK4 step from `t` to `t + h`: x + h/6 (k1 + 2 k2 + 2 k3 + k4)
/// with k_s = f(s, t_s, x_s), s = 0..4, at t_s = t, t + h/2, t + h/2, t + h.
/// `f` receives the stage index so that a plant can evaluate its time signals
/// once per distinct time ([`RK4_STAGE_TIMES`], [`Plant::rk4_step`]).
#[inline(always)]
pub fn rk4<S: OdeState>(t: f64, x: &S, h: f64, mut f: impl FnMut(usize, f64, &S) -> S) -> S {
    let k1 = f(0, t, x);
    let k2 = f(1, t + h / 2.0, &x.add_scaled(h / 2.0, &k1));
    let k3 = f(2, t + h / 2.0, &x.add_scaled(h / 2.0, &k2));
    let k4 = f(3, t + h, &x.add_scaled(h, &k3));
    // x + h/6 (k1 + 2 k2 + 2 k3 + k4), accumulated without a temporary sum type.
    x.add_scaled(h / 6.0, &k1)
        .add_scaled(h / 3.0, &k2)
        .add_scaled(h / 3.0, &k3)
        .add_scaled(h / 6.0, &k4)
}

/// Adaptive Dormand–Prince 5(4) with per-component absolute tolerance and
/// a relative tolerance, local extrapolation (the 5th-order solution is
/// propagated) and the FSAL property.
#[derive(Debug, Clone, Copy)]
pub struct DormandPrince<S> {
    /// Absolute tolerance per state component.
    pub atol: S,
    /// Relative tolerance.
    pub rtol: f64,
    /// Smallest step before giving up (s).
    pub h_min: f64,
    /// Largest step (s).
    pub h_max: f64,
}

/// Counters of an adaptive integration.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct AdaptiveStats {
    /// Accepted steps.
    pub accepted: usize,
    /// Rejected steps.
    pub rejected: usize,
}

/// Why an adaptive integration stopped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AdaptiveError {
    /// The step size fell below `h_min` at time `t`.
    StepTooSmall {
        /// Time reached (s).
        t: f64,
    },
    /// The state became non-finite at time `t`.
    NonFinite {
        /// Time reached (s).
        t: f64,
    },
}

// Butcher tableau of Dormand & Prince (1980), RK5(4)7M.
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const B1: f64 = 35.0 / 384.0;
const B3: f64 = 500.0 / 1113.0;
const B4: f64 = 125.0 / 192.0;
const B5: f64 = -2187.0 / 6784.0;
const B6: f64 = 11.0 / 84.0;
// Error coefficients: 5th-order weights minus 4th-order weights.
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;

impl<S: OdeState> DormandPrince<S> {
    /// Integrates over `span = (t0, t1)` with `u` held, starting with step `h0`.
    /// Returns the state at `t1`, the last accepted step size (a good `h0`
    /// for the next interval) and the counters.
    ///
    /// # Errors
    /// [`AdaptiveError`] if the step collapses or the state goes non-finite.
    pub fn integrate<P: Plant<State = S>>(
        &self,
        p: &P,
        span: (f64, f64),
        x0: &S,
        u: &P::Input,
        h0: f64,
        stats: &mut AdaptiveStats,
    ) -> Result<(S, f64), AdaptiveError> {
        let (t0, t1) = span;
        let mut t = t0;
        let mut x = *x0;
        let mut h = h0.min(self.h_max).min(t1 - t0);
        let mut k1 = p.derivative(t, &x, u);
        let mut h_next = h;
        while t < t1 {
            let last = t + h >= t1 * (1.0 - 1e-15) - 1e-300;
            if last {
                h = t1 - t;
            }
            let k2 = p.derivative(t + C2 * h, &x.add_scaled(h * A21, &k1), u);
            let x3 = x.add_scaled(h * A31, &k1).add_scaled(h * A32, &k2);
            let k3 = p.derivative(t + C3 * h, &x3, u);
            let x4 = x
                .add_scaled(h * A41, &k1)
                .add_scaled(h * A42, &k2)
                .add_scaled(h * A43, &k3);
            let k4 = p.derivative(t + C4 * h, &x4, u);
            let x5 = x
                .add_scaled(h * A51, &k1)
                .add_scaled(h * A52, &k2)
                .add_scaled(h * A53, &k3)
                .add_scaled(h * A54, &k4);
            let k5 = p.derivative(t + C5 * h, &x5, u);
            let x6 = x
                .add_scaled(h * A61, &k1)
                .add_scaled(h * A62, &k2)
                .add_scaled(h * A63, &k3)
                .add_scaled(h * A64, &k4)
                .add_scaled(h * A65, &k5);
            let k6 = p.derivative(t + h, &x6, u);
            let x_new = x
                .add_scaled(h * B1, &k1)
                .add_scaled(h * B3, &k3)
                .add_scaled(h * B4, &k4)
                .add_scaled(h * B5, &k5)
                .add_scaled(h * B6, &k6);
            let k7 = p.derivative(t + h, &x_new, u);
            // err = h Σ E_i k_i, built on a zero state: x − x.
            let zero = x.add_scaled(-1.0, &x);
            let err = zero
                .add_scaled(h * E1, &k1)
                .add_scaled(h * E3, &k3)
                .add_scaled(h * E4, &k4)
                .add_scaled(h * E5, &k5)
                .add_scaled(h * E6, &k6)
                .add_scaled(h * E7, &k7);
            let en = x.scaled_error(&x_new, &err, &self.atol, self.rtol);
            if !x_new.is_finite() || !en.is_finite() {
                if h <= self.h_min {
                    return Err(AdaptiveError::NonFinite { t });
                }
                h = (h * 0.1).max(self.h_min);
                stats.rejected += 1;
                continue;
            }
            // Standard controller: h ∝ en^(−1/5), safety 0.9, factor in [0.2, 5].
            let factor = if en == 0.0 {
                5.0
            } else {
                (0.9 * en.powf(-0.2)).clamp(0.2, 5.0)
            };
            if en <= 1.0 {
                t = if last { t1 } else { t + h };
                x = x_new;
                k1 = k7; // FSAL
                stats.accepted += 1;
                if !last {
                    h_next = h;
                }
                h = (h * factor).min(self.h_max);
            } else {
                stats.rejected += 1;
                h *= factor.min(1.0);
                if h < self.h_min {
                    return Err(AdaptiveError::StepTooSmall { t });
                }
            }
        }
        Ok((x, h_next))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ẋ = −x.
    struct Decay;
    impl Plant for Decay {
        type State = f64;
        type Input = ();
        type Output = f64;
        fn derivative(&self, _t: f64, x: &f64, _u: &()) -> f64 {
            -x
        }
        fn output(&self, _t: f64, x: &f64) -> f64 {
            *x
        }
    }

    fn global_error<I: Integrator>(i: &I, n: usize) -> f64 {
        let h = 1.0 / n as f64;
        let x = (0..n).fold(1.0, |x, k| i.step(&Decay, k as f64 * h, &x, &(), h));
        (x - (-1.0f64).exp()).abs()
    }

    #[test]
    fn rk4_is_fourth_order_and_euler_first() {
        // Halving the step divides the global error by 2^p.
        let rk = (global_error(&Rk4, 20) / global_error(&Rk4, 40)).log2();
        let eu = (global_error(&Euler, 200) / global_error(&Euler, 400)).log2();
        assert!((rk - 4.0).abs() < 0.1, "RK4 observed order {rk}");
        assert!((eu - 1.0).abs() < 0.05, "Euler observed order {eu}");
    }

    #[test]
    fn dormand_prince_meets_its_tolerance() {
        for rtol in [1e-6, 1e-9, 1e-12] {
            let dp = DormandPrince {
                atol: 1e-14,
                rtol,
                h_min: 1e-12,
                h_max: 1.0,
            };
            let mut stats = AdaptiveStats::default();
            let (x, _) = dp
                .integrate(&Decay, (0.0, 5.0), &1.0, &(), 0.1, &mut stats)
                .unwrap();
            let err = (x - (-5.0f64).exp()).abs() / (-5.0f64).exp();
            assert!(
                err < 50.0 * rtol,
                "rtol {rtol}: relative error {err:e} ({stats:?})"
            );
            assert!(stats.accepted > 0);
        }
    }
}
