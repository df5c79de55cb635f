//! Cost of the plant: `plant/derivative` and `plant/rk4_step` on the paper
//! scenario (f64, its physical plant), seeded states around the initial
//! one, and the same on the ideal plant (8) (`*_ideal`), side by side.

use criterion::{criterion_group, criterion_main, Criterion};
use hydro::core::na::Vector2;
use hydro::sim::hydraulic_arm::ArmState;
use hydro::sim::integrate::{Integrator, Rk4};
use hydro::sim::physics::PlantModel;
use hydro::sim::plant::Plant;
use hydro::sim::scenario::Scenario;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use std::hint::black_box;

fn benches(c: &mut Criterion) {
    let setup = Scenario::paper().build::<2>().expect("shipped scenario");
    let plant = setup.plant;
    let mut rng = StdRng::seed_from_u64(0);
    let states: Vec<(ArmState<2>, Vector2<f64>)> = (0..256)
        .map(|_| {
            let mut x = setup.x0;
            x.q += Vector2::new(rng.random_range(-0.1..0.1), rng.random_range(-0.1..0.1));
            x.dq = Vector2::new(rng.random_range(-0.5..0.5), rng.random_range(-0.5..0.5));
            x.p1 += Vector2::new(rng.random_range(-1e6..1e6), rng.random_range(-1e6..1e6));
            (
                x,
                Vector2::new(rng.random_range(-5.0..5.0), rng.random_range(-5.0..5.0)),
            )
        })
        .collect();
    let mut g = c.benchmark_group("plant");
    let mut k = 0usize;
    g.bench_function("derivative", |b| {
        b.iter(|| {
            let (x, u) = &states[k & 255];
            k += 1;
            black_box(plant.derivative(black_box(1.0), black_box(x), black_box(u)))
        })
    });
    g.bench_function("rk4_step", |b| {
        b.iter(|| {
            let (x, u) = &states[k & 255];
            k += 1;
            black_box(Rk4.step(&plant, black_box(1.0), black_box(x), black_box(u), 1e-4))
        })
    });
    let mut ideal = plant;
    ideal.physics.model = PlantModel::Ideal;
    g.bench_function("derivative_ideal", |b| {
        b.iter(|| {
            let (x, u) = &states[k & 255];
            k += 1;
            black_box(ideal.derivative(black_box(1.0), black_box(x), black_box(u)))
        })
    });
    g.bench_function("rk4_step_ideal", |b| {
        b.iter(|| {
            let (x, u) = &states[k & 255];
            k += 1;
            black_box(Rk4.step(&ideal, black_box(1.0), black_box(x), black_box(u), 1e-4))
        })
    });
    g.finish();
}

criterion_group!(plant, benches);
criterion_main!(plant);
