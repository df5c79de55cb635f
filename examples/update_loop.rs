//! Runs the paper's 2-DOF controller `update` in a loop on synthetic sensor
//! data, for instruction counting under valgrind (the repeatable proxy for
//! the cost on a target):
//!
//! ```text
//! cargo build --release --example update_loop
//! valgrind --tool=callgrind target/release/examples/update_loop f32 ppf-rise-nn 1000
//! valgrind --tool=callgrind target/release/examples/update_loop f32 ppf-rise-nn 11000
//! ```
//! (instructions per update = difference of the totals / 10000; see
//! `scripts/instructions.sh`).

use hydro::core::na::Vector2;
use hydro::core::{paper, Controller, Measurement, Real, Reference, Variant};
use std::hint::black_box;

fn run<T: Real>(variant: Variant, n: usize) -> T {
    let c = |x: f64| -> T { hydro::core::real::c(x) };
    let ctrl = paper::controller_config::<T>()
        .with_variant(variant)
        .build(paper::nominal_arm())
        .expect("valid");
    let mut state = ctrl.init_state();
    let mut acc = T::zero();
    for k in 0..n {
        let t = k as f64 * 1e-4;
        let (s, co) = (1.2 * t).sin_cos();
        let (s2, c2) = (2.0 * t).sin_cos();
        let r = Reference {
            q: Vector2::new(c(0.4 * s + 1.0), c(0.2 * s2 + 0.2)),
            dq: Vector2::new(c(0.48 * co), c(0.4 * c2)),
            ddq: Vector2::new(c(-0.576 * s), c(-0.8 * s2)),
            dddq: Vector2::new(c(-0.6912 * co), c(-1.6 * c2)),
        };
        let m = Measurement {
            q: r.q + Vector2::new(c(0.003 * (7.0 * t).sin()), c(-0.002)),
            dq: r.dq,
            p1: Vector2::new(c(4e6 + 1e5 * s), c(6e6)),
            p2: Vector2::new(c(2e6), c(5e6 - 1e5 * s2)),
        };
        let cmd = ctrl.update(&mut state, black_box(&m), black_box(&r), c(t), c(1e-4));
        acc += cmd.u[0];
    }
    acc
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let scalar = args.get(1).map_or("f32", String::as_str);
    let variant = args
        .get(2)
        .and_then(|v| Variant::from_name(v))
        .unwrap_or(Variant::PpfRiseNn);
    let n = args.get(3).and_then(|v| v.parse().ok()).unwrap_or(10_000);
    match scalar {
        "f64" => println!("{}", run::<f64>(variant, n)),
        _ => println!("{}", run::<f32>(variant, n)),
    }
}
