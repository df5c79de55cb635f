//! The whole 20 s paper closed loop per controller (200 001 samples, RK4 at
//! dt = Ts = 1e-4, recording at the default decimation, metrics on every
//! sample): `closed_loop/paper_20s/{variant}`.

use criterion::{criterion_group, criterion_main, Criterion};
use hydro::core::Variant;
use hydro::sim::run::Method;
use hydro::sim::scenario::Scenario;
use hydro::sim::study::run_scenario;
use std::hint::black_box;

fn benches(c: &mut Criterion) {
    let s = Scenario::paper();
    let mut g = c.benchmark_group("closed_loop/paper_20s");
    g.sample_size(10);
    for v in Variant::ALL {
        g.bench_function(v.name(), |b| {
            b.iter(|| black_box(run_scenario(black_box(&s), v, Method::Rk4, None).expect("runs")))
        });
    }
    g.finish();
}

criterion_group!(closed_loop, benches);
criterion_main!(closed_loop);
