//! The scalar abstraction shared by every part of the controller.
//!
//! Everything in hydro-core is generic over a [`Real`], which is nalgebra's
//! [`RealField`] plus `Copy`: `f32` for Cortex-M4F firmware (single-precision
//! FPU), `f64` for simulation and Python. Transcendental functions go through
//! the `RealField`/`ComplexField` methods, which nalgebra routes to `libm` in
//! `no_std` builds [A2.2] (to std with the `std` feature), except four that
//! the controller calls every step, [`exp`], [`tanh`], [`sin_cos`] and
//! [`sqrt`]: for `f32` they are [`crate::f32math`]'s single-precision
//! routines (libm computes `expf` and `sinf` in double precision, software
//! arithmetic on a Cortex-M4F); for `f64`, [`exp`], [`tanh`] and [`sin_cos`]
//! are [`crate::f64math`]'s (within 1, 2 and 1 ulp of the library's, see
//! there) and [`sqrt`] is the hardware square root, or, with the feature
//! `f64-libm`, all four are std/libm's (the build whose results equal the
//! library's bit for bit). [`exp`] is
//! μ(t) (16), the activations (30) and the relaxed barrier's continuation
//! beyond its threshold ([`crate::ppc`]); there is no other exponential on
//! the step (the envelope restart that had one is gone). The step's `ln`,
//! in z1 (20) and in the relaxed barrier, is not among the four: it is
//! nalgebra's, i.e. libm's `logf`/`log` (std's with the feature).

use nalgebra::RealField;

mod sealed {
    pub trait Sealed {}
    impl Sealed for f32 {}
    impl Sealed for f64 {}
}

/// A real scalar usable by the controller: `f32` or `f64` (sealed).
///
/// ```
/// use hydro_core::real::{c, Real};
/// fn half<T: Real>(x: T) -> T { x * c(0.5) }
/// assert_eq!(half(3.0_f32), 1.5);
/// ```
pub trait Real: RealField + Copy + sealed::Sealed {
    /// e^x (used through [`exp`]).
    fn exp_step(self) -> Self;
    /// tanh x (used through [`tanh`]).
    fn tanh_step(self) -> Self;
    /// (sin x, cos x) (used through [`sin_cos`]).
    fn sin_cos_step(self) -> (Self, Self);
    /// √x (used through [`sqrt`]).
    fn sqrt_step(self) -> Self;
    /// Whether the step takes forms that cost fewer operations but round
    /// differently (the activations within about 3·10⁻¹³ relative of the
    /// direct ones in f64, the accelerations within about cond(M) ε):
    /// `true` for `f32`
    /// and for `f64`, `false` for `f64` in the library build (the feature
    /// `f64-libm`, [`F64_LIBM`]), whose results stay those of the direct
    /// forms bit for bit. Two places: the RBF activations (30) of a joint
    /// whose grid axes have three equally spaced levels from 4 exponentials
    /// instead of 9 (`crate::rbf`), and the forward dynamics of a 2-DOF arm
    /// by the LDLᵀ factorisation of the 2 × 2 M instead of a Cholesky
    /// factorisation (two square roots fewer, [`crate::PlanarArm`]).
    const FAST_FORMS: bool;
}

impl Real for f32 {
    const FAST_FORMS: bool = true;
    #[inline(always)]
    fn exp_step(self) -> Self {
        crate::f32math::exp(self)
    }
    #[inline(always)]
    fn tanh_step(self) -> Self {
        crate::f32math::tanh(self)
    }
    #[inline(always)]
    fn sin_cos_step(self) -> (Self, Self) {
        crate::f32math::sin_cos(self)
    }
    #[inline(always)]
    fn sqrt_step(self) -> Self {
        crate::f32math::sqrt(self)
    }
}

impl Real for f64 {
    const FAST_FORMS: bool = !F64_LIBM;
    #[inline(always)]
    fn exp_step(self) -> Self {
        #[cfg(not(feature = "f64-libm"))]
        return crate::f64math::exp(self);
        #[cfg(feature = "f64-libm")]
        return nalgebra::ComplexField::exp(self);
    }
    #[inline(always)]
    fn tanh_step(self) -> Self {
        #[cfg(not(feature = "f64-libm"))]
        return crate::f64math::tanh(self);
        #[cfg(feature = "f64-libm")]
        return nalgebra::ComplexField::tanh(self);
    }
    #[inline(always)]
    fn sin_cos_step(self) -> (Self, Self) {
        #[cfg(not(feature = "f64-libm"))]
        return crate::f64math::sin_cos(self);
        #[cfg(feature = "f64-libm")]
        return nalgebra::ComplexField::sin_cos(self);
    }
    #[inline(always)]
    fn sqrt_step(self) -> Self {
        nalgebra::ComplexField::sqrt(self)
    }
}

/// `true` when the f64 step functions are the library's (the feature
/// `f64-libm` of this crate): code elsewhere that chooses between an exact
/// and a fast evaluation (hydro-sim's disturbance stages) branches on this,
/// so one feature decides for the whole build.
pub const F64_LIBM: bool = cfg!(feature = "f64-libm");

/// e^x on the controller's path: [`crate::f32math`] for f32,
/// [`crate::f64math`] for f64 (std/libm with the feature `f64-libm`).
///
/// ```
/// assert_eq!(hydro_core::real::exp(0.0_f32), 1.0);
/// assert_eq!(hydro_core::real::exp(1.0_f64), std::f64::consts::E);
/// ```
#[inline(always)]
pub fn exp<T: Real>(x: T) -> T {
    x.exp_step()
}

/// tanh x on the controller's path (see [`exp`]).
#[inline(always)]
pub fn tanh<T: Real>(x: T) -> T {
    x.tanh_step()
}

/// (sin x, cos x) on the controller's path (see [`exp`]).
#[inline(always)]
pub fn sin_cos<T: Real>(x: T) -> (T, T) {
    x.sin_cos_step()
}

/// √x on the controller's path (see [`exp`]).
#[inline(always)]
pub fn sqrt<T: Real>(x: T) -> T {
    x.sqrt_step()
}

/// |θ| up to which [`small_sin_cos`] takes its Taylor polynomials and
/// [`sin_cos_near`] adds angles: 2⁻⁵.
pub const NEAR_RADIUS: f64 = 1.0 / 32.0;

/// (sin θ, cos θ) by their Taylor polynomials to θ⁷ and θ⁸ for
/// |θ| ≤ [`NEAR_RADIUS`] = 2⁻⁵ (the small angles of an integration
/// sub-step), by [`sin_cos`] beyond and for NaN. The first omitted terms
/// are below θ⁹/9! ≤ 2⁻⁵⁸ |θ| and θ¹⁰/10! ≤ 2⁻⁷¹, so in f64 both are
/// within an ulp of the exact values, as [`sin_cos`] is (tested against
/// the library by a dense sweep).
///
/// ```
/// use hydro_core::real::small_sin_cos;
/// let (s, c) = small_sin_cos(0.01_f64);
/// assert!((s - 0.01_f64.sin()).abs() <= f64::EPSILON * 0.01);
/// assert!((c - 0.01_f64.cos()).abs() <= f64::EPSILON);
/// ```
#[inline]
pub fn small_sin_cos<T: Real>(theta: T) -> (T, T) {
    if theta.abs() <= c(NEAR_RADIUS) {
        small_sin_cos_series(theta)
    } else {
        sin_cos(theta) // beyond, or NaN
    }
}

/// The Taylor polynomials of [`small_sin_cos`].
#[inline(always)]
fn small_sin_cos_series<T: Real>(theta: T) -> (T, T) {
    let t2 = theta * theta;
    let s = theta
        + theta * t2 * (c::<T>(-1.0 / 6.0) + t2 * (c::<T>(1.0 / 120.0) + t2 * c(-1.0 / 5040.0)));
    let co = T::one()
        + t2 * (c::<T>(-0.5)
            + t2 * (c::<T>(1.0 / 24.0) + t2 * (c::<T>(-1.0 / 720.0) + t2 * c(1.0 / 40320.0))));
    (s, co)
}

/// (sin θ, cos θ) from (sin θa, cos θa) = (`sin_a`, `cos_a`) at a nearby
/// angle θa by the angle addition
/// sin θ = sin θa cos δ + cos θa sin δ, cos θ = cos θa cos δ − sin θa sin δ,
/// δ = θ − θa, with (sin δ, cos δ) from [`small_sin_cos`] for
/// |δ| ≤ [`NEAR_RADIUS`]; `sin_cos(θ)` beyond (and for NaN).
///
/// Bound (f64): with (sin θa, cos θa) within an ulp of the exact values
/// (as [`sin_cos`] is), each result is within 4 ε (ε = 2⁻⁵²) absolute of
/// the exact sin θ, cos θ: |sin θa| (2 ε + ε/2) from the anchor and cos δ,
/// |sin δ| ≤ 2⁻⁵ times 3 ε from the other product, ε/2 from the sum, and
/// the rounding of δ itself (at most ε/2 |δ|, exact by Sterbenz's lemma
/// for θa/2 ≤ θ ≤ 2 θa); tested by a dense sweep against the library.
///
/// ```
/// use hydro_core::real::{sin_cos_near, sin_cos};
/// let (sa, ca) = sin_cos(1.0_f64);
/// let (s, c) = sin_cos_near(1.0, sa, ca, 1.001);
/// assert!((s - 1.001_f64.sin()).abs() <= 4.0 * f64::EPSILON);
/// assert!((c - 1.001_f64.cos()).abs() <= 4.0 * f64::EPSILON);
/// ```
#[inline(always)]
pub fn sin_cos_near<T: Real>(theta_a: T, sin_a: T, cos_a: T, theta: T) -> (T, T) {
    let d = theta - theta_a;
    if d.abs() <= c(NEAR_RADIUS) {
        let (sd, cd) = small_sin_cos_series(d);
        (sin_a * cd + cos_a * sd, cos_a * cd - sin_a * sd)
    } else {
        sin_cos(theta) // far, or NaN
    }
}

/// The larger of `x` and `bound` by one comparison: `bound` unless
/// `x > bound`, so a NaN `x` gives `bound` (as `f64::max` does). Put the
/// operand that may be NaN first. On targets without a maxnum instruction
/// (Cortex-M4F) `f32::max` is a library call; this is one compare.
///
/// ```
/// use hydro_core::real::max;
/// assert_eq!(max(3.0_f64, 1.0), 3.0);
/// assert_eq!(max(f64::NAN, 1.0), 1.0);
/// ```
#[inline(always)]
pub fn max<T: Real>(x: T, bound: T) -> T {
    if x > bound {
        x
    } else {
        bound
    }
}

/// The smaller of `x` and `bound` by one comparison: `bound` unless
/// `x < bound`, so a NaN `x` gives `bound` (as `f64::min` does).
///
/// ```
/// use hydro_core::real::min;
/// assert_eq!(min(3.0_f64, 1.0), 1.0);
/// assert_eq!(min(f64::NAN, 1.0), 1.0);
/// ```
#[inline(always)]
pub fn min<T: Real>(x: T, bound: T) -> T {
    if x < bound {
        x
    } else {
        bound
    }
}

/// Converts an `f64` literal into the scalar `T` (the single helper for
/// constants, so that no `as` casts appear inside formulas [A2.8]).
///
/// ```
/// let x: f32 = hydro_core::real::c(0.25);
/// assert_eq!(x, 0.25_f32);
/// ```
#[inline(always)]
pub fn c<T: Real>(x: f64) -> T {
    nalgebra::convert(x)
}

/// `sign(x)` with `sign(0) = 0` (SPEC.md 2.6), and 0 for NaN.
///
/// ```
/// use hydro_core::real::sign;
/// assert_eq!(sign(-2.0_f64), -1.0);
/// assert_eq!(sign(0.0_f64), 0.0);
/// ```
#[inline]
pub fn sign<T: Real>(x: T) -> T {
    if x > T::zero() {
        T::one()
    } else if x < T::zero() {
        -T::one()
    } else {
        T::zero()
    }
}

/// Clamps `x` into `[lo, hi]`; NaN maps to `lo` so that the result is always
/// finite when the bounds are.
///
/// ```
/// use hydro_core::real::clamp;
/// assert_eq!(clamp(12.0_f64, -10.0, 10.0), 10.0);
/// assert_eq!(clamp(f64::NAN, -10.0, 10.0), -10.0);
/// ```
#[inline]
pub fn clamp<T: Real>(x: T, lo: T, hi: T) -> T {
    if x > hi {
        hi
    } else if x >= lo {
        x
    } else {
        lo
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    extern crate std;
    use std::println;

    /// The small-angle polynomials against sin_cos: within an ulp of the
    /// value (2.2e-16 absolute for cos ≈ 1) up to 2⁻⁵, the same beyond.
    #[test]
    fn small_sin_cos_matches_sin_cos() {
        let mut worst = (0.0_f64, 0.0_f64);
        for k in -20_000..=20_000 {
            let th = f64::from(k) / 20_000.0 / 32.0;
            let ((s, c), (ws, wc)) = (small_sin_cos(th), th.sin_cos());
            if th != 0.0 {
                worst.0 = worst.0.max((s - ws).abs() / ws.abs() / f64::EPSILON);
            }
            worst.1 = worst.1.max((c - wc).abs() / f64::EPSILON);
        }
        println!(
            "small_sin_cos: sin {} ε relative, cos {} ε",
            worst.0, worst.1
        );
        assert!(worst.0 <= 1.0 && worst.1 <= 1.0, "{worst:?}");
        assert_eq!(small_sin_cos(0.0), (0.0, 1.0));
        assert_eq!(small_sin_cos(0.04), sin_cos(0.04));
        assert!(small_sin_cos(f64::NAN).0.is_nan());
    }

    /// [`sin_cos_near`] within its bound, 4 ε_mach absolute, of the
    /// library's sin and cos: a dense sweep of anchors θa over [−8, 8] rad
    /// (the cylinders' angles lie in (0, π), a 2-DOF arm's absolute ones
    /// within ±2π) and of δ over ±2⁻⁵, the
    /// anchor's sine and cosine from `sin_cos` (this crate's, as the
    /// plant's RK4 step takes them); `sin_cos` beyond 2⁻⁵ and for NaN.
    #[test]
    fn sin_cos_near_within_4_eps_of_the_library() {
        let mut worst = 0.0_f64;
        for ka in 0..8001 {
            let phi_a = -8.0 + f64::from(ka) * 2e-3 + 1e-7 * f64::from(ka % 7);
            let (sa, ca) = sin_cos(phi_a);
            for kd in -200..=200 {
                let phi = phi_a + f64::from(kd) / 200.0 * NEAR_RADIUS;
                let (s, c) = sin_cos_near(phi_a, sa, ca, phi);
                worst = worst.max((s - phi.sin()).abs()).max((c - phi.cos()).abs());
            }
        }
        let worst = worst / f64::EPSILON;
        println!("sin_cos_near: worst {worst} ε_mach absolute");
        assert!(worst <= 4.0, "{worst}");
        let (sa, ca) = sin_cos(1.0);
        assert_eq!(sin_cos_near(1.0, sa, ca, 1.04), sin_cos(1.04));
        assert!(sin_cos_near(1.0, sa, ca, f64::NAN).0.is_nan());
    }
}
