//! `update` on arbitrary bit patterns: the input is read as a sequence of
//! f64 (8 bytes) and f32 (4 bytes) values for every input of `update`
//! (q, q̇, P1, P2, x1d … x⃛1d, t, dt), for each of the three variants. After
//! a sane first sample (so that z2(0), z3(0) latch on sane values, as a
//! firmware start-up would), fuzzed samples alternate with sane ones.
//! Checked on every call: no panic, u finite and within ±valve_limit_v, and
//! the controller state (integrals, weights, latched offsets, the
//! acceleration observer, the supervisor's timers and shares) stays finite.
#![no_main]

use hydro_core::na::Vector2;
use hydro_core::real::{c, Real};
use hydro_core::{paper, Controller, Measurement, Reference, Variant};
use libfuzzer_sys::fuzz_target;

const VALUES: usize = 18;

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

fn run<T: Real>(values: &[T]) {
    for variant in Variant::ALL {
        let ctrl = paper::controller_config::<T>()
            .with_variant(variant)
            .build(paper::nominal_arm())
            .unwrap();
        let limit = ctrl.config().valve_limit_v;
        let mut s = ctrl.init_state();
        let (m0, r0) = sane::<T>();
        let ts: T = c(1e-4);
        let mut t = T::zero();
        let check = |u: &Vector2<T>, s: &hydro_core::ControllerState<T, 2, { paper::NODES }>| {
            for (ui, li) in u.iter().zip(limit.iter()) {
                assert!(ui.is_finite() && ui.abs() <= *li, "u = {u:?}");
            }
            // The same state check as tests/proptest_update.rs.
            let sup = &s.supervisor;
            assert!(
                s.rise1.iter().chain(s.rise2.iter()).chain(s.w_hat.iter())
                    .chain(s.z2_0.iter()).chain(s.z3_0.iter())
                    .chain(s.acceleration.v_hat.iter()).chain(s.acceleration.d_hat.iter())
                    .chain(sup.outside_s.iter()).chain(sup.window_s.iter())
                    .chain(sup.window_use.iter()).chain(sup.outside_share.iter())
                    .chain(sup.saturated_share.iter())
                    .chain([sup.fault_s, sup.last_dt].iter())
                    .all(|x| x.is_finite())
                    // Exit ages start at the scalar's largest value: never NaN.
                    && sup.exits.iter().flatten().all(|a| a.partial_cmp(a).is_some()),
                "state not finite: {s:?}"
            );
        };
        let cmd = ctrl.update(&mut s, &m0, &r0, t, ts);
        check(&cmd.u, &s);
        for x in values.chunks_exact(VALUES) {
            let v = |k: usize| Vector2::new(x[k], x[k + 1]);
            let m = Measurement { q: v(0), dq: v(2), p1: v(4), p2: v(6) };
            let r = Reference { q: v(8), dq: v(10), ddq: v(12), dddq: v(14) };
            let cmd = ctrl.update(&mut s, &m, &r, x[16], x[17]);
            check(&cmd.u, &s);
            t += ts;
            let cmd = ctrl.update(&mut s, &m0, &r0, t, ts);
            check(&cmd.u, &s);
        }
    }
}

fuzz_target!(|data: &[u8]| {
    let f64s: Vec<f64> = data
        .chunks_exact(8)
        .map(|b| f64::from_le_bytes(b.try_into().unwrap()))
        .collect();
    run::<f64>(&f64s);
    let f32s: Vec<f32> = data
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes(b.try_into().unwrap()))
        .collect();
    run::<f32>(&f32s);
});
