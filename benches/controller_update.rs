//! Cost of one control step: `controller_update/{f32,f64}/N={2,3,6}/{variant}`.
//! N = 2 is the paper's configuration; N = 3, 6 the synthetic arm of
//! `common::synthetic`. Inputs are seeded; the state is warmed up by 100
//! updates outside the timing, then each iteration runs one `update` on the
//! next of 256 pre-generated samples.

mod common;

use common::{inputs, paper_setup, rng, synthetic, H};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use hydro::core::{ArmDynamics, Controller, ControllerConfig, Real, Variant};
use std::hint::black_box;

fn bench_one<T: Real, A: ArmDynamics<T, N> + Copy, const N: usize>(
    c: &mut Criterion,
    scalar: &str,
    (cfg, arm): (ControllerConfig<T, N, H>, A),
) {
    let mut group = c.benchmark_group(format!("controller_update/{scalar}/N={N}"));
    for v in Variant::ALL {
        let ctrl = cfg.with_variant(v).build(arm).expect("valid");
        let mut r = rng();
        let samples: Vec<_> = (0..256).map(|_| inputs::<T, N>(&mut r)).collect();
        let mut state = ctrl.init_state();
        let dt = hydro::core::real::c::<T>(1e-4);
        // The samples' times are random, not increasing: each update forgets
        // the last one, so that every update runs the law (not `bad_time`).
        for (m, rf, t) in samples.iter().take(100) {
            state.last_t = None;
            ctrl.update(&mut state, m, rf, *t, dt);
        }
        let mut k = 0usize;
        group.bench_function(BenchmarkId::from_parameter(v.name()), |b| {
            b.iter(|| {
                let (m, rf, t) = &samples[k & 255];
                k += 1;
                state.last_t = None;
                black_box(ctrl.update(&mut state, black_box(m), black_box(rf), *t, dt))
            })
        });
    }
    group.finish();
}

fn benches(c: &mut Criterion) {
    bench_one::<f32, _, 2>(c, "f32", paper_setup());
    bench_one::<f64, _, 2>(c, "f64", paper_setup());
    bench_one::<f32, _, 3>(c, "f32", synthetic());
    bench_one::<f64, _, 3>(c, "f64", synthetic());
    bench_one::<f32, _, 6>(c, "f32", synthetic());
    bench_one::<f64, _, 6>(c, "f64", synthetic());
}

criterion_group!(controller, benches);
criterion_main!(controller);
