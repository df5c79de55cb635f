//! Time signals: desired trajectories with their first three derivatives
//! (Assumption 2) and sinusoidal disturbances.

use hydro_core::na::SVector;
use hydro_core::real::{sin_cos, small_sin_cos};
use hydro_core::Reference;

/// Per joint `amplitude · sin(omega_rad_s · t + phase_rad) + offset`.
///
/// The paper's trajectory (71) is amplitude [0.4, 0.2], omega [1.2, 2],
/// phase 0, offset [1, 0.2]; its disturbances (72)–(73) are sinusoids too.
///
/// In a scenario file its keys are its fields (the amplitude's and
/// offset's unit is the signal's: rad for a trajectory, N·m for τ1, N/s or
/// N·m/s for τ2).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sinusoid<const N: usize> {
    /// Amplitude per joint.
    pub amplitude: SVector<f64, N>,
    /// Angular frequency per joint (rad/s).
    pub omega_rad_s: SVector<f64, N>,
    /// Phase per joint (rad).
    pub phase_rad: SVector<f64, N>,
    /// Offset per joint.
    pub offset: SVector<f64, N>,
}

impl<const N: usize> Sinusoid<N> {
    /// The zero signal.
    pub fn zero() -> Self {
        let z = SVector::zeros();
        Self {
            amplitude: z,
            omega_rad_s: z,
            phase_rad: z,
            offset: z,
        }
    }

    /// The value at `t`.
    pub fn value(&self, t: f64) -> SVector<f64, N> {
        SVector::from_fn(|i, _| {
            self.amplitude[i] * sin_cos(self.omega_rad_s[i] * t + self.phase_rad[i]).0
                + self.offset[i]
        })
    }

    /// The values at t, t + h/2 and t + h (an RK4 step's stage times).
    ///
    /// By angle addition from sin_cos(ω t + φ) and sin_cos(ω h/2): with
    /// (s, c) the former and (σ, γ) the latter, sin at t + h/2 is s γ + c σ
    /// and at t + h it is s (1 − 2σ²) + 2 c σ γ; two sin_cos per joint
    /// instead of three. They differ from the direct evaluation by at most
    /// (4 + 2 |ω| (|t| + h) + |ω t + φ|) ε |amplitude| (ε = 2⁻⁵²): both
    /// round ω t (or ω (t + h)) and the phase's sum, the direct one also
    /// t + h (tested with negative ω and phases that cancel ω t). With
    /// hydro-core's `f64-libm` ([`hydro_core::real::F64_LIBM`]) the three
    /// values are evaluated directly (the library's results bit for bit).
    /// (σ, γ) come from hydro-core's [`small_sin_cos`]: Taylor polynomials
    /// for the small angles of a sub-step, sin_cos beyond 2⁻⁵.
    pub fn at_rk4_times(&self, t: f64, h: f64) -> [SVector<f64, N>; 3] {
        if hydro_core::real::F64_LIBM {
            return [self.value(t), self.value(t + h / 2.0), self.value(t + h)];
        }
        let mut v = [self.offset; 3];
        #[allow(
            clippy::needless_range_loop,
            reason = "i indexes the four parameters and the three values"
        )]
        for i in 0..N {
            let (s, c) = sin_cos(self.omega_rad_s[i] * t + self.phase_rad[i]);
            let (sd, cd) = small_sin_cos(self.omega_rad_s[i] * (h / 2.0));
            let (s2d, c2d) = (2.0 * sd * cd, 1.0 - 2.0 * sd * sd);
            let a = self.amplitude[i];
            v[0][i] += a * s;
            v[1][i] += a * (s * cd + c * sd);
            v[2][i] += a * (s * c2d + c * s2d);
        }
        v
    }

    /// The value and its first three derivatives at `t`, as a [`Reference`].
    pub fn reference(&self, t: f64) -> Reference<f64, N> {
        let mut s = SVector::<f64, N>::zeros();
        let mut c = SVector::<f64, N>::zeros();
        for i in 0..N {
            (s[i], c[i]) = sin_cos(self.omega_rad_s[i] * t + self.phase_rad[i]);
        }
        let a = self.amplitude;
        let w = self.omega_rad_s;
        Reference {
            q: a.component_mul(&s) + self.offset,
            dq: a.component_mul(&w).component_mul(&c),
            ddq: -a.component_mul(&w).component_mul(&w).component_mul(&s),
            dddq: -a
                .component_mul(&w)
                .component_mul(&w)
                .component_mul(&w)
                .component_mul(&c),
        }
    }

    /// Per joint, the range [offset − |amplitude|, offset + |amplitude|].
    pub fn range(&self) -> (SVector<f64, N>, SVector<f64, N>) {
        (
            self.offset - self.amplitude.abs(),
            self.offset + self.amplitude.abs(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hydro_core::na::{Vector1, Vector2};

    #[test]
    fn derivatives_match_finite_differences() {
        let s = Sinusoid {
            amplitude: Vector2::new(0.4, 0.2),
            omega_rad_s: Vector2::new(1.2, 2.0),
            phase_rad: Vector2::new(0.3, 0.0),
            offset: Vector2::new(1.0, 0.2),
        };
        let h = 1e-5;
        for k in 0..20 {
            let t = 0.37 * k as f64;
            let (p, m, c) = (s.reference(t + h), s.reference(t - h), s.reference(t));
            assert!(((p.q - m.q) / (2.0 * h) - c.dq).abs().max() < 1e-8);
            assert!(((p.dq - m.dq) / (2.0 * h) - c.ddq).abs().max() < 1e-8);
            assert!(((p.ddq - m.ddq) / (2.0 * h) - c.dddq).abs().max() < 1e-8);
            assert!((s.value(t) - c.q).abs().max() < 1e-15);
        }
    }
    /// The rotated stage values against the direct ones: within
    /// (4 + 2 |ω| (|t| + h) + |ω t + φ|) ε |a| over frequencies of both
    /// signs, phases that cancel ω t, long times and steps.
    #[test]
    fn rk4_times_by_angle_addition_match_direct_values() {
        if hydro_core::real::F64_LIBM {
            return; // the direct values themselves
        }
        let mut worst = 0.0_f64; // in units of the bound
        let mut check = |w: f64, phase: f64, amplitude: f64, t: f64, h: f64| {
            let s = Sinusoid::<1> {
                amplitude: Vector1::new(amplitude),
                omega_rad_s: Vector1::new(w),
                phase_rad: Vector1::new(phase),
                offset: Vector1::new(0.5),
            };
            let v = s.at_rk4_times(t, h);
            let bound = (4.0 + 2.0 * w.abs() * (t.abs() + h) + (w * t + phase).abs())
                * f64::EPSILON
                * amplitude.abs();
            for (got, at) in v.iter().zip([t, t + h / 2.0, t + h]) {
                let d = (got[0] - s.value(at)[0]).abs();
                worst = worst.max(if bound > 0.0 { d / bound } else { d });
            }
        };
        for (k, w) in [0.1, 1.2, 2.0, 7.5, 40.0, -2.4, -7.5, 1e3]
            .into_iter()
            .enumerate()
        {
            for h in [1e-5, 1e-4, 1e-3] {
                for j in 0..5_000 {
                    let t = j as f64 * 0.0173 + (j % 7) as f64 * 400.0;
                    let a = 150.0 / (k as f64 + 1.0);
                    check(w, 0.3 * k as f64, a, t, h);
                    check(w, 5.57 - 0.7 * k as f64, a, t, h);
                    // A phase that cancels ω t (the review's worst case).
                    check(w, -w * t.round(), a, t, h);
                }
            }
        }
        check(1.0, 0.0, 0.0, 3.0, 1e-4); // zero amplitude: the offset exactly
        assert!(worst <= 1.0, "{worst} of the bound");
    }
}
