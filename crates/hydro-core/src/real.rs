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
    /// differently (within a few ulp of the direct ones): `true` for `f32`
    /// and for `f64`, `false` for `f64` in the library build (the feature
    /// `f64-libm`, [`F64_LIBM`]), whose results stay those of the direct
    /// forms bit for bit. Two places: the RBF activations (30) of a joint
    /// whose grid axes have three equally spaced levels from 4 exponentials
    /// instead of 9 (`crate::rbf`), and the forward dynamics of a 2-DOF arm
    /// by the closed-form inverse of the 2 × 2 M0 instead of a Cholesky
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
