//! Time signals: desired trajectories with their first three derivatives
//! (Assumption 2) and sinusoidal disturbances.

use hydro_core::na::SVector;
use hydro_core::Reference;

/// Per joint `amplitude · sin(omega · t + phase) + offset`.
///
/// The paper's trajectory (71) is amplitude [0.4, 0.2], omega [1.2, 2],
/// phase 0, offset [1, 0.2]; its disturbances (72)–(73) are sinusoids too.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sinusoid<const N: usize> {
    /// Amplitude per joint.
    pub amplitude: SVector<f64, N>,
    /// Angular frequency per joint (rad/s).
    pub omega: SVector<f64, N>,
    /// Phase per joint (rad).
    pub phase: SVector<f64, N>,
    /// Offset per joint.
    pub offset: SVector<f64, N>,
}

impl<const N: usize> Sinusoid<N> {
    /// The zero signal.
    pub fn zero() -> Self {
        let z = SVector::zeros();
        Self {
            amplitude: z,
            omega: z,
            phase: z,
            offset: z,
        }
    }

    /// The value at `t`.
    pub fn value(&self, t: f64) -> SVector<f64, N> {
        SVector::from_fn(|i, _| {
            self.amplitude[i] * (self.omega[i] * t + self.phase[i]).sin() + self.offset[i]
        })
    }

    /// The value and its first three derivatives at `t`, as a [`Reference`].
    pub fn reference(&self, t: f64) -> Reference<f64, N> {
        let (s, c): (SVector<f64, N>, SVector<f64, N>) = (
            SVector::from_fn(|i, _| (self.omega[i] * t + self.phase[i]).sin()),
            SVector::from_fn(|i, _| (self.omega[i] * t + self.phase[i]).cos()),
        );
        let a = self.amplitude;
        let w = self.omega;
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
    use hydro_core::na::Vector2;

    #[test]
    fn derivatives_match_finite_differences() {
        let s = Sinusoid {
            amplitude: Vector2::new(0.4, 0.2),
            omega: Vector2::new(1.2, 2.0),
            phase: Vector2::new(0.3, 0.0),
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
}
