//! The paper's Section V configuration on the reconstructed light arm
//! (set L of the scenario document), as code: for examples, doctests and
//! firmware, which have no file system.
//!
//! The simulator reads the same numbers from `scenarios/paper_2dof.toml`
//! (the source of truth for runs); a test in hydro-sim checks that the two
//! agree. Provenance of each number: `scenarios/paper_2dof.toml`.

use crate::acceleration::AccelerationEstimator;
use crate::arm::planar::{PlanarArm, PlanarArmConfig};
use crate::backstepping::{AntiWindup, Compensator, ControllerConfig, ErrorTransform, Gains};
use crate::dynamics::Friction;
use crate::hydraulics::{Actuator, Cylinder, HydraulicJoint, Hydraulics, Supply};
use crate::ppc::PpfConfig;
use crate::rbf::{RbfConfig, RbfLayout};
use crate::real::{c, Real};
use crate::supervisor::SupervisorConfig;
use nalgebra::{Vector2, Vector3};

/// Node capacity per joint used by the paper's configuration (H1 = 27).
pub const NODES: usize = 27;

/// The true arm of set L (the nominal model is [`nominal_arm`]).
pub fn arm_config<T: Real>() -> PlanarArmConfig<T, 2> {
    let v = |a: f64, b: f64| Vector2::<T>::new(c(a), c(b));
    PlanarArmConfig {
        link_length_m: v(0.70, 0.55),
        com_distance_m: v(0.35, 0.275),
        mass_kg: v(8.0, 4.0),
        inertia_kgm2: v(0.32666666666666666, 0.10083333333333334),
        payload_kg: c(2.5),
        gravity_mps2: c(9.81),
        friction: Friction {
            alpha1: v(5.0, 2.5),
            alpha2: v(10.0, 5.0),
            alpha3: v(20.0, 8.0),
            beta1: v(100.0, 100.0),
            beta2: v(10.0, 10.0),
            beta3: v(100.0, 100.0),
        },
    }
}

/// The nominal model of Section V: 60 % of the true masses, inertias,
/// payload and friction levels.
pub fn nominal_arm<T: Real>() -> PlanarArm<T, 2> {
    PlanarArm::new_unchecked(arm_config::<T>().scaled(c(0.6)))
}

/// Hydraulics of set L: a 28/16 mm cylinder on joint 1, a rotary actuator
/// on joint 2, βe = 700 MPa, P_s = 10 MPa, P_r = 0.
pub fn hydraulics<T: Real>() -> Hydraulics<T, 2> {
    Hydraulics {
        supply: Supply {
            bulk_modulus_pa: c(7e8),
            supply_pressure_pa: c(10e6),
            return_pressure_pa: c(0.0),
        },
        joints: [
            HydraulicJoint {
                actuator: Actuator::Cylinder(Cylinder {
                    d1_m: c(0.15),
                    d2_m: c(0.50),
                    d0_m: c(0.35),
                    theta0_rad: c(0.0),
                }),
                area_1: c(6.157521601035995e-4),
                area_2: c(4.1469023027385283e-4),
                dead_volume_1_m3: c(3.0e-5),
                dead_volume_2_m3: c(1.2123185066024762e-4),
                leakage: c(1e-13),
                valve_gain: c(5.0e-9),
            },
            HydraulicJoint {
                actuator: Actuator::Rotary,
                area_1: c(3.5e-5),
                area_2: c(3.5e-5),
                dead_volume_1_m3: c(7.0e-5),
                dead_volume_2_m3: c(7.0e-5),
                leakage: c(2e-13),
                valve_gain: c(4.0e-9),
            },
        ],
    }
}

/// The network of SPEC.md 2.3 for the trajectory (71): 27 and 19 nodes,
/// Γ = 30 I / 25 I, bounds ±300 / ±200, Ẇ_M = 2e6.
pub fn rbf<T: Real>() -> RbfConfig<T, 2, NODES> {
    let v3 = |a: f64, b: f64, d: f64| Vector3::<T>::new(c(a), c(b), c(d));
    let v = |a: f64, b: f64| Vector2::<T>::new(c(a), c(b));
    // 27 nodes fit in NODES = 27: `cube` cannot fail (no zero-node fallback).
    RbfConfig {
        layout: [
            RbfLayout::cube(v3(1.0, 0.0, 0.0), v3(0.4, 0.48, 0.576), false),
            RbfLayout::cube(v3(0.2, 0.0, 0.0), v3(0.2, 0.4, 0.8), true),
        ],
        gamma: v(30.0, 25.0),
        w_min: v(-300.0, -200.0),
        w_max: v(300.0, 200.0),
        w_dot_max: v(2e6, 2e6),
    }
}

/// The full PPF-RISE-NN configuration of Section V (switch it with
/// [`ControllerConfig::with_variant`]), with the defaults of what the paper
/// leaves open: the acceleration estimator of α̇2 (the observer, ℓ = 300
/// rad/s, SPEC.md 2.6), the relaxed barrier at the envelope's edge, the
/// back-calculation anti-windup and the supervisor (no joint range: the
/// firmware does not know the arm's).
///
/// ```
/// use hydro_core::{paper, Variant};
/// let ctrl = paper::controller_config::<f32>().with_variant(Variant::Rise).build(paper::nominal_arm())?;
/// assert!(ctrl.network().is_none());
/// # Ok::<(), hydro_core::ConfigError>(())
/// ```
pub fn controller_config<T: Real>() -> ControllerConfig<T, 2, NODES> {
    let ppf = PpfConfig::paper();
    let valve_limit_v = Vector2::new(c(10.0), c(10.0));
    ControllerConfig {
        gains: Gains::paper(),
        transform: ErrorTransform::Ppf,
        compensator: Compensator::Rbf,
        ppf,
        rbf: rbf(),
        hydraulics: hydraulics(),
        valve_limit_v,
        acceleration: AccelerationEstimator::default(),
        anti_windup: AntiWindup::default(),
        supervisor: SupervisorConfig::default(),
    }
}
