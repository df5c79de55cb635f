//! hydro-sim: the hydraulic manipulator plant of Deng et al. (IEEE TSMC
//! 2022), integrators, the sampled-data closed loop, metrics, the paper's
//! scenarios and the comparison of its three controllers.
//!
//! - [`hydraulic_arm`]: the true plant (rigid arm + actuators + valves +
//!   pressure dynamics + disturbances), SPEC.md section 1;
//! - [`torque_arm`], [`computed_torque`]: the rigid arm on ideal joint
//!   torques and its computed-torque law;
//! - [`laws`]: the control laws a scenario runs by name (the CLI's and
//!   Python's one registry);
//! - [`plant`]: the plant interfaces the integrators and the loop run;
//! - [`integrate`]: Euler, RK4, adaptive Dormand–Prince 5(4);
//! - [`run`]: the generic closed loop, its stepping simulator and its
//!   sampling semantics;
//! - [`scenario`]: TOML scenarios and their validation;
//! - [`metrics`], [`record`]: what a run measures and records;
//! - [`study`]: the paper's three-controller comparison;
//! - [`gains`]: the Theorem's conditions checked for a scenario's gains;
//! - [`robustness`]: long runs, fault injection and the Monte-Carlo study;
//! - [`faults`]: the fault table (standard faults at many fault times);
//! - [`adversarial`]: plants and sensors under which the envelope is lost for good;
//! - [`batch`]: independent runs on one rayon thread pool;
//! - [`limits`]: the resource limits every run is checked against before it starts.
#![forbid(unsafe_code)]

pub use hydro_core;

pub mod adversarial;
pub mod batch;
pub mod computed_torque;
pub mod faults;
pub mod gains;
pub mod hydraulic_arm;
pub mod integrate;
pub mod laws;
pub mod limits;
pub mod metrics;
pub mod physics;
pub mod plant;
pub mod plot;
pub mod record;
pub mod reference;
pub mod robustness;
pub mod run;
pub mod scenario;
pub mod stepping;
pub mod study;
pub mod torque_arm;
