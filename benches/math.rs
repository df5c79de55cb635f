//! Cost of the f64 elementary functions of the step: the library's
//! (`math/{exp,tanh,sin_cos}/libm`, std's, i.e. glibc on Linux) against
//! `hydro_core::f64math` (`.../f64math`), side by side in one run. Each
//! iteration evaluates the function on 256 arguments spread over the range
//! the controller and plant use (|x| ≤ 8 for exp and tanh, joint angles
//! and phases up to 200 rad for sin_cos) and sums the results.

use criterion::{criterion_group, criterion_main, Criterion};
use hydro::core::f64math;
use std::hint::black_box;

/// 256 arguments on [−a, a], not aligned with the reductions' breakpoints.
fn args(a: f64) -> Vec<f64> {
    (0..256)
        .map(|i| a * (2.0 * (f64::from(i) + 0.371) / 256.0 - 1.0))
        .collect()
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("math");
    let small = args(8.0);
    let angles = args(200.0);
    // Each function named at its call site (no function pointer), so that
    // it is inlined into the loop as into the controller.
    macro_rules! pair {
        ($name:literal, $lib:expr, $fast:expr) => {
            g.bench_function(concat!($name, "/libm"), |b| {
                b.iter(|| black_box(&small).iter().map(|&x| $lib(x)).sum::<f64>())
            });
            g.bench_function(concat!($name, "/f64math"), |b| {
                b.iter(|| black_box(&small).iter().map(|&x| $fast(x)).sum::<f64>())
            });
        };
    }
    pair!("exp", f64::exp, f64math::exp);
    pair!("tanh", f64::tanh, f64math::tanh);
    g.bench_function("sin_cos/libm", |b| {
        b.iter(|| {
            black_box(&angles)
                .iter()
                .map(|&x| {
                    let (s, c) = x.sin_cos();
                    s + c
                })
                .sum::<f64>()
        })
    });
    g.bench_function("sin_cos/f64math", |b| {
        b.iter(|| {
            black_box(&angles)
                .iter()
                .map(|&x| {
                    let (s, c) = f64math::sin_cos(x);
                    s + c
                })
                .sum::<f64>()
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
