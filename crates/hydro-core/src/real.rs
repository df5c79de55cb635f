//! The scalar abstraction shared by every part of the controller.
//!
//! Everything in hydro-core is generic over a [`Real`], which is nalgebra's
//! [`RealField`] plus `Copy`: `f32` for Cortex-M4F firmware (single-precision
//! FPU), `f64` for simulation and Python. Transcendental functions go through
//! the `RealField`/`ComplexField` methods, which nalgebra routes to `libm` in
//! `no_std` builds [A2.2].

use nalgebra::RealField;

/// A real scalar usable by the controller: `f32` or `f64`.
///
/// Blanket-implemented for every `Copy` [`RealField`].
///
/// ```
/// use hydro_core::real::{c, Real};
/// fn half<T: Real>(x: T) -> T { x * c(0.5) }
/// assert_eq!(half(3.0_f32), 1.5);
/// ```
pub trait Real: RealField + Copy {}

impl<T: RealField + Copy> Real for T {}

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
