//! `update` on arbitrary bit patterns: the input is read as a sequence of
//! f64 (8 bytes) and f32 (4 bytes) values for every input of `update`
//! (q, q̇, P1, P2, x1d … x⃛1d, t, dt), for each of the three variants. After
//! a sane first sample (so that z2(0), z3(0) latch on sane values, as a
//! firmware start-up would), fuzzed samples alternate with sane ones.
//! Checked on every call, and after each fuzzed sample, by the same function
//! as tests/proptest_update.rs (`tests/support/update_invariants.rs`,
//! included below): no panic, u finite and within ±valve_limit_v, the
//! controller state finite and valid, a refused sample advances no state of
//! the law, the sane sample after it is finite and bounded, and a reset
//! gives the fresh controller back.
#![no_main]

#[path = "../../tests/support/update_invariants.rs"]
mod update_invariants;

use hydro_core::real::{c, Real};
use hydro_core::{Controller, Variant};
use libfuzzer_sys::fuzz_target;
use update_invariants::{check_sample, check_update_invariants, controller, sane, VALUES};

fn run<T: Real + core::fmt::Debug>(values: &[T]) {
    for variant in Variant::ALL {
        let ctrl = controller::<T>(variant);
        let mut s = ctrl.init_state();
        let (m0, r0) = sane::<T>();
        let ts: T = c(1e-4);
        let mut t = T::zero();
        if let Err(e) = check_sample(&ctrl, &mut s, &m0, &r0, t, ts) {
            panic!("{}: {e}", variant.name());
        }
        for x in values.chunks_exact(VALUES) {
            t += ts;
            if let Err(e) = check_update_invariants(&ctrl, &mut s, x, t) {
                panic!("{}: {e} for {x:?}", variant.name());
            }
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
