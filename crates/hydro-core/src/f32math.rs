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
//!   |x| ≤ 10⁵), Taylor polynomials on |r| ≤ π/4; larger arguments take an
//!   exact reduction in integers (Payne–Hanek, 96 bits of 2/π), so that the
//!   library's double-precision `sinf`/`cosf` (~10 KB of flash on the
//!   firmware) are not linked.
//! - [`sqrt`]: reciprocal-square-root seed from the exponent bits, three
//!   Newton steps and one correction of √x itself; zero, subnormal,
//!   negative, infinite and NaN arguments go to the library routine.
//!
//! Measured against the exact value (f64 std, dense sweeps in this module's
//! tests; the test bounds in parentheses): `exp` 1.21 ulp (1.5), `tanh`
//! 1.27 ulp (1.5), `sqrt` 0.75 ulp (1), `sin_cos` 1.45 ulp for |x| ≤ 10
//! where |value| ≥ 10⁻³ (2) and 8.4·10⁻⁸ absolute up to |x| = 10⁵
//! (1.2·10⁻⁷), 2.59 ulp where |value| ≥ 10⁻³ beyond (3) and 1.2·10⁻⁷
//! absolute. That is below what the f32 controller resolves (its command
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
    // One test for the usual case: |x| < 87 (NaN fails it) has |k| ≤ 126,
    // where 2^k is a normal number; the rest takes the checks below. The
    // value is the same either way.
    if x.abs() < EXP_FAST {
        let (k, kf) = round(x * LOG2_E);
        return exp_poly(x, kf) * pow2(k);
    }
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
    let p = exp_poly(x, kf);
    if k > 127 {
        p * pow2(127) * 2.0
    } else {
        p * pow2(k)
    }
}

/// Below this |x|, [`exp`]'s k = round(x log2 e) has |k| ≤ 126.
const EXP_FAST: f32 = 87.0;

/// e^r for the reduced r = x − k ln 2 (Cody–Waite), k = `kf`.
#[inline(always)]
fn exp_poly(x: f32, kf: f32) -> f32 {
    let r = (x - kf * LN2_HI) - kf * LN2_LO; // |r| ≤ ln2/2 + rounding
    1.0 + r
        * (1.0
            + r * (1.0 / 2.0
                + r * (1.0 / 6.0
                    + r * (1.0 / 24.0
                        + r * (1.0 / 120.0 + r * (1.0 / 720.0 + r * (1.0 / 5040.0)))))))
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
/// ≤ 3 ulp away from a zero for |x| > 10⁵, 1.2·10⁻⁷ absolute everywhere).
///
/// ```
/// let (s, c) = hydro_core::f32math::sin_cos(1.0);
/// assert!((s - 0.841_470_96).abs() < 1e-7 && (c - 0.540_302_3).abs() < 1e-7);
/// ```
#[inline]
pub fn sin_cos(x: f32) -> (f32, f32) {
    // One test (NaN fails it too): huge or non-finite arguments take the
    // exact reduction of `sin_cos_huge` (rare, cost irrelevant).
    if x.abs() <= SIN_COS_MAX {
        let (k, kf) = round(x * core::f32::consts::FRAC_2_PI); // |k| ≤ 63 662
        let r = ((x - kf * PIO2_1) - kf * PIO2_2) - kf * PIO2_3; // |r| ≲ π/4
        sin_cos_kernel(k, r)
    } else {
        sin_cos_huge(x)
    }
}

/// (sin, cos) of k π/2 + r for |r| ≲ π/4: Taylor polynomials and the
/// quadrant k mod 4.
#[inline(always)]
fn sin_cos_kernel(k: i32, r: f32) -> (f32, f32) {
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

/// The first 256 bits of the binary fraction of 2/π (bit 1, weight 2⁻¹, is
/// the top bit of the first word).
const TWO_OVER_PI: [u32; 8] = [
    0xA2F9_836E,
    0x4E44_1529,
    0xFC27_57D1,
    0xF534_DDC0,
    0xDB62_9599,
    0x3C43_9041,
    0xFE51_63AB,
    0xDEBB_C561,
];

/// [`sin_cos`] for |x| > [`SIN_COS_MAX`] and non-finite x: the exact
/// reduction by π/2 (Payne–Hanek, in integers) instead of the library's,
/// which on the Cortex-M4F is double precision in software and ~10 KB of
/// flash. |x| = m 2^e (m < 2²⁴, e ≥ −7); of x·2/π only the bits of 2/π from
/// position e − 1 on matter modulo 4 (the earlier ones give multiples of 4),
/// so a 96-bit window P of them gives x·2/π mod 4 = m P 2^−k to 2⁻⁷⁰: the
/// quadrant and a 64-bit fraction, r = fraction · π/2 with |r| ≤ π/4.
#[inline(never)]
#[cold]
fn sin_cos_huge(x: f32) -> (f32, f32) {
    if !x.is_finite() {
        return (f32::NAN, f32::NAN); // as the library
    }
    let bits = x.to_bits();
    let m = u128::from((bits & 0x007f_ffff) | 0x0080_0000); // |x| > 10⁵: normal
    let e = ((bits >> 23) & 0xff) as i32 - 150; // −7 ≤ e ≤ 104
    let s = (e - 1).max(1); // first bit of 2/π that matters
    let (idx, off) = (((s - 1) / 32) as usize, ((s - 1) % 32) as u32); // idx ≤ 3
    let word = |i: usize| u128::from(TWO_OVER_PI.get(idx + i).copied().unwrap_or(0));
    let window = (word(0) << 96) | (word(1) << 64) | (word(2) << 32) | word(3);
    let p = (window << off) >> 32; // bits s ..= s + 95 of 2/π
    let k = (s + 95 - e) as u32; // 94 ≤ k ≤ 103: |x| 2/π = m p 2^−k (mod 4)
    let prod = m * p; // < 2¹²⁰
    let quadrant = (prod >> k) as u32;
    // The fraction in [−1/2, 1/2) (units of 2⁻⁶⁴): its top bit rounds the
    // quadrant up.
    let frac = (prod >> (k - 64)) as u64 as i64;
    let quadrant = quadrant.wrapping_add(u32::from(frac < 0)) as i32;
    const PIO2_2M64: f32 = core::f32::consts::FRAC_PI_2 / 18_446_744_073_709_551_616.0;
    let r = frac as f32 * PIO2_2M64;
    let (sin, cos) = sin_cos_kernel(quadrant, r);
    if x < 0.0 {
        (-sin, cos)
    } else {
        (sin, cos)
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
        // Every f32 on both sides of the one-test fast path's edge |x| = 87.
        for edge in [EXP_FAST, -EXP_FAST] {
            let mut x = edge;
            for _ in 0..4096 {
                x = f32::from_bits(x.to_bits() - 1);
            }
            for _ in 0..8192 {
                let want = ComplexField::exp(f64::from(x));
                assert!(ulps(exp(x), want) <= 1.5, "exp({x})");
                x = f32::from_bits(x.to_bits() + 1);
            }
        }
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
        let (s, c) = sin_cos(f32::NAN);
        assert!(s.is_nan() && c.is_nan());
        for x in [f32::INFINITY, f32::NEG_INFINITY] {
            let (s, c) = sin_cos(x);
            assert!(s.is_nan() && c.is_nan());
        }
    }

    #[test]
    fn sin_cos_huge_within_3_ulp() {
        // The exact reduction beyond 10⁵: every 509th f32 from there to
        // f32::MAX (2.1 million points per sign), and every f32 within 4096
        // of the edge on both sides (below it, the absolute bound only, as
        // in `sin_cos_within_2_ulp`). Measured: 2.59 ulp where |value| ≥ 10⁻³
        // (r = fraction·π/2 is rounded twice before the polynomials).
        let (mut rel, mut abs) = (0.0_f64, 0.0_f64);
        let mut check = |x: f32| {
            let (s, c) = sin_cos(x);
            let (ws, wc) = ComplexField::sin_cos(f64::from(x));
            for (have, want) in [(s, ws), (c, wc)] {
                if want.abs() >= 1e-3 && x.abs() > SIN_COS_MAX {
                    rel = rel.max(ulps(have, want));
                }
                abs = abs.max((f64::from(have) - want).abs());
            }
        };
        let (first, last) = (SIN_COS_MAX.to_bits() - 4096, f32::MAX.to_bits());
        for b in (first..=last)
            .step_by(509)
            .chain(first..first + 8192)
            .chain([last])
        {
            check(f32::from_bits(b));
            check(-f32::from_bits(b));
        }
        assert!(
            rel <= 3.0 && abs <= 1.2e-7,
            "|x| > 1e5: {rel} ulp, {abs} absolute"
        );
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
