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

    /// The values at t, t + h/2 and t + h (an RK4 step's stage times): the
    /// first step of [`walk`](Self::walk)`(t, h)`.
    pub fn at_rk4_times(&self, t: f64, h: f64) -> [SVector<f64, N>; 3] {
        self.walk(t, h).next_step()
    }

    /// The values at the stage times of consecutive RK4 steps of size `h`
    /// from `t` ([`SinusoidWalk::next_step`]): one `sin_cos` per joint at
    /// `t` and one [`small_sin_cos`] of ω h/2, then rotations.
    pub fn walk(&self, t: f64, h: f64) -> SinusoidWalk<'_, N> {
        let mut w = SinusoidWalk {
            signal: self,
            t,
            h,
            step: 0,
            sin: [0.0; N],
            cos: [0.0; N],
            sin_half: [0.0; N],
            cos_half: [0.0; N],
        };
        if !hydro_core::real::F64_LIBM {
            for i in 0..N {
                (w.sin[i], w.cos[i]) = sin_cos(self.omega_rad_s[i] * t + self.phase_rad[i]);
                (w.sin_half[i], w.cos_half[i]) = small_sin_cos(self.omega_rad_s[i] * (h / 2.0));
            }
        }
        w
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

/// A [`Sinusoid`]'s values along consecutive RK4 steps (from
/// [`Sinusoid::walk`]): step j's stage times are t_j = t + j h, t_j + h/2
/// and t_j + h.
///
/// The angle θ_m = ω (t + m h/2) + φ advances by δ = ω h/2 per half step:
/// sin θ_{m+1} = sin θ_m cos δ + cos θ_m sin δ, cos θ_{m+1} = cos θ_m cos δ
/// − sin θ_m sin δ, from sin_cos(θ_0) and the Taylor polynomials of δ
/// ([`small_sin_cos`]). Each rotation adds at most a few ε (ε = 2⁻⁵²) to
/// the error of (sin θ_m, cos θ_m), so after m half steps the value v
/// differs from the direct evaluation by at most
/// (4 + 2 m + 2 |ω| (|t| + m |h|/2) + |ω t + φ|) ε |amplitude| + ε |v|:
/// the drift is linear in m and starts again with every walk (the closed
/// loop starts one per sample, m ≤ 2 × substeps). The direct evaluation's
/// own error is in the bound too: it rounds ω t_m, the phase's sum and
/// t + m h/2; and both round the sum with the offset (ε |v|, which
/// dominates where the offset dwarfs the amplitude).
/// With hydro-core's `f64-libm` ([`hydro_core::real::F64_LIBM`]) every
/// value is evaluated directly at t + j h (+ h/2, + h), the library's
/// results bit for bit.
#[derive(Debug, Clone, Copy)]
pub struct SinusoidWalk<'a, const N: usize> {
    signal: &'a Sinusoid<N>,
    t: f64,
    h: f64,
    step: u32,
    sin: [f64; N],
    cos: [f64; N],
    sin_half: [f64; N],
    cos_half: [f64; N],
}

impl<const N: usize> SinusoidWalk<'_, N> {
    /// The values at the next step's three stage times t_j, t_j + h/2,
    /// t_j + h; then j advances by one.
    pub fn next_step(&mut self) -> [SVector<f64, N>; 3] {
        let s = self.signal;
        if hydro_core::real::F64_LIBM {
            let t = self.t + f64::from(self.step) * self.h;
            self.step += 1;
            return [s.value(t), s.value(t + self.h / 2.0), s.value(t + self.h)];
        }
        let mut v = [s.offset; 3];
        #[allow(
            clippy::needless_range_loop,
            reason = "i indexes the walk's four arrays and the three values"
        )]
        for i in 0..N {
            let (sd, cd) = (self.sin_half[i], self.cos_half[i]);
            let (s0, c0) = (self.sin[i], self.cos[i]);
            let (s1, c1) = (s0 * cd + c0 * sd, c0 * cd - s0 * sd);
            let (s2, c2) = (s1 * cd + c1 * sd, c1 * cd - s1 * sd);
            let a = s.amplitude[i];
            v[0][i] += a * s0;
            v[1][i] += a * s1;
            v[2][i] += a * s2;
            (self.sin[i], self.cos[i]) = (s2, c2);
        }
        self.step += 1;
        v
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
    /// A walk's stage values against the direct ones at the stage times
    /// of step j (t_j = t + j h, t_j + h/2, t_j + h): within
    /// (4 + 2 m + 2 |ω| (|t| + m |h|/2) + |ω t + φ|) ε |a| + ε |v| at half
    /// step m (measured 0.86 of it), over frequencies of both signs, phases
    /// that cancel ω t, offsets of 1e3 amplitudes, long times, steps of
    /// both signs and walks of 1, 10 and 2,000 steps (the drift term 2 m
    /// dominates the last: without it 47 × the rest); a zero amplitude
    /// gives the offset exactly.
    #[test]
    fn rk4_times_by_angle_addition_match_direct_values() {
        if hydro_core::real::F64_LIBM {
            return; // the direct values themselves
        }
        let mut worst = 0.0_f64; // in units of the bound
        let mut check = |w: f64, phase: f64, amplitude: f64, t: f64, h: f64, steps: u32| {
            // An offset far above the amplitude every third case (the
            // rounding of the sum, the ε |v| term, then dominates).
            let offset = if (t * 7.0).fract() < 0.33 {
                1e3 * amplitude.abs().max(1.0)
            } else {
                0.5
            };
            let s = Sinusoid::<1> {
                amplitude: Vector1::new(amplitude),
                omega_rad_s: Vector1::new(w),
                phase_rad: Vector1::new(phase),
                offset: Vector1::new(offset),
            };
            let mut walk = s.walk(t, h);
            for j in 0..steps {
                let tj = t + f64::from(j) * h;
                let v = walk.next_step();
                for (half, (got, at)) in v.iter().zip([tj, tj + h / 2.0, tj + h]).enumerate() {
                    let m = f64::from(2 * j) + half as f64;
                    let want = s.value(at)[0];
                    let bound = (4.0
                        + 2.0 * m
                        + 2.0 * w.abs() * (t.abs() + m * h.abs() / 2.0)
                        + (w * t + phase).abs())
                        * f64::EPSILON
                        * amplitude.abs()
                        + f64::EPSILON * want.abs();
                    let d = (got[0] - want).abs();
                    if amplitude == 0.0 {
                        assert_eq!(got[0], offset, "zero amplitude: the offset exactly");
                    }
                    worst = worst.max(d / bound);
                }
            }
        };
        for (k, w) in [0.1, 1.2, 2.0, 7.5, 40.0, -2.4, -7.5, 1e3]
            .into_iter()
            .enumerate()
        {
            for h in [1e-5, 1e-4, 1e-3] {
                for j in 0..2_000 {
                    let t = j as f64 * 0.0173 + (j % 7) as f64 * 400.0;
                    let a = 150.0 / (k as f64 + 1.0);
                    let steps = if j % 2 == 0 { 1 } else { 10 };
                    check(w, 0.3 * k as f64, a, t, h, steps);
                    check(w, 5.57 - 0.7 * k as f64, a, t, h, steps);
                    // A phase that cancels ω t (the review's worst case).
                    check(w, -w * t.round(), a, t, h, steps);
                }
                check(w, 0.3, 150.0, 7.0, h, 2_000);
                check(w, 0.3, 150.0, 7.0, -h, 50); // a walk backwards in time
            }
        }
        check(1.0, 0.0, 0.0, 3.0, 1e-4, 3); // zero amplitude: the offset exactly
        println!("walk against the direct values: worst {worst:.3} of the bound");
        assert!(worst <= 1.0, "{worst} of the bound");
    }
}
