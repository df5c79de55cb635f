//! Property tests of `update` over arbitrary bit patterns (issue 6, part 3):
//! every input of `update` (the four measurement vectors, the four reference
//! vectors, t and dt) is drawn from every f64 / f32 bit pattern (NaN with any
//! payload, ±inf, subnormals, huge and tiny values, ±0), for each of the
//! three variants, from a fresh state and from a state that already ran.
//! Checked: no panic, u finite and within ±valve_limit_v, the controller
//! state finite afterwards, and a sane sample afterwards is again finite and
//! bounded.

use hydro::core::na::Vector2;
use hydro::core::real::c;
use hydro::core::{
    paper, BacksteppingController, Controller, ControllerState, Measurement, PlanarArm, Real,
    Reference, Variant,
};
use proptest::prelude::*;

type Ctrl<T> = BacksteppingController<T, PlanarArm<T, 2>, 2, { paper::NODES }>;

fn controller<T: Real>(v: Variant) -> Ctrl<T> {
    paper::controller_config::<T>()
        .with_variant(v)
        .build(paper::nominal_arm())
        .unwrap()
}

fn sane<T: Real>() -> (Measurement<T, 2>, Reference<T, 2>) {
    let v = |a: f64, b: f64| Vector2::new(c::<T>(a), c::<T>(b));
    (
        Measurement {
            q: v(1.0471975511965976, 0.1),
            dq: v(0.0, 0.0),
            p1: v(3.2e6, 3.5e6),
            p2: v(2e6, 3e6),
        },
        Reference {
            q: v(1.0, 0.2),
            dq: v(0.48, 0.4),
            ddq: v(0.0, 0.0),
            dddq: v(-0.576, -1.6),
        },
    )
}

fn state_finite<T: Real>(s: &ControllerState<T, 2, { paper::NODES }>) -> bool {
    s.rise1
        .iter()
        .chain(s.rise2.iter())
        .chain(s.w_hat.iter())
        .chain(s.z2_0.iter())
        .chain(s.z3_0.iter())
        .chain(s.acceleration.v_hat.iter())
        .chain(s.acceleration.d_hat.iter())
        .chain(s.supervisor.outside_s.iter())
        .chain(s.supervisor.window_s.iter())
        .chain(s.supervisor.window_use.iter())
        .chain(s.supervisor.outside_share.iter())
        .chain(s.supervisor.saturated_share.iter())
        .chain([s.supervisor.fault_s, s.supervisor.last_dt].iter())
        .all(|x| x.is_finite())
        // Exit ages start at the scalar's largest value and grow by dt: never NaN.
        && s.supervisor.exits.iter().flatten().all(|a| a.partial_cmp(a).is_some())
}

/// 18 arbitrary values: q, q̇, P1, P2, x1d, ẋ1d, ẍ1d, x⃛1d (2 each), t, dt.
fn check<T: Real + std::fmt::Debug>(x: &[T], warm: bool) -> Result<(), TestCaseError> {
    let v = |k: usize| Vector2::new(x[k], x[k + 1]);
    let m = Measurement {
        q: v(0),
        dq: v(2),
        p1: v(4),
        p2: v(6),
    };
    let r = Reference {
        q: v(8),
        dq: v(10),
        ddq: v(12),
        dddq: v(14),
    };
    let (m0, r0) = sane::<T>();
    for variant in Variant::ALL {
        let ctrl = controller::<T>(variant);
        let limit = ctrl.config().valve_limit_v;
        let mut s = ctrl.init_state();
        if warm {
            for k in 0..3 {
                let t: T = c(k as f64 * 1e-4);
                ctrl.update(&mut s, &m0, &r0, t, c(1e-4));
            }
        }
        let cmd = ctrl.update(&mut s, &m, &r, x[16], x[17]);
        for (u, l) in cmd.u.iter().zip(limit.iter()) {
            prop_assert!(
                u.is_finite() && u.abs() <= *l,
                "{}: u = {:?} for {:?}",
                variant.name(),
                cmd.u,
                x
            );
        }
        prop_assert!(state_finite(&s), "{}: state {:?}", variant.name(), s);
        let cmd = ctrl.update(&mut s, &m0, &r0, c(1e-3), c(1e-4));
        prop_assert!(cmd
            .u
            .iter()
            .zip(limit.iter())
            .all(|(u, l)| u.is_finite() && u.abs() <= *l));
        prop_assert!(state_finite(&s));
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
