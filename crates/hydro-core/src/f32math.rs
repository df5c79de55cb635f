//! Single-precision elementary functions for the f32 controller.
//!
//! The Cortex-M4F has a single-precision FPU only. The `libm` routines that
//! nalgebra calls in `no_std` builds compute `expf` and `sinf`/`cosf` in
//! **double** precision (musl's and ARM's algorithms), which on that core is
//! software floating point: before this module, two thirds of the
//! instructions of one f32 `update` on `thumbv7em-none-eabihf` were
//! `__muldf3`/`__adddf3` inside `expf` and `sincosf`, and `sqrtf` was a
//! bit-by-bit integer loop. The functions here use only f32 additions,
//! multiplications and one division at most, with textbook reductions:
//!
//! - [`exp`]: Cody–Waite reduction by ln 2 (two-part constant, exact
//!   products for every reachable k), Taylor polynomial to r⁷ on
//!   |r| ≤ ln2/2 (truncation below 3·10⁻⁹), scaling by 2^k through the
//!   exponent bits. Results below `f32::MIN_POSITIVE` are flushed to 0.
//! - [`tanh`]: an odd least-squares polynomial in x² (degree 5, fitted for
//!   this module) on |x| < 0.625, 1 − 2/(e^{2|x|} + 1) up to 9, ±1 beyond.
//! - [`sin_cos`]: reduction by π/2 with a three-part constant (exact for
//!   |x| ≤ 10⁵), Taylor polynomials on |r| ≤ π/4; larger or non-finite
//!   arguments go to the library routine.
//! - [`sqrt`]: reciprocal-square-root seed from the exponent bits, three
//!   Newton steps and one correction of √x itself; zero, subnormal,
//!   negative, infinite and NaN arguments go to the library routine.
//!
//! Measured against the exact value (f64 std, dense sweeps in this module's
//! tests; the test bounds in parentheses): `exp` 1.21 ulp (1.5), `tanh`
//! 1.27 ulp (1.5), `sqrt` 0.75 ulp (1), `sin_cos` 1.45 ulp for |x| ≤ 10
//! where |value| ≥ 10⁻³ (2) and 8.4·10⁻⁸ absolute up to |x| = 10⁵
//! (1.2·10⁻⁷). That is below what the f32 controller resolves (its command
//! agrees with f64 to ~5·10⁻⁵). None of them panics; NaN in gives NaN out.
//!
//! [`Real`](crate::Real) routes the controller's `exp`, `tanh`, `sin_cos`
//! and `sqrt` for `f32` here (on every target, so that host tests cover
//! exactly what runs on the firmware); f64 keeps std/libm.

use nalgebra::ComplexField;

const LOG2_E: f32 = core::f32::consts::LOG2_E;
/// ln 2 = LN2_HI + LN2_LO, LN2_HI with 9 significant bits (k·LN2_HI exact).
const LN2_HI: f32 = 0.693_359_4;
const LN2_LO: f32 = -2.121_944_4e-4;
/// Largest x with e^x finite in f32.
const EXP_MAX: f32 = 88.722_83;
/// ln(f32::MIN_POSITIVE): below it the result is flushed to zero.
const EXP_MIN: f32 = -87.336_55;

/// 1.5·2²³: adding it rounds an |x| < 2²² to an integer (the current
/// rounding mode, to nearest even), which then sits in the low mantissa bits.
const ROUNDER: f32 = 12_582_912.0;

/// (k, k as f32) with k the integer nearest to x, for |x| < 2²²: no
/// float-to-int conversion (a saturating `as` costs ~10 instructions on a
/// Cortex-M4F), only an addition, a subtraction and the bits.
#[inline(always)]
fn round(x: f32) -> (i32, f32) {
    let y = x + ROUNDER;
    // The mantissa of y holds k + 2²² (two's complement over the low 23 bits).
    let k = (y.to_bits() & 0x007f_ffff) as i32 - 0x0040_0000;
    (k, y - ROUNDER)
}

/// 2^k for k in [−126, 127], from the exponent bits.
#[inline(always)]
fn pow2(k: i32) -> f32 {
    // k + 127 lies in [1, 254] for every caller: a normal number.
    f32::from_bits(((k + 127) as u32) << 23)
}

/// e^x in single precision (≤ 1.5 ulp; results below 2⁻¹²⁶ are 0).
///
/// ```
/// let y = hydro_core::f32math::exp(1.0);
/// assert!((y - core::f32::consts::E).abs() <= f32::EPSILON * 3.0);
/// assert_eq!(hydro_core::f32math::exp(-200.0), 0.0);
/// ```
#[inline]
pub fn exp(x: f32) -> f32 {
    if x.is_nan() {
        return x;
    }
    if x >= EXP_MAX {
        return f32::INFINITY;
    }
    if x < EXP_MIN {
        return 0.0;
    }
    let (k, kf) = round(x * LOG2_E); // |x log2 e| < 129
    let r = (x - kf * LN2_HI) - kf * LN2_LO; // |r| ≤ ln2/2 + rounding
    let p = 1.0
        + r * (1.0
            + r * (1.0 / 2.0
                + r * (1.0 / 6.0
                    + r * (1.0 / 24.0
                        + r * (1.0 / 120.0 + r * (1.0 / 720.0 + r * (1.0 / 5040.0)))))));
    if k > 127 {
        p * pow2(127) * 2.0
    } else {
        p * pow2(k)
    }
}

/// tanh x in single precision (≤ 1.5 ulp).
///
/// ```
/// use hydro_core::f32math::tanh;
/// assert!((tanh(0.5) - 0.462_117_16).abs() < 1e-7);
/// assert_eq!(tanh(20.0), 1.0);
/// assert_eq!(tanh(-20.0), -1.0);
/// ```
#[inline]
pub fn tanh(x: f32) -> f32 {
    let a = x.abs();
    let t = if a < 0.625 {
        // tanh a = a + a z P(z), z = a², least-squares fit (≤ 0.75 ulp).
        let z = a * a;
        let p = -0.333_332_93
            + z * (0.133_317_62 + z * (-0.053_767_312 + z * (0.020_731_53 + z * -0.005_810_467)));
        a + a * (z * p)
    } else if a < 9.0 {
        1.0 - 2.0 / (exp(2.0 * a) + 1.0)
    } else if a >= 9.0 {
        1.0 // tanh 9 = 1 − 3·10⁻⁸ rounds to 1
    } else {
        return x; // NaN
    };
    t.copysign(x)
}

/// π/2 = PIO2_1 + PIO2_2 + PIO2_3; the first two with 8 significant bits,
/// so k·PIO2_1 and k·PIO2_2 are exact for |k| < 2¹⁶.
const PIO2_1: f32 = 1.570_312_5;
const PIO2_2: f32 = 4.844_665_5e-4;
const PIO2_3: f32 = -6.397_578_4e-7;
/// Largest |x| reduced here (|k| ≤ 63 662 < 2¹⁶).
const SIN_COS_MAX: f32 = 1e5;

/// (sin x, cos x) in single precision (≤ 2 ulp for |x| ≤ 10 away from a zero,
/// 1.2·10⁻⁷ absolute everywhere).
///
/// ```
/// let (s, c) = hydro_core::f32math::sin_cos(1.0);
/// assert!((s - 0.841_470_96).abs() < 1e-7 && (c - 0.540_302_3).abs() < 1e-7);
/// ```
#[inline]
pub fn sin_cos(x: f32) -> (f32, f32) {
    if x.is_nan() || x.abs() > SIN_COS_MAX {
        // Huge or non-finite: the library's exact reduction (rare, cost irrelevant).
        return (ComplexField::sin(x), ComplexField::cos(x));
    }
    let (k, kf) = round(x * core::f32::consts::FRAC_2_PI); // |k| ≤ 63 662
    let r = ((x - kf * PIO2_1) - kf * PIO2_2) - kf * PIO2_3; // |r| ≲ π/4
    let z = r * r;
    let s =
        r + r * z * (-1.0 / 6.0 + z * (1.0 / 120.0 + z * (-1.0 / 5040.0 + z * (1.0 / 362_880.0))));
    let c = 1.0
        + z * (-0.5
            + z * (1.0 / 24.0
                + z * (-1.0 / 720.0 + z * (1.0 / 40_320.0 + z * (-1.0 / 3_628_800.0)))));
    match k & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

/// √x in single precision (≤ 1 ulp).
///
/// ```
/// assert_eq!(hydro_core::f32math::sqrt(4.0), 2.0);
/// assert!(hydro_core::f32math::sqrt(-1.0).is_nan());
/// ```
#[inline]
pub fn sqrt(x: f32) -> f32 {
    if !(f32::MIN_POSITIVE..=f32::MAX).contains(&x) {
        // 0, subnormal, negative, infinite or NaN: the library's answer.
        return ComplexField::sqrt(x);
    }
    let mut y = f32::from_bits(0x5f37_5a86 - (x.to_bits() >> 1)); // ≈ 1/√x within 3.5 %
    let hx = 0.5 * x;
    y *= 1.5 - hx * y * y;
    y *= 1.5 - hx * y * y;
    y *= 1.5 - hx * y * y;
    let s = x * y;
    s + 0.5 * y * (x - s * s)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Error of `have` against the f64 value `want`, in ulp of `want` as f32.
    fn ulps(have: f32, want: f64) -> f64 {
        let w = want as f32;
        if w == 0.0 {
            return (f64::from(have) - want).abs() / f64::from(f32::MIN_POSITIVE);
        }
        let ulp = f64::from(f32::from_bits(w.abs().to_bits() + 1) - w.abs());
        (f64::from(have) - want).abs() / ulp
    }

    /// `n` evenly spaced f32 points on [lo, hi], both ends included.
    fn sweep(lo: f32, hi: f32, n: u32) -> impl Iterator<Item = f32> {
        (0..=n).map(move |i| lo + (hi - lo) * (i as f32 / n as f32))
    }

    #[test]
    fn round_to_nearest() {
        for (x, k) in [
            (0.0, 0),
            (0.49, 0),
            (0.51, 1),
            (-0.51, -1),
            (2.5, 2),
            (-2.5, -2),
            (3.5, 4),
        ] {
            assert_eq!(round(x), (k, k as f32), "{x}");
        }
        for k in [-4_194_303, -63_662, -127, 128, 63_662, 4_194_303] {
            assert_eq!(round(k as f32 + 0.25), (k, k as f32));
        }
    }

    #[test]
    fn exp_within_1_5_ulp() {
        let mut worst = 0.0_f64;
        for x in sweep(EXP_MIN, EXP_MAX, 2_000_000) {
            let want = ComplexField::exp(f64::from(x));
            if want < f64::from(f32::MIN_POSITIVE) || want > f64::from(f32::MAX) {
                continue;
            }
            worst = worst.max(ulps(exp(x), want));
        }
        assert!(worst <= 1.5, "exp: {worst} ulp");
        assert_eq!(exp(0.0), 1.0);
        assert_eq!(exp(89.0), f32::INFINITY);
        assert_eq!(exp(-90.0), 0.0);
        assert!(exp(f32::NAN).is_nan());
        assert_eq!(exp(f32::NEG_INFINITY), 0.0);
        assert_eq!(exp(f32::INFINITY), f32::INFINITY);
    }

    #[test]
    fn tanh_within_1_5_ulp() {
        let mut worst = 0.0_f64;
        for x in sweep(-12.0, 12.0, 2_000_000) {
            worst = worst.max(ulps(tanh(x), ComplexField::tanh(f64::from(x))));
        }
        // Tiny arguments, where tanh x = x to f32 precision.
        for x in [1e-30_f32, -3e-20, 1e-8, 2e-4] {
            worst = worst.max(ulps(tanh(x), ComplexField::tanh(f64::from(x))));
        }
        assert!(worst <= 1.5, "tanh: {worst} ulp");
        assert!(tanh(f32::NAN).is_nan());
        assert_eq!(tanh(f32::INFINITY), 1.0);
        assert_eq!(tanh(f32::NEG_INFINITY), -1.0);
        assert_eq!(tanh(-0.0).to_bits(), (-0.0_f32).to_bits());
    }

    #[test]
    fn sin_cos_within_2_ulp() {
        // Relative error where |value| ≥ 1e-3 and absolute error near a zero,
        // over joint-angle arguments (|x| ≤ 10) and the whole reduced range.
        let measure = |lo: f32, hi: f32, n: u32| {
            let (mut rel, mut abs) = (0.0_f64, 0.0_f64);
            for x in sweep(lo, hi, n) {
                let (s, c) = sin_cos(x);
                let (ws, wc) = ComplexField::sin_cos(f64::from(x));
                for (have, want) in [(s, ws), (c, wc)] {
                    if want.abs() >= 1e-3 {
                        rel = rel.max(ulps(have, want));
                    }
                    abs = abs.max((f64::from(have) - want).abs());
                }
            }
            (rel, abs)
        };
        let (rel, abs) = measure(-10.0, 10.0, 2_000_000);
        let (_, abs_big) = measure(-SIN_COS_MAX, SIN_COS_MAX, 4_000_000);
        assert!(
            rel <= 2.0 && abs <= 1.2e-7,
            "|x| <= 10: {rel} ulp, {abs} absolute"
        );
        assert!(abs_big <= 1.2e-7, "|x| <= 1e5: {abs_big} absolute");
        let (s, c) = sin_cos(1e30);
        assert_eq!((s, c), ComplexField::sin_cos(1e30_f32));
        let (s, c) = sin_cos(f32::NAN);
        assert!(s.is_nan() && c.is_nan());
    }

    #[test]
    fn sqrt_within_1_ulp() {
        let mut worst = 0.0_f64;
        // Every binade from 2^-126 to 2^127, 20 000 points each.
        for e in -126..127 {
            let lo = pow2(e);
            for x in sweep(lo, 2.0 * lo, 20_000) {
                worst = worst.max(ulps(sqrt(x), ComplexField::sqrt(f64::from(x))));
            }
        }
        assert!(worst <= 1.0, "sqrt: {worst} ulp");
        assert_eq!(sqrt(0.0), 0.0);
        assert!(sqrt(-1.0).is_nan());
        assert_eq!(sqrt(f32::INFINITY), f32::INFINITY);
        assert!((sqrt(1e-40) / 1e-20 - 1.0).abs() < 1e-5);
    }
}
