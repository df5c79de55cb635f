//! Double-precision elementary functions for the f64 controller and plant.
//!
//! Inlinable replacements for the library's `exp`, `tanh` and `sin_cos`
//! (glibc's `__ieee754_exp`, `tanh` over `expm1`, `__sincos`), which a
//! sample of the simulated closed loop calls about 90 times. They use only
//! additions, multiplications, one division at most and bit manipulation,
//! with textbook reductions and Taylor polynomials whose truncation lies
//! below 10⁻¹⁷ relative on the reduced range, evaluated by second-order
//! Horner (half the chain of dependent operations):
//!
//! - [`exp`]: Cody–Waite reduction by ln2/64 (fdlibm's two-part ln 2, its
//!   high part of 32 bits, so n·LN2_HI/64 is exact for every reachable n),
//!   a 64-entry table of 2^(j/64), Taylor polynomial of e^r − 1 to r⁶ on
//!   |r| ≤ ln2/128 (truncation < 10⁻¹⁹), scaling by 2^k through the
//!   exponent bits; |x| > 708 (results beyond 2^±1021, over/underflow, NaN) go to the
//!   library routine.
//! - [`tanh`]: for |x| < 0.55, its Taylor polynomial to x³⁷ (truncation
//!   < 4·10⁻¹⁸); up to 22, 1 − 2E/(1 + E) with E = e^{−2|x|} < 1/3 from
//!   [`exp`]; ±1 beyond.
//! - [`sin_cos`]: reduction by π/2 with fdlibm's three-part constant (each
//!   part 33 bits, so k·part is exact for |k| < 2²⁰), Taylor polynomials to
//!   r¹⁷ (sin) and r¹⁶ (cos) on |r| ≤ π/4, cos as w + ((1 − w) − r²/2 + …)
//!   with w = 1 − r²/2 (the rounding of w kept); (x, 1) for |x| < 2⁻²⁷ (the
//!   sign of −0 kept); |x| > 10⁶ or non-finite go to the library routine.
//!
//! Measured against the library (std's, i.e. glibc on Linux; the `libm`
//! crate without the `std` feature, with the same worst cases; the
//! library's own error against the exact value is not zero: up to 1.7 ulp
//! for glibc's tanh, so a bound here is against the library, not the exact
//! value) by dense sweeps in this module's tests, worst case (the test's
//! bound in parentheses; a difference of two doubles of one binade is a
//! whole number of ulp): `exp` 1 ulp (1.5) on [−708, 708], `tanh` 2 ulp
//! (3) on [−25, 25] and tiny arguments, `sin_cos` 1 ulp (1.5) for |x| ≤ 10
//! where |value| ≥ 10⁻³, absolute 1.1·10⁻¹⁶ there and 2.2·10⁻¹⁶ up to
//! |x| = 10⁶ (4.5·10⁻¹⁶). None of them panics; NaN
//! in gives NaN out.

use nalgebra::ComplexField;

const LOG2_E: f64 = core::f64::consts::LOG2_E;
/// ln 2 = LN2_HI + LN2_LO (fdlibm), LN2_HI with 32 significant bits.
const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
/// Largest |x| that [`exp`] reduces itself (|k| ≤ 1022: 2^k is normal).
const EXP_FAST_MAX: f64 = 708.0;

/// 1.5·2⁵²: adding it rounds an |x| < 2⁵¹ to an integer (to nearest even),
/// which then sits in the low mantissa bits.
const ROUNDER: f64 = 6_755_399_441_055_744.0;

/// (k, k as f64) with k the integer nearest to x, for |x| < 2⁵¹.
#[inline(always)]
fn round(x: f64) -> (i64, f64) {
    let y = x + ROUNDER;
    // The mantissa of y holds k + 2⁵¹ (two's complement over the low 52 bits).
    let k = (y.to_bits() & 0x000f_ffff_ffff_ffff) as i64 - 0x0008_0000_0000_0000;
    (k, y - ROUNDER)
}

/// 2^k for k in [−1022, 1023], from the exponent bits.
#[inline(always)]
fn pow2(k: i64) -> f64 {
    // k + 1023 lies in [1, 2046] for every caller: a normal number.
    f64::from_bits(((k + 1023) as u64) << 52)
}

/// Σ c_i x^i by second-order Horner's rule: pairs (c_2i + c_2i+1 x) summed
/// by Horner's rule in x², which halves the chain of dependent operations
/// (the loop over a fixed-size array unrolls). `K` is even.
#[inline(always)]
fn horner2<const K: usize>(x: f64, c: &[f64; K]) -> f64 {
    let x2 = x * x;
    c.chunks_exact(2).rev().fold(0.0, |acc, p| match p {
        [a, b] => acc * x2 + (a + b * x),
        _ => acc,
    })
}

/// 2^(j/64) for j = 0..64, each rounded to nearest (computed to 200 bits).
static EXP2_J64: [f64; 64] = [
    f64::from_bits(0x3ff0000000000000),
    f64::from_bits(0x3ff02c9a3e778061),
    f64::from_bits(0x3ff059b0d3158574),
    f64::from_bits(0x3ff0874518759bc8),
    f64::from_bits(0x3ff0b5586cf9890f),
    f64::from_bits(0x3ff0e3ec32d3d1a2),
    f64::from_bits(0x3ff11301d0125b51),
    f64::from_bits(0x3ff1429aaea92de0),
    f64::from_bits(0x3ff172b83c7d517b),
    f64::from_bits(0x3ff1a35beb6fcb75),
    f64::from_bits(0x3ff1d4873168b9aa),
    f64::from_bits(0x3ff2063b88628cd6),
    f64::from_bits(0x3ff2387a6e756238),
    f64::from_bits(0x3ff26b4565e27cdd),
    f64::from_bits(0x3ff29e9df51fdee1),
    f64::from_bits(0x3ff2d285a6e4030b),
    f64::from_bits(0x3ff306fe0a31b715),
    f64::from_bits(0x3ff33c08b26416ff),
    f64::from_bits(0x3ff371a7373aa9cb),
    f64::from_bits(0x3ff3a7db34e59ff7),
    f64::from_bits(0x3ff3dea64c123422),
    f64::from_bits(0x3ff4160a21f72e2a),
    f64::from_bits(0x3ff44e086061892d),
    f64::from_bits(0x3ff486a2b5c13cd0),
    f64::from_bits(0x3ff4bfdad5362a27),
    f64::from_bits(0x3ff4f9b2769d2ca7),
    f64::from_bits(0x3ff5342b569d4f82),
    f64::from_bits(0x3ff56f4736b527da),
    f64::from_bits(0x3ff5ab07dd485429),
    f64::from_bits(0x3ff5e76f15ad2148),
    f64::from_bits(0x3ff6247eb03a5585),
    f64::from_bits(0x3ff6623882552225),
    f64::from_bits(0x3ff6a09e667f3bcd),
    f64::from_bits(0x3ff6dfb23c651a2f),
    f64::from_bits(0x3ff71f75e8ec5f74),
    f64::from_bits(0x3ff75feb564267c9),
    f64::from_bits(0x3ff7a11473eb0187),
    f64::from_bits(0x3ff7e2f336cf4e62),
    f64::from_bits(0x3ff82589994cce13),
    f64::from_bits(0x3ff868d99b4492ed),
    f64::from_bits(0x3ff8ace5422aa0db),
    f64::from_bits(0x3ff8f1ae99157736),
    f64::from_bits(0x3ff93737b0cdc5e5),
    f64::from_bits(0x3ff97d829fde4e50),
    f64::from_bits(0x3ff9c49182a3f090),
    f64::from_bits(0x3ffa0c667b5de565),
    f64::from_bits(0x3ffa5503b23e255d),
    f64::from_bits(0x3ffa9e6b5579fdbf),
    f64::from_bits(0x3ffae89f995ad3ad),
    f64::from_bits(0x3ffb33a2b84f15fb),
    f64::from_bits(0x3ffb7f76f2fb5e47),
    f64::from_bits(0x3ffbcc1e904bc1d2),
    f64::from_bits(0x3ffc199bdd85529c),
    f64::from_bits(0x3ffc67f12e57d14b),
    f64::from_bits(0x3ffcb720dcef9069),
    f64::from_bits(0x3ffd072d4a07897c),
    f64::from_bits(0x3ffd5818dcfba487),
    f64::from_bits(0x3ffda9e603db3285),
    f64::from_bits(0x3ffdfc97337b9b5f),
    f64::from_bits(0x3ffe502ee78b3ff6),
    f64::from_bits(0x3ffea4afa2a490da),
    f64::from_bits(0x3ffefa1bee615a27),
    f64::from_bits(0x3fff50765b6e4540),
    f64::from_bits(0x3fffa7c1819e90d8),
];

/// 1/2!, …, 1/6!: e^r − 1 = r + r² Σ EXP_i r^i, to r⁶.
const EXP: [f64; 6] = [
    1.0 / 2.0,
    1.0 / 6.0,
    1.0 / 24.0,
    1.0 / 120.0,
    1.0 / 720.0,
    0.0,
];

/// e^x in double precision (≤ 1 ulp from the library).
///
/// ```
/// let y = hydro_core::f64math::exp(1.0);
/// assert!((y - core::f64::consts::E).abs() <= 2.0 * f64::EPSILON);
/// assert_eq!(hydro_core::f64math::exp(-800.0), 0.0);
/// ```
#[inline]
pub fn exp(x: f64) -> f64 {
    if x.is_nan() || x.abs() > EXP_FAST_MAX {
        // Over/underflow, subnormal results, NaN: the library's answer.
        return ComplexField::exp(x);
    }
    // x = (64 k + j) ln2/64 + r, |r| ≤ ln2/128 (+ rounding), e^x = 2^k 2^(j/64) e^r.
    let (n, nf) = round(x * (64.0 * LOG2_E)); // |n| ≤ 65 408
    let r = (x - nf * (LN2_HI / 64.0)) - nf * (LN2_LO / 64.0); // LN2_HI/64: 32 bits, n·it exact
    let p = r + r * r * horner2(r, &EXP); // e^r − 1, truncation < 10⁻¹⁹
    #[allow(clippy::indexing_slicing, reason = "n & 63 < 64")]
    let t = EXP2_J64[(n & 63) as usize];
    (t + t * p) * pow2(n >> 6) // n >> 6 = ⌊n/64⌋ ∈ [−1022, 1022]
}

/// The Taylor coefficients of tanh x = x + x z Σ TANH_i z^i, z = x², to
/// x³⁷: 2^{2n}(2^{2n} − 1) B_{2n}/(2n)! for n = 2..=19 (B: Bernoulli
/// numbers, computed exactly and rounded once). Truncation on |x| < 0.55:
/// < 4·10⁻¹⁸ relative.
const TANH: [f64; 18] = [
    -0.3333333333333333,
    0.13333333333333333,
    -0.05396825396825397,
    0.021869488536155203,
    -0.008863235529902197,
    0.003592128036572481,
    -0.0014558343870513183,
    0.000590027440945586,
    -0.00023912911424355248,
    9.691537956929451e-05,
    -3.927832388331683e-05,
    1.5918905069328964e-05,
    -6.451689215655431e-06,
    2.6147711512907546e-06,
    -1.0597268320104654e-06,
    4.294911078273806e-07,
    -1.7406618963571648e-07,
    7.054636946400968e-08,
];

/// tanh x in double precision (≤ 3 ulp from the library).
///
/// ```
/// use hydro_core::f64math::tanh;
/// assert!((tanh(0.5) - 0.462_117_157_260_009_8).abs() < 1e-16);
/// assert_eq!(tanh(30.0), 1.0);
/// assert_eq!(tanh(-30.0), -1.0);
/// ```
#[inline]
pub fn tanh(x: f64) -> f64 {
    let a = x.abs();
    let t = if a < 0.55 {
        let z = a * a;
        a + a * z * horner2(z, &TANH)
    } else if a < 22.0 {
        let e = exp(-2.0 * a); // ≤ e^{−1.1} < 1/3
        1.0 - 2.0 * e / (1.0 + e)
    } else if a >= 22.0 {
        1.0 // tanh 22 = 1 − 1.6·10⁻¹⁹ rounds to 1
    } else {
        return x; // NaN
    };
    t.copysign(x)
}

/// π/2 = PIO2_1 + PIO2_2 + PIO2_3 + PIO2_3T (fdlibm); the first three with 33
/// significant bits, so k·PIO2_i is exact for |k| < 2²⁰.
const PIO2_1: f64 = f64::from_bits(0x3ff9_21fb_5440_0000);
const PIO2_2: f64 = f64::from_bits(0x3dd0_b461_1a60_0000);
const PIO2_3: f64 = f64::from_bits(0x3ba3_198a_2e00_0000);
const PIO2_3T: f64 = f64::from_bits(0x397b_839a_2520_49c1); // 8.478 427 660 368 9·10⁻³²
/// (−1)^(i+1)/(2i + 3)! for i = 0..8: sin r = r + r z Σ SIN_i z^i, z = r², to r¹⁷.
const SIN: [f64; 8] = [
    -1.0 / 6.0,
    1.0 / 120.0,
    -1.0 / 5_040.0,
    1.0 / 362_880.0,
    -1.0 / 39_916_800.0,
    1.0 / 6_227_020_800.0,
    -1.0 / 1_307_674_368_000.0,
    1.0 / 355_687_428_096_000.0,
];
/// (−1)^i/(2i + 4)! for i = 0..7: cos r = (1 − z/2) + z² Σ COS_i z^i, to
/// r¹⁶ (the last entry zero: [`horner2`] takes pairs).
const COS: [f64; 8] = [
    1.0 / 24.0,
    -1.0 / 720.0,
    1.0 / 40_320.0,
    -1.0 / 3_628_800.0,
    1.0 / 479_001_600.0,
    -1.0 / 87_178_291_200.0,
    1.0 / 20_922_789_888_000.0,
    0.0,
];
/// Largest |x| reduced here (|k| ≤ 636 620 < 2²⁰).
const SIN_COS_MAX: f64 = 1e6;
/// 2⁻²⁷: below it x³/6 < 2⁻⁵⁴ |x| / 6 and x²/2 < 2⁻⁵⁵, so (x, 1) are the
/// rounded sin x and cos x.
const SIN_COS_TINY: f64 = 1.0 / 134_217_728.0;

/// (sin x, cos x) in double precision (≤ 1 ulp from the library for
/// |x| ≤ 10 away from a zero, 4.5·10⁻¹⁶ absolute up to 10⁶).
///
/// ```
/// let (s, c) = hydro_core::f64math::sin_cos(1.0);
/// assert!((s - 1.0_f64.sin()).abs() < 2e-16 && (c - 1.0_f64.cos()).abs() < 2e-16);
/// ```
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    if x.is_nan() || x.abs() > SIN_COS_MAX {
        // Huge or non-finite: the library's exact reduction (rare, cost irrelevant).
        return ComplexField::sin_cos(x);
    }
    if x.abs() < SIN_COS_TINY {
        // sin x = x, cos x = 1 once rounded; and the sign of −0 kept.
        return (x, 1.0);
    }
    let (k, kf) = round(x * core::f64::consts::FRAC_2_PI); // |k| ≤ 636 620
    let r = (((x - kf * PIO2_1) - kf * PIO2_2) - kf * PIO2_3) - kf * PIO2_3T; // |r| ≲ π/4
    let z = r * r;
    let s = r + r * z * horner2(z, &SIN);
    // cos r = w + ((1 − w) − z/2 + z² Q(z)), w = 1 − z/2: the rounding of
    // 1 − z/2 is carried into the small part (fdlibm's kernel does the
    // same), instead of 1 + z P(z), which lost up to 1.5 ulp near |r| = π/4.
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    let c = w + (((1.0 - w) - hz) + z * z * horner2(z, &COS));
    match k & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    extern crate std;
    use std::eprintln;

    /// Error of `have` against the library's `want`, in ulp of `want`.
    fn ulps(have: f64, want: f64) -> f64 {
        let w = want.abs();
        if w == 0.0 {
            return (have - want).abs() / f64::MIN_POSITIVE;
        }
        let ulp = f64::from_bits(w.to_bits() + 1) - w;
        (have - want).abs() / ulp
    }

    /// `n` evenly spaced points on [lo, hi], both ends included, plus a
    /// deterministic jitter of up to half a spacing (so that the sweep is
    /// not aligned with the reduction's breakpoints).
    fn sweep(lo: f64, hi: f64, n: u32) -> impl Iterator<Item = f64> {
        let h = (hi - lo) / f64::from(n);
        let mut s: u64 = 0x9e37_79b9_7f4a_7c15;
        (0..=n).map(move |i| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            let j = (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
            (lo + h * (f64::from(i) + j)).clamp(lo, hi)
        })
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
            assert_eq!(round(x), (k, k as f64), "{x}");
        }
        for k in [-(1_i64 << 50), -636_620, -1022, 1023, 636_620, 1 << 50] {
            assert_eq!(round(k as f64 + 0.25), (k, k as f64));
        }
    }

    #[test]
    fn exp_within_1_5_ulp() {
        let mut worst = 0.0_f64;
        for x in sweep(-EXP_FAST_MAX, EXP_FAST_MAX, 4_000_000).chain(sweep(-1.0, 1.0, 1_000_000)) {
            worst = worst.max(ulps(exp(x), ComplexField::exp(x)));
        }
        eprintln!("exp: worst {worst} ulp");
        assert!(worst <= 1.5, "exp: {worst} ulp");
        assert_eq!(exp(0.0), 1.0);
        assert_eq!(exp(710.0), f64::INFINITY);
        assert_eq!(exp(-750.0), 0.0);
        assert_eq!(exp(-709.0), ComplexField::exp(-709.0));
        assert!(exp(f64::NAN).is_nan());
        assert_eq!(exp(f64::NEG_INFINITY), 0.0);
        assert_eq!(exp(f64::INFINITY), f64::INFINITY);
    }

    #[test]
    fn tanh_within_3_ulp() {
        let mut worst = 0.0_f64;
        for x in sweep(-25.0, 25.0, 4_000_000).chain(sweep(-0.6, 0.6, 1_000_000)) {
            worst = worst.max(ulps(tanh(x), ComplexField::tanh(x)));
        }
        // Tiny arguments, where tanh x = x to f64 precision.
        for x in [1e-300_f64, -3e-200, 1e-20, 2e-9, 1e-5] {
            worst = worst.max(ulps(tanh(x), ComplexField::tanh(x)));
        }
        eprintln!("tanh: worst {worst} ulp");
        assert!(worst <= 3.0, "tanh: {worst} ulp");
        assert!(tanh(f64::NAN).is_nan());
        assert_eq!(tanh(f64::INFINITY), 1.0);
        assert_eq!(tanh(f64::NEG_INFINITY), -1.0);
        assert_eq!(tanh(-0.0).to_bits(), (-0.0_f64).to_bits());
    }

    #[test]
    fn sin_cos_within_1_5_ulp() {
        // Relative error where |value| ≥ 1e-3 and absolute error everywhere,
        // over joint-angle arguments (|x| ≤ 10) and the whole reduced range.
        let measure = |lo: f64, hi: f64, n: u32| {
            let (mut rel, mut abs) = (0.0_f64, 0.0_f64);
            for x in sweep(lo, hi, n) {
                let (s, c) = sin_cos(x);
                let (ws, wc) = ComplexField::sin_cos(x);
                for (have, want) in [(s, ws), (c, wc)] {
                    if want.abs() >= 1e-3 {
                        rel = rel.max(ulps(have, want));
                    }
                    abs = abs.max((have - want).abs());
                }
            }
            (rel, abs)
        };
        let (rel, abs) = measure(-10.0, 10.0, 8_000_000);
        let (_, abs_big) = measure(-SIN_COS_MAX, SIN_COS_MAX, 4_000_000);
        eprintln!("sin_cos: worst {rel} ulp, {abs} abs (|x| <= 10), {abs_big} abs (|x| <= 1e6)");
        assert!(
            rel <= 1.5 && abs <= 4.5e-16,
            "|x| <= 10: {rel} ulp, {abs} absolute"
        );
        assert!(abs_big <= 4.5e-16, "|x| <= 1e6: {abs_big} absolute");
        // Where an outside review found 1 + z P(z) 2 ulp from the library
        // (1.5 from the exact value; now 0.5): cos of the reduced argument
        // near |r| = π/4, for sin at 2.33 and cos at 1723.9.
        for x in [2.330_052_798_389_099_5, 1_723.948_968_657_399_5] {
            let ((s, c), (ws, wc)) = (sin_cos(x), ComplexField::sin_cos(x));
            assert!(ulps(s, ws) <= 1.0 && ulps(c, wc) <= 1.0, "{x}");
        }
        let (s, c) = sin_cos(-0.0);
        assert_eq!((s.to_bits(), c), ((-0.0_f64).to_bits(), 1.0));
        assert_eq!(sin_cos(1e-9), (1e-9, 1.0));
        assert_eq!(sin_cos(1e30), ComplexField::sin_cos(1e30_f64));
        let (s, c) = sin_cos(f64::NAN);
        assert!(s.is_nan() && c.is_nan());
        let (s, c) = sin_cos(f64::INFINITY);
        assert!(s.is_nan() && c.is_nan());
    }
}
