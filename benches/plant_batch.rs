//! Issue 15 item 3, the experiment: does stepping several Monte-Carlo plants
//! at once pay? K = 4 perturbed paper plants (the study's ±40 % on masses,
//! inertias, payload, βe and valve gains), one RK4 step each of 0.1 ms:
//!
//! - `plant_batch/scalar_x4`: four calls of the plant's own `rk4_step`;
//! - `plant_batch/soa4`: one structure-of-arrays step of the same four
//!   plants (`soa2_x2`: two steps of two lanes, `soa1_x4`: four of one
//!   lane, the same code), written here (not shipped) with `[f64; K]`
//!   lanes and plain
//!   loops for LLVM to vectorise: the same equations (kinematics (6)–(8),
//!   the planar arm's M, bias and Cholesky solve, friction (2), valve flows
//!   (9)–(10), (P1)–(P4) with the free air and the cylinders' angles about
//!   stage 1 as the plant's step takes them, the disturbances
//!   once for all lanes as the lanes share t), the transcendental
//!   functions (sin_cos, tanh, powf) lane by lane, as scalar calls.
//!
//! Before timing, both paths run four whole 20-s runs at 1 ms samples with
//! 10 sub-steps (a PD law on q, the same for both) and print the largest
//! |q_soa − q_scalar|; the bar for shipping a batched path would be
//! 1e-9 rad.

use criterion::{criterion_group, criterion_main, Criterion};
use hydro::core::na::Vector2;
use hydro::core::real::small_sin_cos;
use hydro::core::real::{sin_cos, tanh};
use hydro::core::{Actuator, PlanarArm};
use hydro::sim::hydraulic_arm::{ArmState, HydraulicArm};
use hydro::sim::physics::AirSeries;
use hydro::sim::plant::Plant;
use hydro::sim::scenario::Scenario;
use std::hint::black_box;

/// The Monte-Carlo runs of the experiment.
const RUNS: usize = 4;
type Arm = HydraulicArm<PlanarArm<f64, 2>, 2>;

/// K paper plants with the Monte-Carlo study's factors (seeded).
fn plants() -> (Vec<Arm>, ArmState<2>) {
    let setup = Scenario::paper().build::<2>().expect("shipped scenario");
    let mut s = 0x9e37_79b9_7f4a_7c15_u64;
    let mut factor = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        1.0 + 0.4 * (2.0 * ((s >> 11) as f64 / (1u64 << 53) as f64) - 1.0)
    };
    let plants = (0..RUNS)
        .map(|_| {
            let mut cfg = *setup.plant.arm.config();
            for i in 0..2 {
                let f = factor();
                cfg.mass_kg[i] *= f;
                cfg.inertia_kgm2[i] *= f;
            }
            cfg.payload_kg *= factor();
            let mut h = setup.plant.hydraulics;
            h.supply.bulk_modulus_pa *= factor();
            for j in &mut h.joints {
                j.valve_gain *= factor();
            }
            HydraulicArm {
                arm: PlanarArm::new_unchecked(cfg),
                hydraulics: h,
                ..setup.plant
            }
        })
        .collect();
    (plants, setup.x0)
}

/// The K plants' parameters, lane by lane (geometry, fluid, limits and
/// disturbances are the scenario's, shared).
struct Batch<const K: usize> {
    plant: Arm,
    /// K_st and g Gc_s of the planar arm (its module docs), I_s.
    k: [[[f64; K]; 2]; 2],
    gc: [[f64; K]; 2],
    inertia: [[f64; K]; 2],
    beta_l: [f64; K],
    valve_gain: [[f64; K]; 2],
}

/// The batch's state: [q, q̇, P1, P2] per joint, lanes inside.
#[derive(Clone, Copy)]
struct State<const K: usize> {
    q: [[f64; K]; 2],
    dq: [[f64; K]; 2],
    p1: [[f64; K]; 2],
    p2: [[f64; K]; 2],
}

impl<const K: usize> State<K> {
    fn add_scaled(&self, h: f64, d: &Self) -> Self {
        let f = |a: &[[f64; K]; 2], b: &[[f64; K]; 2]| {
            let mut o = *a;
            for i in 0..2 {
                for l in 0..K {
                    o[i][l] += h * b[i][l];
                }
            }
            o
        };
        State {
            q: f(&self.q, &d.q),
            dq: f(&self.dq, &d.dq),
            p1: f(&self.p1, &d.p1),
            p2: f(&self.p2, &d.p2),
        }
    }
}

/// Stage 1's free air and cylinder angles φ = q + θ0 with their sin, cos,
/// the later stages' anchor (as the plant's own RK4 step keeps them).
struct Anchor<const K: usize> {
    pg: [[[f64; K]; 2]; 2],
    inv: [[[f64; K]; 2]; 2],
    x: [[[f64; K]; 2]; 2],
    phi: [[f64; K]; 2],
    sc: [[(f64, f64); K]; 2],
}

impl<const K: usize> Batch<K> {
    fn new(plants: &[Arm]) -> Self {
        let lane = |f: &dyn Fn(&Arm) -> f64| -> [f64; K] { std::array::from_fn(|l| f(&plants[l])) };
        let c = |p: &Arm| *p.arm.config();
        let k00 = lane(&|p| {
            let c = c(p);
            let (l, lc, m) = (c.link_length_m, c.com_distance_m, c.mass_kg);
            m[0] * lc[0] * lc[0] + m[1] * l[0] * l[0] + c.payload_kg * l[0] * l[0]
        });
        let k01 = lane(&|p| {
            let c = c(p);
            let (l, lc, m) = (c.link_length_m, c.com_distance_m, c.mass_kg);
            m[1] * l[0] * lc[1] + c.payload_kg * l[0] * l[1]
        });
        let k11 = lane(&|p| {
            let c = c(p);
            let (l, lc, m) = (c.link_length_m, c.com_distance_m, c.mass_kg);
            m[1] * lc[1] * lc[1] + c.payload_kg * l[1] * l[1]
        });
        let gc0 = lane(&|p| {
            let c = c(p);
            let (l, lc, m) = (c.link_length_m, c.com_distance_m, c.mass_kg);
            c.gravity_mps2 * (m[0] * lc[0] + m[1] * l[0] + c.payload_kg * l[0])
        });
        let gc1 = lane(&|p| {
            let c = c(p);
            let (l, lc, m) = (c.link_length_m, c.com_distance_m, c.mass_kg);
            c.gravity_mps2 * (m[1] * lc[1] + c.payload_kg * l[1])
        });
        Batch {
            plant: plants[0],
            k: [[k00, k01], [k01, k11]],
            gc: [gc0, gc1],
            inertia: [
                lane(&|p| c(p).inertia_kgm2[0]),
                lane(&|p| c(p).inertia_kgm2[1]),
            ],
            beta_l: lane(&|p| p.hydraulics.supply.bulk_modulus_pa),
            valve_gain: [
                lane(&|p| p.hydraulics.joints[0].valve_gain),
                lane(&|p| p.hydraulics.joints[1].valve_gain),
            ],
        }
    }

    /// ẋ of the K plants; `air`: None = anchor (stage 1), Some = near it.
    #[allow(clippy::needless_range_loop, reason = "lane loops, for LLVM")]
    fn derivative(
        &self,
        tau1: &Vector2<f64>,
        tau2: &Vector2<f64>,
        x: &State<K>,
        u: &[[f64; K]; 2],
        anchor: &mut Anchor<K>,
        series: Option<&AirSeries>,
    ) -> State<K> {
        let p = &self.plant;
        let hy = &p.hydraulics;
        let fr = &p.arm.config().friction;
        let mut ja = [[0.0; K]; 2];
        let mut xa = [[0.0; K]; 2];
        for i in 0..2 {
            match hy.joints[i].actuator {
                Actuator::Cylinder(cy) => {
                    let d12 = cy.d1_m * cy.d2_m;
                    let dd = cy.d1_m * cy.d1_m + cy.d2_m * cy.d2_m;
                    let mut sc = [(0.0, 0.0); K];
                    for l in 0..K {
                        let phi = x.q[i][l] + cy.theta0_rad;
                        let d = phi - anchor.phi[i][l];
                        sc[l] = if series.is_none() || d.is_nan() || d.abs() > 1.0 / 32.0 {
                            sin_cos(phi)
                        } else {
                            // The plant's angle addition about stage 1.
                            let (sa, ca) = anchor.sc[i][l];
                            let (sd, cd) = small_sin_cos(d);
                            (sa * cd + ca * sd, ca * cd - sa * sd)
                        };
                        if series.is_none() {
                            (anchor.phi[i][l], anchor.sc[i][l]) = (phi, sc[l]);
                        }
                    }
                    for l in 0..K {
                        let len = (dd - 2.0 * d12 * sc[l].1).sqrt();
                        ja[i][l] = d12 * sc[l].0 / len;
                        xa[i][l] = len - cy.d0_m;
                    }
                }
                Actuator::Rotary => {
                    ja[i] = [1.0; K];
                    xa[i] = x.q[i];
                }
            }
        }
        // Trigonometry of the absolute angles θ1 = q1, θ2 = q1 + q2.
        let (mut s, mut c) = ([[0.0; K]; 2], [[0.0; K]; 2]);
        for l in 0..K {
            (s[0][l], c[0][l]) = sin_cos(x.q[0][l]);
            (s[1][l], c[1][l]) = sin_cos(x.q[0][l] + x.q[1][l]);
        }
        // Friction (2), β3 = β1 sharing a tanh as the plant does.
        let mut tf = [[0.0; K]; 2];
        for i in 0..2 {
            let same = fr.beta3[i] == fr.beta1[i];
            for l in 0..K {
                let v = x.dq[i][l];
                let t1 = tanh(fr.beta1[i] * v);
                let t2 = tanh(fr.beta2[i] * v);
                let t3 = if same { t1 } else { tanh(fr.beta3[i] * v) };
                tf[i][l] = fr.alpha1[i] * (t1 - t2) + fr.alpha2[i] * t3 + fr.alpha3[i] * v;
            }
        }
        let mut out = State {
            q: x.dq,
            dq: [[0.0; K]; 2],
            p1: [[0.0; K]; 2],
            p2: [[0.0; K]; 2],
        };
        let (ps, pr) = (hy.supply.supply_pressure_pa, hy.supply.return_pressure_pa);
        let fl = &p.physics.fluid;
        let (floor, pg_min) = (fl.floor_pa(), 1e-3 * (fl.atmospheric_pa - fl.vapour_pa));
        let n = fl.polytropic_index;
        for l in 0..K {
            // The arm: D, M = Sᵀ D S, bias, Cholesky solve.
            let (k00, k01, k11) = (self.k[0][0][l], self.k[0][1][l], self.k[1][1][l]);
            let cd00 = c[0][l] * c[0][l] + s[0][l] * s[0][l];
            let cd11 = c[1][l] * c[1][l] + s[1][l] * s[1][l];
            let cd01 = c[0][l] * c[1][l] + s[0][l] * s[1][l];
            let sd01 = s[0][l] * c[1][l] - c[0][l] * s[1][l];
            let d00 = k00 * cd00 + self.inertia[0][l];
            let d01 = k01 * cd01;
            let d11 = k11 * cd11 + self.inertia[1][l];
            let m00 = d00 + d01 + (d01 + d11);
            let m10 = d01 + d11;
            let m11 = d11;
            let (w0, w1) = (x.dq[0][l], x.dq[0][l] + x.dq[1][l]);
            let b0 = k01 * sd01 * w1 * w1 + self.gc[0][l] * c[0][l];
            let b1 = -k01 * sd01 * w0 * w0 + self.gc[1][l] * c[1][l];
            let mut torque = [0.0; 2];
            for i in 0..2 {
                let j = &hy.joints[i];
                let st = &p.physics.joints[i].stop;
                let (xi, dxa) = (xa[i][l], ja[i][l] * x.dq[i][l]);
                let lo = (st.stiffness * (st.lower - xi) - st.damping * dxa).max(0.0);
                let hi = -(st.stiffness * (xi - st.upper) + st.damping * dxa).max(0.0);
                let f = if xi < st.lower {
                    lo
                } else if xi > st.upper {
                    hi
                } else {
                    0.0
                };
                let force = j.area_1 * x.p1[i][l] - j.area_2 * x.p2[i][l];
                torque[i] = ja[i][l] * force - tau1[i] + ja[i][l] * f;
            }
            let r0 = torque[0] - (b0 + b1 + tf[0][l]);
            let r1 = torque[1] - (b1 + tf[1][l]);
            let l00 = m00.sqrt();
            let l10 = m10 / l00;
            let l11 = (m11 - l10 * l10).sqrt();
            let y0 = r0 / l00;
            let y1 = (r1 - l10 * y0) / l11;
            let z1 = y1 / l11;
            out.dq[1][l] = z1;
            out.dq[0][l] = (y0 - l10 * z1) / l00;
        }
        // Pressures: valve flows, free air, relief, (P2).
        for i in 0..2 {
            let j = &hy.joints[i];
            let rl = &p.physics.joints[i].relief;
            let mut beta = [[0.0; K]; 2];
            for (ch, pc) in [&x.p1[i], &x.p2[i]].into_iter().enumerate() {
                let mut pg = [0.0; K];
                for l in 0..K {
                    pg[l] = (pc[l] - floor).max(pg_min);
                }
                let mut xf = [0.0; K];
                match series {
                    None => {
                        for l in 0..K {
                            xf[l] = fl.air_fraction(pg[l]);
                            anchor.pg[ch][i][l] = pg[l];
                            anchor.inv[ch][i][l] = 1.0 / pg[l];
                            anchor.x[ch][i][l] = xf[l];
                        }
                    }
                    Some(sr) => {
                        for l in 0..K {
                            xf[l] = sr
                                .fraction_near(
                                    anchor.x[ch][i][l],
                                    anchor.pg[ch][i][l],
                                    anchor.inv[ch][i][l],
                                    pg[l],
                                )
                                .unwrap_or_else(|| fl.air_fraction(pg[l]));
                        }
                    }
                }
                for l in 0..K {
                    let npg = n * pg[l];
                    let bl = self.beta_l[l];
                    beta[ch][l] = bl * (1.0 + xf[l]) * npg / (npg + xf[l] * bl);
                }
            }
            let (v01, v02) = (j.dead_volume_1_m3, j.dead_volume_2_m3);
            for l in 0..K {
                let (p1, p2, uu) = (x.p1[i][l], x.p2[i][l], u[i][l]);
                let ku = self.valve_gain[i][l] * uu;
                let pos = uu >= 0.0;
                let a1 = if pos { ps - p1 } else { p1 - pr };
                let a2 = if pos { p2 - pr } else { ps - p2 };
                let q1 = ku * a1.abs().sqrt().copysign(a1);
                let q2 = ku * a2.abs().sqrt().copysign(a2);
                let v1 = v01 + j.area_1 * xa[i][l];
                let v2 = v02 - j.area_2 * xa[i][l];
                let dxa = ja[i][l] * x.dq[i][l];
                let leak = j.leakage * (p1 - p2);
                let d = tau2[i] / (j.area_1 + j.area_2) / self.beta_l[l];
                let r1 = if p1 > rl.setting_pa {
                    rl.gain * (p1 - rl.setting_pa)
                } else {
                    0.0
                };
                let r2 = if p2 > rl.setting_pa {
                    rl.gain * (p2 - rl.setting_pa)
                } else {
                    0.0
                };
                out.p1[i][l] = beta[0][l] * ((q1 - j.area_1 * dxa - leak - r1) / v1 + d);
                out.p2[i][l] = beta[1][l] * ((-q2 + j.area_2 * dxa + leak - r2) / v2 - d);
            }
        }
        out
    }

    /// One RK4 step of all K plants.
    fn rk4_step(&self, t: f64, x: &State<K>, u: &[[f64; K]; 2], h: f64) -> State<K> {
        let d = &self.plant.disturbance;
        let tau1 = d.tau1.at_rk4_times(t, h);
        let tau2 = d.tau2.at_rk4_times(t, h);
        let series = AirSeries::new(self.plant.physics.fluid.polytropic_index);
        let mut a = Anchor {
            pg: [[[0.0; K]; 2]; 2],
            inv: [[[0.0; K]; 2]; 2],
            x: [[[0.0; K]; 2]; 2],
            phi: [[0.0; K]; 2],
            sc: [[(0.0, 1.0); K]; 2],
        };
        let k1 = self.derivative(&tau1[0], &tau2[0], x, u, &mut a, None);
        let x2 = x.add_scaled(h / 2.0, &k1);
        let k2 = self.derivative(&tau1[1], &tau2[1], &x2, u, &mut a, Some(&series));
        let x3 = x.add_scaled(h / 2.0, &k2);
        let k3 = self.derivative(&tau1[1], &tau2[1], &x3, u, &mut a, Some(&series));
        let x4 = x.add_scaled(h, &k3);
        let k4 = self.derivative(&tau1[2], &tau2[2], &x4, u, &mut a, Some(&series));
        x.add_scaled(h / 6.0, &k1)
            .add_scaled(h / 3.0, &k2)
            .add_scaled(h / 3.0, &k3)
            .add_scaled(h / 6.0, &k4)
    }
}

fn pack<const K: usize>(xs: &[ArmState<2>]) -> State<K> {
    let f = |g: &dyn Fn(&ArmState<2>) -> Vector2<f64>| -> [[f64; K]; 2] {
        [
            std::array::from_fn(|l| g(&xs[l])[0]),
            std::array::from_fn(|l| g(&xs[l])[1]),
        ]
    };
    State {
        q: f(&|x| x.q),
        dq: f(&|x| x.dq),
        p1: f(&|x| x.p1),
        p2: f(&|x| x.p2),
    }
}

/// A PD law on q toward q0, ±10 V, the same for both paths.
fn pd(q0: &Vector2<f64>, q: [f64; 2], dq: [f64; 2]) -> [f64; 2] {
    std::array::from_fn(|i| (200.0 * (q0[i] - q[i]) - 20.0 * dq[i]).clamp(-10.0, 10.0))
}

/// Four whole runs (20 s, 1 ms samples, 10 sub-steps) by both paths: the
/// largest |q_soa − q_scalar| over every sample (rad).
fn whole_runs<const K: usize>(plants: &[Arm], x0: &ArmState<2>, batch: &Batch<K>) -> f64 {
    let q0 = x0.q + Vector2::new(0.3, -0.2);
    let mut xs: Vec<ArmState<2>> = plants
        .iter()
        .map(|p| ArmState {
            p1: p.static_pressures(&x0.q, &x0.p2, 0.0),
            ..*x0
        })
        .collect();
    let mut xb = pack(&xs);
    let (ts, h) = (1e-3, 1e-4);
    let mut worst = 0.0_f64;
    for k in 0..20_000 {
        let t0 = f64::from(k) * ts;
        let us: Vec<Vector2<f64>> = xs
            .iter()
            .map(|x| Vector2::from(pd(&q0, [x.q[0], x.q[1]], [x.dq[0], x.dq[1]])))
            .collect();
        let v: [[f64; 2]; K] =
            std::array::from_fn(|l| pd(&q0, [xb.q[0][l], xb.q[1][l]], [xb.dq[0][l], xb.dq[1][l]]));
        let ub: [[f64; K]; 2] = [
            std::array::from_fn(|l| v[l][0]),
            std::array::from_fn(|l| v[l][1]),
        ];
        for j in 0..10 {
            let t = t0 + f64::from(j) * h;
            for (l, x) in xs.iter_mut().enumerate() {
                *x = plants[l].rk4_step(t, x, &us[l], h);
            }
            xb = batch.rk4_step(t, &xb, &ub, h);
        }
        for (l, x) in xs.iter().enumerate() {
            for i in 0..2 {
                worst = worst.max((x.q[i] - xb.q[i][l]).abs());
            }
        }
    }
    assert!(xs.iter().all(|x| x.is_finite_state()), "a run diverged");
    worst
}

trait Finite {
    fn is_finite_state(&self) -> bool;
}
impl Finite for ArmState<2> {
    fn is_finite_state(&self) -> bool {
        self.to_flat().iter().all(|v| v.is_finite())
    }
}

fn benches(c: &mut Criterion) {
    let (plants, x0) = plants();
    let b4 = Batch::<4>::new(&plants);
    let b2: Vec<Batch<2>> = plants.chunks(2).map(Batch::new).collect();
    let b1: Vec<Batch<1>> = plants.chunks(1).map(Batch::new).collect();
    println!(
        "plant_batch: 4 whole runs, max |q_soa - q_scalar|: 4 lanes {:e} rad, 2 lanes {:e} rad, 1 lane {:e} rad",
        whole_runs(&plants, &x0, &b4),
        whole_runs(&plants[..2], &x0, &b2[0]).max(whole_runs(&plants[2..], &x0, &b2[1])),
        (0..RUNS)
            .map(|l| whole_runs(&plants[l..=l], &x0, &b1[l]))
            .fold(0.0, f64::max)
    );
    // Seeded states around each plant's static balance.
    let states: Vec<(Vec<ArmState<2>>, Vec<Vector2<f64>>)> = (0..64)
        .map(|m| {
            let f = f64::from(m);
            let xs: Vec<ArmState<2>> = (0..RUNS)
                .map(|l| {
                    let g = f + 0.25 * l as f64;
                    let mut x = x0;
                    x.q += Vector2::new(0.1 * (0.37 * g).sin(), 0.1 * (0.71 * g).cos());
                    x.dq = Vector2::new(0.5 * (1.3 * g).sin(), 0.5 * (0.9 * g).cos());
                    x.p1 = plants[l].static_pressures(&x.q, &x.p2, 0.0)
                        + Vector2::new(1e5 * (0.53 * g).cos(), 1e5 * (0.29 * g).sin());
                    x
                })
                .collect();
            let us = (0..RUNS)
                .map(|l| {
                    let g = f + 0.25 * l as f64;
                    Vector2::new(0.5 * (0.77 * g).sin(), 0.5 * (0.41 * g).cos())
                })
                .collect();
            (xs, us)
        })
        .collect();
    fn inputs<const K: usize>(us: &[Vector2<f64>]) -> [[f64; K]; 2] {
        [
            std::array::from_fn(|l| us[l][0]),
            std::array::from_fn(|l| us[l][1]),
        ]
    }
    let p4: Vec<(State<4>, [[f64; 4]; 2])> = states
        .iter()
        .map(|(xs, us)| (pack(xs), inputs(us)))
        .collect();
    let p2: Vec<Vec<(State<2>, [[f64; 2]; 2])>> = states
        .iter()
        .map(|(xs, us)| {
            (0..2)
                .map(|h| (pack(&xs[2 * h..]), inputs(&us[2 * h..])))
                .collect()
        })
        .collect();
    let p1: Vec<Vec<(State<1>, [[f64; 1]; 2])>> = states
        .iter()
        .map(|(xs, us)| {
            (0..RUNS)
                .map(|l| (pack(&xs[l..]), inputs(&us[l..])))
                .collect()
        })
        .collect();
    let mut g = c.benchmark_group("plant_batch");
    let mut k = 0usize;
    g.bench_function("scalar_x4", |b| {
        b.iter(|| {
            let (xs, us) = &states[k & 63];
            k += 1;
            let mut acc = 0.0;
            for l in 0..RUNS {
                acc += plants[l]
                    .rk4_step(black_box(1.0), black_box(&xs[l]), black_box(&us[l]), 1e-4)
                    .q[0];
            }
            black_box(acc)
        })
    });
    g.bench_function("soa1_x4", |b| {
        b.iter(|| {
            let v = &p1[k & 63];
            k += 1;
            let mut acc = 0.0;
            for l in 0..RUNS {
                let (x, u) = &v[l];
                acc += b1[l]
                    .rk4_step(black_box(1.0), black_box(x), black_box(u), 1e-4)
                    .q[0][0];
            }
            black_box(acc)
        })
    });
    g.bench_function("soa2_x2", |b| {
        b.iter(|| {
            let v = &p2[k & 63];
            k += 1;
            let mut acc = 0.0;
            for h in 0..2 {
                let (x, u) = &v[h];
                acc += b2[h]
                    .rk4_step(black_box(1.0), black_box(x), black_box(u), 1e-4)
                    .q[0][0];
            }
            black_box(acc)
        })
    });
    g.bench_function("soa4", |b| {
        b.iter(|| {
            let (x, u) = &p4[k & 63];
            k += 1;
            black_box(
                b4.rk4_step(black_box(1.0), black_box(x), black_box(u), 1e-4)
                    .q[0][0],
            )
        })
    });
    g.finish();
}

criterion_group!(plant_batch, benches);
criterion_main!(plant_batch);
