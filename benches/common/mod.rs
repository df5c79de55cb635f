//! Shared setup of the benches: the paper's 2-DOF configuration and a
//! synthetic N-joint planar arm (stated parameters) for N = 3 and 6.
#![allow(dead_code)]

use hydro::core::na::{SVector, Vector3};
use hydro::core::{
    paper, Actuator, Compensator, ControllerConfig, ErrorTransform, Friction, Gains,
    HydraulicJoint, Hydraulics, Measurement, PlanarArm, PlanarArmConfig, PpfConfig, RbfConfig,
    RbfLayout, Real, Reference, Supply,
};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

pub const H: usize = paper::NODES;

fn c<T: Real>(x: f64) -> T {
    hydro::core::real::c(x)
}

/// A synthetic planar arm of N links: 0.5 m links of 4 kg (centre of gravity
/// at mid-link, m L²/12 inertia), 1 kg tip payload, friction as the paper's
/// joint 2, every joint on a rotary actuator of 3.5e-5 m³/rad; the paper's
/// gains (joint-1 values on every joint), PPF and a 19-node network per
/// joint (27 on joint 1). For N = 2 this is NOT the paper's arm: use
/// [`paper_setup`] for that.
pub fn synthetic<T: Real, const N: usize>() -> (ControllerConfig<T, N, H>, PlanarArm<T, N>) {
    let v = |x: f64| SVector::<T, N>::repeat(c(x));
    let joint = HydraulicJoint {
        actuator: Actuator::Rotary,
        area_1: c(3.5e-5),
        area_2: c(3.5e-5),
        dead_volume_1_m3: c(7e-5),
        dead_volume_2_m3: c(7e-5),
        leakage: c(2e-13),
        valve_gain: c(4e-9),
    };
    let layout = |i: usize| {
        RbfLayout::grid(
            Vector3::new(c(0.5), c(0.0), c(0.0)),
            Vector3::new(c(0.3), c(0.4), c(0.6)),
            i > 0,
        )
        .expect("fits")
    };
    let cfg = ControllerConfig {
        gains: Gains {
            k1: v(5.0),
            k2: v(10.0),
            k3: v(20.0),
            ks: v(1.0),
            kr1: v(100.0),
            kr2: v(8.0),
            beta1: v(0.05),
            beta2: v(0.1),
        },
        transform: ErrorTransform::Ppf,
        compensator: Compensator::Rbf,
        ppf: PpfConfig::paper(),
        rbf: RbfConfig {
            layout: core::array::from_fn(layout),
            gamma: v(30.0),
            w_min: v(-300.0),
            w_max: v(300.0),
            w_dot_max: v(2e6),
        },
        hydraulics: Hydraulics {
            supply: Supply {
                bulk_modulus_pa: c(7e8),
                supply_pressure_pa: c(1e7),
                return_pressure_pa: c(0.0),
            },
            joints: [joint; N],
        },
        valve_limit_v: v(10.0),
        acceleration: hydro::core::AccelerationEstimator::default(),
        anti_windup: hydro::core::AntiWindup::default(),
        supervisor: hydro::core::SupervisorConfig::default(),
    };
    let arm = PlanarArmConfig {
        link_length_m: v(0.5),
        com_distance_m: v(0.25),
        mass_kg: v(4.0),
        inertia_kgm2: v(4.0 * 0.25 / 12.0),
        payload_kg: c(1.0),
        gravity_mps2: c(9.81),
        friction: Friction {
            alpha1: v(2.5),
            alpha2: v(5.0),
            alpha3: v(8.0),
            beta1: v(100.0),
            beta2: v(10.0),
            beta3: v(100.0),
        },
    }
    .scaled(c(0.6))
    .build()
    .expect("valid arm");
    (cfg, arm)
}

/// The paper's configuration and nominal arm.
pub fn paper_setup<T: Real>() -> (ControllerConfig<T, 2, H>, PlanarArm<T, 2>) {
    (paper::controller_config(), paper::nominal_arm())
}

/// Seeded random inputs inside the envelope (mid-run, t ≈ 5 s).
pub fn inputs<T: Real, const N: usize>(
    rng: &mut StdRng,
) -> (Measurement<T, N>, Reference<T, N>, T) {
    let mut f = |lo: f64, hi: f64| -> T { c(rng.random_range(lo..hi)) };
    let qd: SVector<T, N> = SVector::from_fn(|_, _| f(0.3, 0.7));
    let r = Reference {
        q: qd,
        dq: SVector::from_fn(|_, _| f(-0.4, 0.4)),
        ddq: SVector::from_fn(|_, _| f(-0.5, 0.5)),
        dddq: SVector::from_fn(|_, _| f(-1.0, 1.0)),
    };
    let m = Measurement {
        q: qd + SVector::from_fn(|_, _| f(-0.005, 0.005)),
        dq: r.dq + SVector::from_fn(|_, _| f(-0.01, 0.01)),
        p1: SVector::from_fn(|_, _| f(3e6, 7e6)),
        p2: SVector::from_fn(|_, _| f(3e6, 7e6)),
    };
    (m, r, f(4.9, 5.1))
}

pub fn rng() -> StdRng {
    StdRng::seed_from_u64(0)
}
