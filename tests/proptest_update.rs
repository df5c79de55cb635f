//! Property tests of `update` over arbitrary bit patterns (issue 6, part 3):
//! every input of `update` (the four measurement vectors, the four reference
//! vectors, t and dt) is drawn from every f64 / f32 bit pattern (NaN with any
//! payload, ±inf, subnormals, huge and tiny values, ±0), for each of the
//! three variants, from a fresh state and from a state that already ran.
//! Checked: no panic, u finite and within ±valve_limit_v, the controller
//! state finite and valid afterwards, a refused sample advances no state
//! of the law, a sane sample afterwards is again finite and bounded, and a
//! reset gives the fresh controller back. The checks are `support/update_invariants.rs`, shared with the fuzz
//! target `fuzz/fuzz_targets/update.rs`.

#[path = "support/update_invariants.rs"]
mod update_invariants;

use hydro::core::real::c;
use hydro::core::{Controller, Real, Variant};
use proptest::prelude::*;
use update_invariants::{check_sample, check_update_invariants, controller, sane, VALUES};

/// 18 arbitrary values: q, q̇, P1, P2, x1d, ẋ1d, ẍ1d, x⃛1d (2 each), t, dt,
/// on a fresh state or one that ran three sane samples.
fn check<T: Real + std::fmt::Debug>(x: &[T], warm: bool) -> Result<(), TestCaseError> {
    assert_eq!(x.len(), VALUES);
    let (m0, r0) = sane::<T>();
    for variant in Variant::ALL {
        let ctrl = controller::<T>(variant);
        let mut s = ctrl.init_state();
        let fail = |e: String| TestCaseError::fail(format!("{}: {e} for {x:?}", variant.name()));
        if warm {
            for k in 0..3 {
                let t: T = c(k as f64 * 1e-4);
                check_sample(&ctrl, &mut s, &m0, &r0, t, c(1e-4)).map_err(fail)?;
            }
        }
        check_update_invariants(&ctrl, &mut s, x, c(1e-3)).map_err(fail)?;
    }
    Ok(())
}

/// Any f64 bit pattern; a quarter of the draws are picked from the edge
/// cases so that they are not left to chance.
fn any_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        3 => any::<u64>().prop_map(f64::from_bits),
        1 => prop::sample::select(vec![
            f64::NAN, f64::INFINITY, f64::NEG_INFINITY, f64::MAX, f64::MIN, f64::MIN_POSITIVE,
            5e-324, -5e-324, 0.0, -0.0, 1e300, -1e300, 1e-300, 1e7, 1e-4, 1.0,
        ]),
    ]
}

fn any_f32() -> impl Strategy<Value = f32> {
    prop_oneof![
        3 => any::<u32>().prop_map(f32::from_bits),
        1 => prop::sample::select(vec![
            f32::NAN, f32::INFINITY, f32::NEG_INFINITY, f32::MAX, f32::MIN, f32::MIN_POSITIVE,
            1e-45, -1e-45, 0.0, -0.0, 1e30, -1e30, 1e7, 1e-4, 1.0,
        ]),
    ]
}

/// Plausible magnitudes with one field at a time replaced by an arbitrary
/// bit pattern: reaches the deep parts of `update` that an all-random draw
/// rarely gets past the non-finite check.
fn one_bad_f64() -> impl Strategy<Value = Vec<f64>> {
    (
        prop::collection::vec(-2.0f64..2.0, 18),
        0usize..18,
        any_f64(),
    )
        .prop_map(|(mut x, k, bad)| {
            for (i, v) in x.iter_mut().enumerate() {
                *v = match i {
                    4..=7 => 5e6 + *v * 2.5e6, // pressures
                    16 => v.abs() * 10.0,      // t
                    17 => 1e-4,                // dt
                    _ => *v,
                };
            }
            x[k] = bad;
            x
        })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn f64_any_bits(x in prop::collection::vec(any_f64(), 18), warm in any::<bool>()) {
        check::<f64>(&x, warm)?;
    }

    #[test]
    fn f32_any_bits(x in prop::collection::vec(any_f32(), 18), warm in any::<bool>()) {
        check::<f32>(&x, warm)?;
    }

    #[test]
    fn f64_one_field_bad(x in one_bad_f64(), warm in any::<bool>()) {
        check::<f64>(&x, warm)?;
    }

    #[test]
    fn f32_one_field_bad(x in one_bad_f64(), warm in any::<bool>()) {
        let x32: Vec<f32> = x.iter().map(|&v| v as f32).collect();
        check::<f32>(&x32, warm)?;
    }
}
