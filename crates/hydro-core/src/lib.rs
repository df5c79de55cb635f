#![doc = include_str!("../README.md")]
#![no_std]
#![forbid(unsafe_code)]
#![cfg_attr(
    not(test),
    deny(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::indexing_slicing,
        clippy::float_cmp
    )
)]

// The tests use std; with the `std` feature it is linked for nalgebra's std
// math (Cargo.toml). No non-test code here names it.
#[cfg(any(test, feature = "std"))]
extern crate std;

pub use nalgebra as na;

pub mod acceleration;
pub mod arm;
pub mod backstepping;
pub mod control;
pub mod dynamics;
pub mod error;
pub mod f32math;
pub mod f64math;
pub mod hydraulics;
pub mod paper;
pub mod ppc;
pub mod proof;
pub mod rbf;
pub mod real;
pub mod rise;
pub mod signals;
pub mod supervisor;

#[cfg(test)]
mod tests;

pub use acceleration::AccelerationEstimator;
pub use arm::planar::{PlanarArm, PlanarArmConfig};
pub use backstepping::{
    AntiWindup, BacksteppingController, Compensator, ControllerConfig, ControllerState,
    ErrorTransform, Gains, Variant,
};
pub use control::{clip_command, Controller, PdController, PdTelemetry, Telemetry};
pub use dynamics::{ArmDynamics, Friction, TrigAnchor};
pub use error::{ConfigError, JointRule};
pub use hydraulics::{Actuator, Cylinder, HydraulicJoint, Hydraulics, Supply};
pub use ppc::{EdgePolicy, PpfConfig, PrescribedPerformance};
pub use rbf::{RbfConfig, RbfLayout, RbfNetwork};
pub use real::Real;
pub use rise::Rise;
pub use signals::{Command, Diagnostics, Flags, JointFlags, Measurement, Reference, StepFlags};
pub use supervisor::{LatchReason, SafeMode, SupervisorConfig};

/// Items the doctests share (the paper's configuration); not part of the API.
#[doc(hidden)]
pub mod doc_example {
    pub use crate::na::Vector2;
    /// The paper's PPF-RISE-NN configuration in f64.
    pub fn paper_config() -> crate::ControllerConfig<f64, 2, { crate::paper::NODES }> {
        crate::paper::controller_config()
    }
    /// The paper's nominal arm in f64.
    pub fn paper_nominal_arm() -> crate::PlanarArm<f64, 2> {
        crate::paper::nominal_arm()
    }
}
