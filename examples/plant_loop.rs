//! Steps the paper scenario's plant (f64) from 256 seeded states around the
//! initial one, the states of `benches/plant.rs`, for instruction counting
//! under valgrind (the repeatable proxy for the plant's cost):
//!
//! ```text
//! cargo build --release --example plant_loop
//! valgrind --tool=callgrind target/release/examples/plant_loop physical rk4 1000
//! valgrind --tool=callgrind target/release/examples/plant_loop physical rk4 11000
//! ```
//! (instructions per step = difference of the totals / 10000). The first
//! argument is `physical` or `ideal` (the plant model), the second `rk4` (one
//! RK4 step of 0.1 ms) or `derivative` (one evaluation of ẋ).

use hydro::core::na::Vector2;
use hydro::sim::hydraulic_arm::ArmState;
use hydro::sim::integrate::{Integrator, Rk4};
use hydro::sim::physics::PlantModel;
use hydro::sim::plant::Plant;
use hydro::sim::scenario::Scenario;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use std::hint::black_box;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let model = args.get(1).map_or("physical", String::as_str);
    let what = args.get(2).map_or("rk4", String::as_str);
    let n: usize = args.get(3).and_then(|v| v.parse().ok()).unwrap_or(10_000);
    let setup = Scenario::paper().build::<2>().expect("shipped scenario");
    let mut plant = setup.plant;
    if model == "ideal" {
        plant.physics.model = PlantModel::Ideal;
    }
    let mut rng = StdRng::seed_from_u64(0);
    let states: Vec<(ArmState<2>, Vector2<f64>)> = (0..256)
        .map(|_| {
            let mut x = setup.x0;
            x.q += Vector2::new(rng.random_range(-0.1..0.1), rng.random_range(-0.1..0.1));
            x.dq = Vector2::new(rng.random_range(-0.5..0.5), rng.random_range(-0.5..0.5));
            x.p1 += Vector2::new(rng.random_range(-1e6..1e6), rng.random_range(-1e6..1e6));
            let u = Vector2::new(rng.random_range(-5.0..5.0), rng.random_range(-5.0..5.0));
            (x, u)
        })
        .collect();
    let mut acc = 0.0;
    for k in 0..n {
        let (x, u) = &states[k & 255];
        let y = if what == "derivative" {
            plant.derivative(black_box(1.0), black_box(x), black_box(u))
        } else {
            Rk4.step(&plant, black_box(1.0), black_box(x), black_box(u), 1e-4)
        };
        acc += black_box(y).q[0];
    }
    println!("{acc}");
}
