//! Scenarios as TOML files: every number of a closed-loop experiment (plant,
//! nominal model, gains, PPF, network, trajectory, disturbances, initial
//! state, sampling), parsed and validated with errors that name the file,
//! the field and the rule.
//!
//! The shipped scenarios live in this crate's `scenarios/` folder (the
//! repository's top-level `scenarios/` is a symbolic link to it, so the
//! published crate is self-contained) and are embedded in the crate
//! ([`Scenario::paper`], [`Scenario::heavy`], [`Scenario::excavator`]) so
//! that they work from any directory.
//!
//! **One schema.** A file deserialises straight into [`Config<N>`], whose
//! tables are hydro-core's configuration types themselves ([`PlanarArmConfig`],
//! [`Hydraulics`], [`Gains`], [`PpfConfig`], [`SupervisorConfig`],
//! [`AccelerationEstimator`], [`AntiWindup`]) and the simulator's
//! ([`Sinusoid`], [`Disturbance`], [`SimConfig`]): a TOML key is the
//! type's field, per-joint values are arrays of n entries, an enum is its
//! variant's kebab-case name (`edge = "clamp"`) or a table of it
//! (`edge = { relaxed = { margin = 0.2 } }`). The number of joints n is the
//! length of `arm.link_length_m`; [`Scenario`] holds the `Config<N>` of that
//! n. What the core types do not hold is the scenario's own: the nominal
//! model's factor ([`Nominal`]), the network's grids ([`Rbf`]), the initial
//! state ([`Initial`]) and the physical limits ([`PhysicsSpec`]). Keys of
//! the first format are refused with where they went.
//!
//! The simulator is compiled for n ∈ [`SUPPORTED_JOINTS`] (1, 2, 3, 6);
//! [`with_joints!`](crate::with_joints) is the one dispatch from the run-time
//! n to the const `N` of [`Scenario::build`], used by every study, the CLI
//! and the Python bindings, and the one place that refuses another n
//! ([`ScenarioError::unsupported_joints`]).
//!
//! Errors name the TOML path: a per-joint value by its element
//! (`gains.kr2[1]`), a key of a per-joint table by the table's index
//! (`hydraulics.joints[1].area_1`: the core's `hydraulics.joints[].area_1`
//! with the joint of [`ConfigError::InJoint`]).

use crate::hydraulic_arm::{ArmState, Disturbance, HydraulicArm};
use crate::physics::{
    default_relief_gain, EndStop, Fluid, JointLimits, Physics, PlantModel, Relief,
};
use crate::reference::Sinusoid;
use crate::run::{HydraulicLoop, Loop, Method, SimConfig};
use hydro_core::na::{SVector, Vector3};
use hydro_core::PlanarArm;
use hydro_core::{
    AccelerationEstimator, Actuator, AntiWindup, Compensator, ConfigError, ControllerConfig,
    EdgePolicy, ErrorTransform, Gains, Hydraulics, PlanarArmConfig, PpfConfig, RbfConfig,
    RbfLayout, SafeMode, SupervisorConfig,
};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::Path;

/// Node capacity per joint of the simulator's networks (the paper's H1 = 27).
pub const NODES: usize = 27;

/// The shipped scenarios: (name, the TOML text of its file under
/// `crates/hydro-sim/scenarios/`), the names `hydro --scenario NAME`,
/// Python's `Scenario.shipped(name)` and `scripts/compare_outputs.sh`
/// take. A new shipped scenario is its file plus one line here.
pub const SHIPPED: &[(&str, &str)] = &[
    // Set L, the paper's gains verbatim.
    ("paper", include_str!("../scenarios/paper_2dof.toml")),
    // Set H, gains scaled at torque level.
    ("heavy", include_str!("../scenarios/heavy_2dof.toml")),
    // 3 DOF: boom, arm, bucket on cylinders.
    (
        "excavator",
        include_str!("../scenarios/excavator_3dof.toml"),
    ),
];

/// The shipped paper scenario's text ([`SHIPPED`]'s `paper`).
pub const PAPER_TOML: &str = SHIPPED[0].1;
/// The shipped heavy-arm scenario's text ([`SHIPPED`]'s `heavy`).
pub const HEAVY_TOML: &str = SHIPPED[1].1;
/// The shipped 3-DOF excavator scenario's text ([`SHIPPED`]'s `excavator`).
pub const EXCAVATOR_TOML: &str = SHIPPED[2].1;

/// A scenario that failed to load or validate.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioError {
    /// The file, when the scenario came from one.
    pub file: Option<String>,
    /// The offending field as a TOML path (`gains.k1`, `hydraulics.joints[0].area_1`).
    pub field: String,
    /// The rule that was broken.
    pub reason: String,
}

impl ScenarioError {
    fn new(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self {
            file: None,
            field: field.into(),
            reason: reason.into(),
        }
    }

    /// The error of a joint count `n` outside [`SUPPORTED_JOINTS`] (the
    /// field is `arm.link_length_m`, whose length is the count).
    pub fn unsupported_joints(n: usize) -> Self {
        Self::new(
            "arm.link_length_m",
            format!("{n} joints: supported joint counts are 1, 2, 3 and 6"),
        )
    }

    /// The error of an argument given with a scenario (a run's `q0`, a
    /// `duration_s` overriding `sim.duration_s`): `field` names it.
    pub fn argument(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::new(field, reason)
    }

    /// The same error attributed to `file`.
    pub fn in_file(mut self, file: impl Into<String>) -> Self {
        self.file = Some(file.into());
        self
    }

    /// A core rule's error at its TOML path: the core names a field by its
    /// path in the scenario's tables, `[]` for the element of a per-joint
    /// table (filled with the joint); a per-joint value of an array is named
    /// by its element (`gains.k2[0]`), as the schema's checks name it.
    fn from_config(e: ConfigError) -> Self {
        let field = match e {
            // Rules of the scenario's own tables.
            ConfigError::InitialErrorOutsideEnvelope { joint } => format!("initial.q_rad[{joint}]"),
            ConfigError::ChamberVolumeNotPositive { joint }
            | ConfigError::JacobianVanishes { joint } => format!("hydraulics.joints[{joint}]"),
            _ => match e.joint() {
                Some(j) if e.field().contains("[]") => {
                    e.field().replacen("[]", &format!("[{j}]"), 1)
                }
                Some(j) => format!("{}[{j}]", e.field()),
                None => e.field().to_string(),
            },
        };
        // The rule alone ("lower bound must be below upper bound") does not
        // say what the other bound is.
        if matches!(e, ConfigError::InvertedRange("ppf.mu_inf")) {
            return Self::new(field, "must be below `ppf.mu0` (μ∞ < μ0)");
        }
        Self::new(field, e.rule())
    }
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(file) = &self.file {
            write!(f, "{file}: ")?;
        }
        write!(f, "field `{}`: {}", self.field, self.reason)
    }
}

impl std::error::Error for ScenarioError {}

/// The full TOML path of a schema error from the path serde was at: the
/// key itself for an unknown or ill-typed one (`gains.foo`), the table's
/// path and the key for a missing one (`gains.k2`); an element of a
/// per-joint array is reported as the array (`gains.k1`, as validation
/// names it), a table of an array of tables by its index
/// (`hydraulics.joints[1].valve_gain`).
fn schema_field(path: &serde_path_to_error::Path, message: &str) -> String {
    use serde_path_to_error::Segment;
    let mut field = String::new();
    let mut trailing_index = 0;
    // Where the last segment, if it is a variant, begins.
    let mut variant_at = None;
    for seg in path.iter() {
        variant_at = None;
        match seg {
            // A variant with fields is a table named by the variant
            // (`acceleration.observer.bandwidth_rad_s`).
            Segment::Map { key: name } | Segment::Enum { variant: name } => {
                if matches!(seg, Segment::Enum { .. }) {
                    variant_at = Some(field.len());
                }
                if !field.is_empty() {
                    field.push('.');
                }
                field.push_str(name);
                trailing_index = field.len();
            }
            Segment::Seq { index } => field.push_str(&format!("[{index}]")),
            Segment::Unknown => {}
        }
    }
    // A variant with values given by its name alone (`edge = "relaxed"`):
    // the key that holds it.
    if let (Some(at), true) = (
        variant_at,
        message.starts_with("invalid type: unit variant"),
    ) {
        field.truncate(at);
        trailing_index = at;
    }
    if let Some(missing) = message
        .strip_prefix("missing field `")
        .and_then(|m| m.split('`').next())
    {
        if !field.is_empty() {
            field.push('.');
        }
        field.push_str(missing);
    } else {
        field.truncate(trailing_index);
    }
    if field.is_empty() {
        "(toml)".to_string()
    } else {
        field
    }
}

/// `[nominal]`: the controller's model of the arm.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Nominal {
    /// Masses, inertias, payload and friction levels of the nominal model
    /// are this fraction of the true ones (Section V: 0.6). Must lie in
    /// [0.1, 10] ([`crate::limits::NOMINAL_FACTOR_RANGE`]).
    pub factor: f64,
}

/// `[rbf]`: the network's update law (34)–(36) and its node grids. The
/// gains and bounds are [`RbfConfig`]'s fields; the layout is given as one
/// grid per joint (SPEC.md 2.3), from which [`RbfLayout::grid`] builds the
/// nodes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rbf<const N: usize> {
    /// Γ_i (Γ_i = gamma_i I).
    pub gamma: SVector<f64, N>,
    /// W_min per joint.
    pub w_min: SVector<f64, N>,
    /// W_max per joint.
    pub w_max: SVector<f64, N>,
    /// Ẇ_M per joint.
    pub w_dot_max: SVector<f64, N>,
    /// `[[rbf.grid]]`: the node grid of each joint, one table per joint.
    pub grid: Vec<RbfGrid>,
}

/// `[[rbf.grid]]`: a 3×3×3 grid over `centre ± half_span` in
/// (q_d, q̇_d, q̈_d), without its 8 corners if `drop_corners`, every width
/// the mean half-span ([`RbfLayout::grid`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RbfGrid {
    /// Centre of the box (rad, rad/s, rad/s²).
    pub centre: [f64; 3],
    /// Half-spans of the box.
    pub half_span: [f64; 3],
    /// 19 instead of 27 nodes.
    pub drop_corners: bool,
}

/// `[initial]`: the state at t = 0. The chamber-1 pressures are computed
/// from the static balance at `q_rad` (gravity and τ1(0)).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Initial<const N: usize> {
    /// q(0) (rad).
    pub q_rad: SVector<f64, N>,
    /// q̇(0) (rad/s).
    pub dq_rad_s: SVector<f64, N>,
    /// P2(0) (Pa).
    pub p2_pa: SVector<f64, N>,
}

/// The default observer bandwidth (rad/s), every joint
/// ([`hydro_core::acceleration::DEFAULT_BANDWIDTH_RAD_S`]).
pub const DEFAULT_OBSERVER_BANDWIDTH_RAD_S: f64 = hydro_core::acceleration::DEFAULT_BANDWIDTH_RAD_S;

/// The acceleration estimators by the names the command line and the
/// studies use (`--estimator NAME`): `nominal`, `desired`,
/// `nominal-network`, `observer` (ℓ = [`DEFAULT_OBSERVER_BANDWIDTH_RAD_S`]
/// on every joint) and `oracle`, the simulator's name for
/// [`AccelerationEstimator::Measured`] (the runner hands the controller the
/// plant's true q̈: a diagnostic, not realizable). A scenario file names
/// them by the core type's own (kebab-case) names: `"measured"` for the
/// oracle.
pub fn estimator<const N: usize>(name: &str) -> Option<AccelerationEstimator<f64, N>> {
    Some(match name {
        "nominal" => AccelerationEstimator::Nominal,
        "desired" => AccelerationEstimator::Desired,
        "nominal-network" => AccelerationEstimator::NominalNetwork,
        "observer" => AccelerationEstimator::Observer {
            bandwidth_rad_s: SVector::repeat(DEFAULT_OBSERVER_BANDWIDTH_RAD_S),
        },
        "oracle" => AccelerationEstimator::Measured,
        _ => return None,
    })
}

/// The names [`estimator`] takes, in the order of the documentation.
pub const ESTIMATORS: [&str; 5] = [
    "nominal",
    "desired",
    "nominal-network",
    "observer",
    "oracle",
];

/// The name of `a` in [`ESTIMATORS`] (`oracle` for `Measured`).
pub fn estimator_name<const N: usize>(a: &AccelerationEstimator<f64, N>) -> &'static str {
    match a {
        AccelerationEstimator::Measured => "oracle",
        other => other.name(),
    }
}

/// `[physics]`: the plant's physical limits ([`crate::physics`]), from
/// which [`Physics`] is computed (the defaults depend on the supply
/// pressure, the joint range, the actuators and the plant step). Every key
/// is optional; per-joint keys are arrays with one entry per joint, in the
/// actuator's coordinate (m for a cylinder, rad for a rotary actuator).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct PhysicsSpec<const N: usize> {
    /// `"physical"` (the default) or `"ideal"`.
    #[serde(default)]
    pub model: PlantModel,
    /// p_atm, the absolute pressure of gauge zero (Pa); default 101 325.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub atmospheric_pa: Option<f64>,
    /// p_v, the absolute vapour pressure (Pa); default [`DEFAULT_VAPOUR_PA`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vapour_pressure_pa: Option<f64>,
    /// α0, the free air per volume of liquid at p_atm; default [`DEFAULT_ENTRAINED_AIR`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub entrained_air: Option<f64>,
    /// n, the air's polytropic index in [1, 1.4]; default 1.4.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub polytropic_index: Option<f64>,
    /// p_cr, the relief setting of both chambers (Pa, gauge); default
    /// [`DEFAULT_RELIEF_FACTOR`] × P_s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub relief_pa: Option<SVector<f64, N>>,
    /// The relief's pressure override at the servo valve's rated flow, as a
    /// fraction of the setting (sets Gr); default 0.1.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub relief_override: Option<f64>,
    /// x_lo, the lower end stops; default: the joint range's lower end
    /// widened by [`DEFAULT_STOP_MARGIN`] of its travel (for a cylinder at
    /// most halfway to its toggle point).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stop_lower: Option<SVector<f64, N>>,
    /// x_hi, the upper end stops; default as `stop_lower`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stop_upper: Option<SVector<f64, N>>,
    /// k, the stops' stiffness (N/m, N·m/rad); default 1e9 N/m, 1e7 N·m/rad.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stop_stiffness: Option<SVector<f64, N>>,
    /// c, the stops' damping (N·s/m, N·m·s/rad); default 3e5 N·s/m, 3e3 N·m·s/rad.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stop_damping: Option<SVector<f64, N>>,
}

/// Default absolute vapour pressure (Pa).
pub const DEFAULT_VAPOUR_PA: f64 = 1e3;
/// Default entrained air at atmospheric pressure (0.1 %; see `docs/physical-plant.md`).
pub const DEFAULT_ENTRAINED_AIR: f64 = 0.001;
/// Default relief setting as a multiple of the supply pressure.
pub const DEFAULT_RELIEF_FACTOR: f64 = 1.2;
/// The smallest entrained air accepted (see `physics.entrained_air`): with
/// less, the floor is so sharp that an RK4 step of 0.1 ms overshoots it by
/// more than 1 kPa when a valve drains a chamber at full opening (1.5 kPa
/// at 1e-4, 0.35 kPa at 3e-4 on the heavy arm).
pub const MIN_ENTRAINED_AIR: f64 = 3e-4;
/// The largest |s|·h accepted for the end stops' contact (s the faster root
/// of m s² + c s + k, m the arm's inertia at the actuator with the other
/// joints free) and for the relief valve's pressure loop β_l G_r/V (RK4 is
/// stable to 2.8 on both axes; the margin covers a Monte-Carlo that lowers
/// the masses by 40 %).
pub const MAX_STOP_OMEGA_H: f64 = 1.5;
/// Default end-stop position beyond the joint range, as a fraction of the
/// actuator's travel over that range.
pub const DEFAULT_STOP_MARGIN: f64 = 0.1;

/// A scenario for `N` joints: the TOML file's schema. Each table is a core
/// (or simulator) configuration type deserialised as it is, its keys the
/// type's fields: `[arm]` is [`PlanarArmConfig`], `[hydraulics]`
/// [`Hydraulics`], `[gains]` [`Gains`], `[ppf]` [`PpfConfig`],
/// `[supervisor]` [`SupervisorConfig`], `acceleration` an
/// [`AccelerationEstimator`], `anti_windup` an [`AntiWindup`],
/// `[trajectory]` and `[disturbance]` [`Sinusoid`]s, `[sim]` [`SimConfig`];
/// the controller's [`ControllerConfig`] is assembled from them. Only what
/// the core types do not hold is the scenario's own: the nominal model's
/// factor, the network's grids, the initial state and the physical limits.
///
/// The joint range is the supervisor's `q_min_rad`/`q_max_rad` (required:
/// the chamber volumes, the trajectory, q(0) and the end stops are checked
/// against it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config<const N: usize> {
    /// Short name (used in outputs): 1 to 256 characters, no control
    /// characters (NUL, escapes, newlines) and no bidirectional formatting
    /// characters (U+202A–U+202E, U+2066–U+2069, U+200E/F, U+061C), which
    /// would be printed raw ([`crate::limits::check_name`]).
    pub name: String,
    /// One-paragraph description.
    #[serde(default)]
    pub description: String,
    /// The valves' command limit per joint (V).
    pub valve_limit_v: SVector<f64, N>,
    /// The joint-acceleration estimate inside α̇2 (SPEC.md 2.6); default the
    /// observer at [`DEFAULT_OBSERVER_BANDWIDTH_RAD_S`].
    #[serde(default)]
    pub acceleration: AccelerationEstimator<f64, N>,
    /// What a saturated valve does to the RISE integrals; default the
    /// back-calculation with T_aw = 0.05 s.
    #[serde(default)]
    pub anti_windup: AntiWindup<f64>,
    /// The true arm.
    pub arm: PlanarArmConfig<f64, N>,
    /// The nominal model.
    pub nominal: Nominal,
    /// Supply and actuators (the plant's and the controller's).
    pub hydraulics: Hydraulics<f64, N>,
    /// Gains of (33) and (45).
    pub gains: Gains<f64, N>,
    /// Prescribed performance (16)–(17) and the envelope's edge.
    pub ppf: PpfConfig<f64, N>,
    /// The network.
    pub rbf: Rbf<N>,
    /// The joint range and the supervisor (every other key optional,
    /// hydro-core's defaults).
    pub supervisor: SupervisorConfig<f64, N>,
    /// The desired trajectory x1d (71) (rad).
    pub trajectory: Sinusoid<N>,
    /// τ1 (72) and τ2 (73).
    pub disturbance: Disturbance<N>,
    /// The state at t = 0.
    pub initial: Initial<N>,
    /// Sampling.
    pub sim: SimConfig,
    /// The plant's physical limits (optional table).
    #[serde(default)]
    pub physics: PhysicsSpec<N>,
}

/// A scenario for any supported joint count ([`SUPPORTED_JOINTS`]): a
/// [`Config`] for the count its file gives (the length of
/// `arm.link_length_m`). Read its tables with [`config`](Self::config) for
/// a known count, or [`get`](Self::get)/[`set`](Self::set) by TOML path for
/// any.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario(Joints);

#[derive(Debug, Clone, PartialEq)]
enum Joints {
    One(Box<Config<1>>),
    Two(Box<Config<2>>),
    Three(Box<Config<3>>),
    Six(Box<Config<6>>),
}

/// `$body` with `$c` bound to the scenario's config (`&Config<N>` or
/// `&mut Config<N>`), for every joint count.
macro_rules! each {
    ($joints:expr, $c:ident => $body:expr) => {
        match $joints {
            Joints::One($c) => $body,
            Joints::Two($c) => $body,
            Joints::Three($c) => $body,
            Joints::Six($c) => $body,
        }
    };
}

impl<const N: usize> TryFrom<Config<N>> for Scenario {
    type Error = ScenarioError;

    /// The scenario of `config`.
    ///
    /// # Errors
    /// [`ScenarioError::unsupported_joints`] for `N` outside [`SUPPORTED_JOINTS`].
    fn try_from(config: Config<N>) -> Result<Self, ScenarioError> {
        let any: Box<dyn std::any::Any> = Box::new(config);
        let joints = match N {
            1 => any.downcast::<Config<1>>().map(Joints::One),
            2 => any.downcast::<Config<2>>().map(Joints::Two),
            3 => any.downcast::<Config<3>>().map(Joints::Three),
            6 => any.downcast::<Config<6>>().map(Joints::Six),
            n => return Err(ScenarioError::unsupported_joints(n)),
        };
        joints
            .map(Scenario)
            .map_err(|_| ScenarioError::unsupported_joints(N))
    }
}

impl Serialize for Scenario {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        each!(&self.0, c => c.serialize(s))
    }
}

impl<'de> Deserialize<'de> for Scenario {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let value = toml::Value::deserialize(d)?;
        Scenario::from_toml_value(value).map_err(serde::de::Error::custom)
    }
}

/// The joint counts the simulator is compiled for (the `N` of
/// [`Scenario::build`]); [`with_joints!`](crate::with_joints) dispatches on them.
pub const SUPPORTED_JOINTS: [usize; 4] = [1, 2, 3, 6];

/// Evaluates `$body` with the const `$N` set to the run-time joint count
/// `$n`, for each count of [`SUPPORTED_JOINTS`](crate::scenario::SUPPORTED_JOINTS)
/// (the one place where the simulator's const-generic code is instantiated
/// per joint count). Evaluates to `Result<T, ScenarioError>` where `T` is
/// `$body`'s type; an unsupported count is the error
/// [`ScenarioError::unsupported_joints`](crate::scenario::ScenarioError::unsupported_joints)
/// (field `arm.link_length_m`, the key the count is read from). `?` inside
/// `$body` returns from the enclosing function.
///
/// ```
/// use hydro_sim::scenario::Scenario;
/// let s = Scenario::excavator();
/// let n = hydro_sim::with_joints!(s.joints(), N => s.build::<N>().unwrap().x0.q.len());
/// assert_eq!(n, Ok(3));
/// let e = hydro_sim::with_joints!(4, N => N).unwrap_err();
/// assert_eq!(e.to_string(), "field `arm.link_length_m`: 4 joints: supported joint counts are 1, 2, 3 and 6");
/// ```
#[macro_export]
macro_rules! with_joints {
    ($n:expr, $N:ident => $body:expr) => {
        match $n {
            1 => {
                const $N: usize = 1;
                Ok($body)
            }
            2 => {
                const $N: usize = 2;
                Ok($body)
            }
            3 => {
                const $N: usize = 3;
                Ok($body)
            }
            6 => {
                const $N: usize = 6;
                Ok($body)
            }
            n => Err($crate::scenario::ScenarioError::unsupported_joints(n)),
        }
    };
}

/// A scenario converted to typed, validated parts for `N` joints.
#[derive(Debug, Clone, Copy)]
pub struct Setup<const N: usize> {
    /// The true plant.
    pub plant: HydraulicArm<PlanarArm<f64, N>, N>,
    /// The controller's nominal arm model.
    pub nominal: PlanarArm<f64, N>,
    /// The controller configuration (PPF-RISE-NN switches; change them with `with_variant`).
    pub controller: ControllerConfig<f64, N, NODES>,
    /// Desired trajectory.
    pub trajectory: Sinusoid<N>,
    /// State at t = 0 (chamber-1 pressures from the static balance).
    pub x0: ArmState<N>,
    /// Sampling.
    pub sim: SimConfig,
}

impl<const N: usize> Setup<N> {
    /// The controller `variant` of this setup and the envelope the metrics
    /// measure every controller against (the scenario's PPF).
    pub fn controller_and_envelope(
        &self,
        variant: hydro_core::Variant,
    ) -> (
        hydro_core::BacksteppingController<f64, PlanarArm<f64, N>, N, NODES>,
        hydro_core::PrescribedPerformance<f64, N>,
    ) {
        // A setup exists only for a validated scenario, so neither can fail.
        let controller = self
            .controller
            .with_variant(variant)
            .build(self.nominal)
            .unwrap_or_else(|e| unreachable!("validated setup: {e}"));
        let envelope = self
            .controller
            .ppf
            .build()
            .unwrap_or_else(|e| unreachable!("validated setup: {e}"));
        (controller, envelope)
    }

    /// The same setup with SPEC.md 2.6's policies alone: the clamp at the
    /// envelope's edge, the integrals held while saturated, no supervisor
    /// (the first version's controller, the comparison for the edge-safety
    /// parts).
    pub fn clamp_alone(&self) -> Self {
        let mut s = *self;
        s.controller.ppf.edge = EdgePolicy::Clamp;
        s.controller.anti_windup = AntiWindup::Hold;
        s.controller.supervisor.enabled = false;
        s
    }

    /// The closed loop of this setup: its plant,
    /// nominal model, trajectory, x0 and sampling, integrated by `method`,
    /// with the metrics measured against `envelope` (from
    /// [`controller_and_envelope`](Self::controller_and_envelope)).
    pub fn closed_loop<'a>(
        &'a self,
        envelope: &'a hydro_core::PrescribedPerformance<f64, N>,
        method: Method,
    ) -> HydraulicLoop<'a, PlanarArm<f64, N>, PlanarArm<f64, N>, N> {
        Loop {
            plant: &self.plant,
            nominal: &self.nominal,
            trajectory: &self.trajectory,
            envelope,
            x0: self.x0,
            sim: self.sim,
            method,
            supply_acceleration: self.controller.acceleration == AccelerationEstimator::Measured,
        }
    }
}

/// Checks that every value of `v` is finite, naming the element (`field[i]`).
fn finite<const N: usize>(v: &SVector<f64, N>, field: &str) -> Result<(), ScenarioError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(ScenarioError::new(
            format!("{field}[{i}]"),
            "must be finite",
        )),
        None => Ok(()),
    }
}

fn finite_sine<const N: usize>(s: &Sinusoid<N>, field: &str) -> Result<(), ScenarioError> {
    finite(&s.amplitude, &format!("{field}.amplitude"))?;
    finite(&s.omega_rad_s, &format!("{field}.omega_rad_s"))?;
    finite(&s.phase_rad, &format!("{field}.phase_rad"))?;
    finite(&s.offset, &format!("{field}.offset"))
}

fn positive(x: f64, field: &str) -> Result<(), ScenarioError> {
    if !x.is_finite() {
        Err(ScenarioError::new(field, "must be finite"))
    } else if x <= 0.0 {
        Err(ScenarioError::new(field, "must be positive"))
    } else {
        Ok(())
    }
}

/// Keys of the first scenario format (before the tables were the core
/// types) and where their values went: a file that still has one is told.
const RETIRED: &[(&str, &str)] = &[
    ("arm.q_min_rad", "the joint range is `supervisor.q_min_rad`"),
    ("arm.q_max_rad", "the joint range is `supervisor.q_max_rad`"),
    ("hydraulics.bulk_modulus_pa", "now `hydraulics.supply.bulk_modulus_pa`"),
    ("hydraulics.supply_pressure_pa", "now `hydraulics.supply.supply_pressure_pa`"),
    ("hydraulics.return_pressure_pa", "now `hydraulics.supply.return_pressure_pa`"),
    ("hydraulics.joint", "now `[[hydraulics.joints]]`: `actuator = \"rotary\"` or `actuator = { cylinder = { d1_m, d2_m, d0_m, theta0_rad } }`, `area_1`, `area_2` (m², or the displacement in m³/rad of a rotary actuator), `leakage`"),
    ("valve", "now the top-level key `valve_limit_v`"),
    ("safety", "now `anti_windup` (\"hold\" or { back-calculation = { time_s } }) and `[supervisor]`"),
    ("rbf.joint", "now `[[rbf.grid]]`"),
    ("ppf.relax_margin", "now `ppf.edge = { relaxed = { margin = ... } }`"),
    ("ppf.restart", "the restart policy was replaced by `ppf.edge` (\"clamp\" or { relaxed = { margin } }, the default)"),
    ("ppf.restart_lambda", "the restart policy was replaced by `ppf.edge`"),
    ("ppf.restart_kappa", "the restart policy was replaced by `ppf.edge`"),
    ("trajectory.amplitude_rad", "now `trajectory.amplitude`"),
    ("trajectory.offset_rad", "now `trajectory.offset`"),
    ("acceleration.estimator", "now `acceleration = \"name\"`, or `[acceleration.observer]` with `bandwidth_rad_s`"),
];

/// Refuses a document with keys of the first format, naming all of them at
/// once (the field is the first).
fn retired(doc: &toml::Value) -> Result<(), ScenarioError> {
    let found: Vec<_> = RETIRED
        .iter()
        .filter(|(path, _)| lookup(doc, path).is_some())
        .collect();
    let Some(((first, hint), rest)) = found.split_first() else {
        return Ok(());
    };
    let mut reason = format!("a key of the first scenario format: {hint}");
    for (path, hint) in rest {
        reason.push_str(&format!("; also `{path}`: {hint}"));
    }
    reason.push_str(" (docs/scenarios.md)");
    Err(ScenarioError::new(*first, reason))
}

/// The keys of a dotted TOML path with their indices
/// (`hydraulics.joints[1].area_1`: `("hydraulics", None)`,
/// `("joints", Some(1))`, `("area_1", None)`).
fn path_parts(path: &str) -> impl Iterator<Item = (&str, Option<usize>)> {
    path.split('.').map(|part| match part.split_once('[') {
        Some((k, rest)) => (k, rest.trim_end_matches(']').parse::<usize>().ok()),
        None => (part, None),
    })
}

/// The value at a dotted TOML path (`gains.k1`, `hydraulics.joints[1].area_1`).
fn lookup<'a>(v: &'a toml::Value, path: &str) -> Option<&'a toml::Value> {
    let mut v = v;
    for (key, index) in path_parts(path) {
        v = v.as_table()?.get(key)?;
        if let Some(i) = index {
            v = v.as_array()?.get(i)?;
        }
    }
    Some(v)
}

/// [`lookup`], mutable.
fn lookup_mut<'a>(v: &'a mut toml::Value, path: &str) -> Option<&'a mut toml::Value> {
    let mut v = v;
    for (key, index) in path_parts(path) {
        v = v.as_table_mut()?.get_mut(key)?;
        if let Some(i) = index {
            v = v.as_array_mut()?.get_mut(i)?;
        }
    }
    Some(v)
}

/// The joint count of a scenario document: the length of
/// `arm.link_length_m`; 2 when it is missing or not an array, so that the
/// schema reports it.
fn joint_count(doc: &toml::Value) -> usize {
    lookup(doc, "arm.link_length_m")
        .and_then(toml::Value::as_array)
        .map_or(2, Vec::len)
}

/// The reason of a schema error at `field`: serde's message, with an array
/// of the wrong length said with its real length (read from `doc`: serde
/// reports where it stopped) and, for a per-joint one, where n comes from;
/// a variant with values given by its name alone told to give its table.
fn schema_reason<const N: usize>(doc: &toml::Value, field: &str, message: &str) -> String {
    let message = message.trim();
    let value = lookup(doc, field);
    if let Some((got, _)) = message
        .strip_prefix("invalid length ")
        .and_then(|m| m.split_once(", expected"))
    {
        let got = value
            .and_then(toml::Value::as_array)
            .map_or_else(|| got.to_string(), |a| a.len().to_string());
        // Every array of the schema has one value per joint but a grid's
        // centre and half-span, (q_d, q̇_d, q̈_d).
        return if field.starts_with("rbf.grid[") {
            format!("expected 3 values (q_d, q̇_d, q̈_d), got {got}")
        } else {
            format!(
                "expected {N} values (one per joint: n = {N}, the length of `arm.link_length_m`), got {got}"
            )
        };
    }
    if message.starts_with("invalid type: unit variant, expected") {
        let name = value.and_then(toml::Value::as_str).unwrap_or("…");
        return format!(
            "`{name}` has values: give it as a table, `{{ {name} = {{ … }} }}` (docs/scenarios.md)"
        );
    }
    if field == "acceleration" && value.and_then(toml::Value::as_str) == Some("oracle") {
        return format!(
            "{message}: the oracle (the plant's true q̈) is `measured` in a scenario file"
        );
    }
    message.to_string()
}

impl Scenario {
    /// Parses TOML text (no validation beyond the schema: see [`validate`](Self::validate)).
    ///
    /// # Errors
    /// A [`ScenarioError`] naming the field that is missing, unknown or
    /// malformed by its full TOML path (`gains.foo`, not `foo`;
    /// `hydraulics.joints[1].valve_gain`), a key of the first format with
    /// where it went, or `(toml)` for a syntax error or a text longer than
    /// [`MAX_SCENARIO_FILE_BYTES`](crate::limits::MAX_SCENARIO_FILE_BYTES);
    /// the reason ends with the line.
    pub fn from_toml_str(text: &str) -> Result<Self, ScenarioError> {
        let limit = crate::limits::MAX_SCENARIO_FILE_BYTES;
        if text.len() as u64 > limit {
            // A 50 MB text (a 1e7-element array) took 6 s and 2.5 GB to parse.
            return Err(ScenarioError::new(
                "(toml)",
                format!(
                    "{} bytes, more than the limit of {limit} bytes for a scenario",
                    text.len()
                ),
            ));
        }
        let line = |e: &toml::de::Error| {
            e.span()
                .map(|s| {
                    let line = text[..s.start.min(text.len())].matches('\n').count() + 1;
                    format!(" (line {line})")
                })
                .unwrap_or_default()
        };
        let syntax = |e: toml::de::Error| {
            ScenarioError::new("(toml)", format!("{}{}", e.message().trim(), line(&e)))
        };
        let doc: toml::Value = toml::from_str(text).map_err(syntax)?;
        retired(&doc)?;
        crate::with_joints!(joint_count(&doc), N => {
            let de = toml::de::Deserializer::parse(text).map_err(syntax)?;
            let config: Config<N> = serde_path_to_error::deserialize(de).map_err(|e| {
                let field = schema_field(e.path(), e.inner().message());
                let reason = format!(
                    "{}{}",
                    schema_reason::<N>(&doc, &field, e.inner().message()),
                    line(e.inner())
                );
                ScenarioError::new(field, reason)
            })?;
            let scenario = Scenario::try_from(config)?;
            // The text's deserialiser stops reading a fixed-size array (the
            // joints' tables, a grid's centre) at its length and drops the
            // rest unseen; the document's refuses what is left.
            Self::from_toml_value(doc.clone())?;
            scenario
        })
    }

    /// Deserialises a scenario from a TOML value (no validation beyond the
    /// schema), e.g. a parsed file changed in place.
    ///
    /// # Errors
    /// As [`from_toml_str`](Self::from_toml_str), without the line.
    pub fn from_toml_value(value: toml::Value) -> Result<Self, ScenarioError> {
        retired(&value)?;
        let doc = value.clone();
        crate::with_joints!(joint_count(&doc), N => {
            let config: Config<N> = serde_path_to_error::deserialize(value).map_err(|e| {
                let field = schema_field(e.path(), e.inner().message());
                ScenarioError::new(field.clone(), schema_reason::<N>(&doc, &field, e.inner().message()))
            })?;
            Scenario::try_from(config)?
        })
    }

    /// Reads, parses and validates a scenario file.
    ///
    /// # Errors
    /// A [`ScenarioError`] naming the file, the field and the rule.
    pub fn from_file(path: &Path) -> Result<Self, ScenarioError> {
        use std::io::Read as _;
        let name = path.display().to_string();
        let io = |e: std::io::Error| ScenarioError::new("(file)", e.to_string()).in_file(&name);
        let limit = crate::limits::MAX_SCENARIO_FILE_BYTES;
        let mut bytes = Vec::new();
        std::fs::File::open(path)
            .map_err(io)?
            .take(limit + 1)
            .read_to_end(&mut bytes)
            .map_err(io)?;
        if bytes.len() as u64 > limit {
            return Err(ScenarioError::new(
                "(file)",
                format!("larger than the limit of {limit} bytes for a scenario file"),
            )
            .in_file(&name));
        }
        let text = String::from_utf8(bytes).map_err(|e| {
            ScenarioError::new("(file)", format!("not UTF-8 text: {e}")).in_file(&name)
        })?;
        let s = Self::from_toml_str(&text).map_err(|e| e.in_file(&name))?;
        s.validate().map_err(|e| e.in_file(&name))?;
        Ok(s)
    }

    /// The scenario as TOML text (without the shipped files' comments).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_else(|e| format!("# serialisation failed: {e}\n"))
    }

    /// The scenario as a TOML document (the value [`from_toml_value`](Self::from_toml_value) reads).
    pub fn to_value(&self) -> toml::Value {
        toml::Value::try_from(self).unwrap_or_else(|e| unreachable!("a scenario serialises: {e}"))
    }

    /// The value at a TOML path (`gains.k1`, `hydraulics.joints[1].area_1`),
    /// if the scenario has one there.
    ///
    /// ```
    /// let s = hydro_sim::scenario::Scenario::paper();
    /// assert_eq!(s.get("gains.k1"), Some(toml::Value::try_from([5.0, 5.0]).unwrap()));
    /// assert!(s.get("gains.k9").is_none());
    /// ```
    pub fn get(&self, path: &str) -> Option<toml::Value> {
        lookup(&self.to_value(), path).cloned()
    }

    /// Sets the value at a TOML path (the key must exist; an optional key of
    /// a table that exists is added), checked against the schema at once; the
    /// rules of [`validate`](Self::validate) are not.
    ///
    /// ```
    /// let mut s = hydro_sim::scenario::Scenario::paper();
    /// s.set("gains.k1", [6.0, 6.0]).unwrap();
    /// assert_eq!(s.config::<2>().unwrap().gains.k1[0], 6.0);
    /// assert_eq!(s.set("gains.k1", [6.0]).unwrap_err().field, "gains.k1");
    /// assert_eq!(s.set("gains.k9", 1.0).unwrap_err().field, "gains.k9");
    /// ```
    ///
    /// # Errors
    /// A [`ScenarioError`] at `path` if the value does not serialise, the
    /// path's table does not exist, or the scenario it makes does not
    /// deserialise (then `self` is unchanged).
    pub fn set(&mut self, path: &str, value: impl Serialize) -> Result<(), ScenarioError> {
        let value = toml::Value::try_from(value)
            .map_err(|e| ScenarioError::new(path, format!("not a TOML value: {e}")))?;
        let mut doc = self.to_value();
        let (parent, key) = match path.rsplit_once('.') {
            Some((p, k)) => (lookup_mut(&mut doc, p), k),
            None => (Some(&mut doc), path),
        };
        let table = parent
            .and_then(toml::Value::as_table_mut)
            .ok_or_else(|| ScenarioError::new(path, "no such table in the scenario"))?;
        match key.split_once('[') {
            Some((k, rest)) => {
                let i: usize = rest
                    .trim_end_matches(']')
                    .parse()
                    .map_err(|_| ScenarioError::new(path, "not an index"))?;
                let slot = table
                    .get_mut(k)
                    .and_then(toml::Value::as_array_mut)
                    .and_then(|a| a.get_mut(i))
                    .ok_or_else(|| ScenarioError::new(path, "no such element"))?;
                *slot = value;
            }
            None => {
                table.insert(key.to_string(), value);
            }
        }
        *self = Self::from_toml_value(doc)?;
        Ok(())
    }

    /// Removes the value at a TOML path (an optional key back to its
    /// default); as [`set`](Self::set).
    ///
    /// # Errors
    /// As [`set`](Self::set).
    pub fn remove(&mut self, path: &str) -> Result<(), ScenarioError> {
        let mut doc = self.to_value();
        let (parent, key) = match path.rsplit_once('.') {
            Some((p, k)) => (lookup_mut(&mut doc, p), k),
            None => (Some(&mut doc), path),
        };
        let table = parent
            .and_then(toml::Value::as_table_mut)
            .ok_or_else(|| ScenarioError::new(path, "no such table in the scenario"))?;
        if table.remove(key).is_none() {
            return Err(ScenarioError::new(path, "no such key"));
        }
        *self = Self::from_toml_value(doc)?;
        Ok(())
    }

    /// The shipped scenario `name` ([`SHIPPED`]), or `None`.
    ///
    /// ```
    /// use hydro_sim::scenario::{Scenario, SHIPPED};
    /// for (name, _) in SHIPPED {
    ///     assert_eq!(Scenario::shipped(name).unwrap().joints() > 0, true);
    /// }
    /// assert!(Scenario::shipped("nope").is_none());
    /// ```
    pub fn shipped(name: &str) -> Option<Self> {
        let (_, text) = SHIPPED.iter().find(|(n, _)| *n == name)?;
        Some(Self::from_toml_str(text).unwrap_or_else(|e| unreachable!("shipped scenario: {e}")))
    }

    /// The paper scenario (set L, default).
    pub fn paper() -> Self {
        Self::from_toml_str(PAPER_TOML).unwrap_or_else(|e| unreachable!("shipped scenario: {e}"))
    }

    /// The heavy-arm scenario (set H).
    pub fn heavy() -> Self {
        Self::from_toml_str(HEAVY_TOML).unwrap_or_else(|e| unreachable!("shipped scenario: {e}"))
    }

    /// The 3-DOF excavator scenario.
    pub fn excavator() -> Self {
        Self::from_toml_str(EXCAVATOR_TOML)
            .unwrap_or_else(|e| unreachable!("shipped scenario: {e}"))
    }

    /// The scenario's tables for `N` joints, if it has `N`.
    pub fn config<const N: usize>(&self) -> Option<&Config<N>> {
        each!(&self.0, c => (c.as_ref() as &dyn std::any::Any).downcast_ref::<Config<N>>())
    }

    /// The scenario's tables for `N` joints, mutable, if it has `N`.
    pub fn config_mut<const N: usize>(&mut self) -> Option<&mut Config<N>> {
        each!(&mut self.0, c => (c.as_mut() as &mut dyn std::any::Any).downcast_mut::<Config<N>>())
    }

    /// Number of joints n (length of `arm.link_length_m`).
    pub fn joints(&self) -> usize {
        each!(&self.0, c => c.arm.link_length_m.len())
    }

    /// The short name.
    pub fn name(&self) -> &str {
        each!(&self.0, c => &c.name)
    }

    /// The description.
    pub fn description(&self) -> &str {
        each!(&self.0, c => &c.description)
    }

    /// Sampling.
    pub fn sim(&self) -> &SimConfig {
        each!(&self.0, c => &c.sim)
    }

    /// Sampling, mutable.
    pub fn sim_mut(&mut self) -> &mut SimConfig {
        each!(&mut self.0, c => &mut c.sim)
    }

    /// The plant model (`[physics] model`).
    pub fn plant_model(&self) -> PlantModel {
        each!(&self.0, c => c.physics.model)
    }

    /// Selects the plant model.
    pub fn set_plant_model(&mut self, model: PlantModel) {
        each!(&mut self.0, c => c.physics.model = model)
    }

    /// The actuator of each joint.
    pub fn actuators(&self) -> Vec<Actuator<f64>> {
        each!(&self.0, c => c.hydraulics.joints.iter().map(|j| j.actuator).collect())
    }

    /// The acceleration estimator's name in [`ESTIMATORS`].
    pub fn estimator_name(&self) -> &'static str {
        each!(&self.0, c => estimator_name(&c.acceleration))
    }

    /// Selects the acceleration estimator `name` of [`ESTIMATORS`]
    /// (SPEC.md 2.6); the observer keeps the scenario's bandwidths if it
    /// has the observer already.
    ///
    /// # Errors
    /// At field `acceleration` for a name not in [`ESTIMATORS`].
    pub fn set_estimator(&mut self, name: &str) -> Result<(), ScenarioError> {
        each!(&mut self.0, c => {
            let keep = name == "observer"
                && matches!(c.acceleration, AccelerationEstimator::Observer { .. });
            if !keep {
                c.acceleration = estimator(name).ok_or_else(|| {
                    ScenarioError::new(
                        "acceleration",
                        format!("unknown estimator `{name}`: expected one of {}", ESTIMATORS.join(", ")),
                    )
                })?;
            }
        });
        Ok(())
    }

    /// Selects SPEC.md 2.6's policies alone: `ppf.edge = "clamp"`,
    /// `anti_windup = "hold"`, `supervisor.enabled = false` (see
    /// [`Setup::clamp_alone`]).
    pub fn set_clamp_alone(&mut self) {
        each!(&mut self.0, c => {
            c.ppf.edge = EdgePolicy::Clamp;
            c.anti_windup = AntiWindup::Hold;
            c.supervisor.enabled = false;
        })
    }

    /// Validates everything, for the scenario's own joint count.
    ///
    /// # Errors
    /// The first failing rule, naming the field.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        each!(&self.0, c => c.build().map(|_| ()))
    }

    /// Converts and validates for `N` joints (see [`Config::build`]).
    ///
    /// # Errors
    /// The first failing rule, naming the field; at `arm.link_length_m` if
    /// the scenario has another joint count.
    pub fn build<const N: usize>(&self) -> Result<Setup<N>, ScenarioError> {
        self.config::<N>()
            .ok_or_else(|| {
                ScenarioError::new(
                    "arm.link_length_m",
                    format!("the scenario has {} joints, not {N}", self.joints()),
                )
            })?
            .build()
    }
}

impl<const N: usize> Config<N> {
    /// Validates and builds the typed, validated parts of the run.
    ///
    /// Checks, in order: the name, the arm, the joint range, the nominal
    /// factor, the hydraulics (positive chamber volumes and a J_a of one
    /// sign over the joint range), the controller (gains, PPF, network,
    /// valve limit, estimator, anti-windup, supervisor), the trajectory
    /// inside the joint range, sampling (T_s ≤ duration, T_s against the
    /// law's rates), the physical limits, the initial state inside the
    /// joint range, the initial pressures inside [P_r, P_s] and Remark 1 on
    /// the initial state.
    ///
    /// # Errors
    /// The first failing rule, naming the field by its TOML path.
    pub fn build(&self) -> Result<Setup<N>, ScenarioError> {
        crate::limits::check_name(&self.name)?;
        let arm_cfg = self.arm;
        let arm = arm_cfg.build().map_err(ScenarioError::from_config)?;
        let (q_min, q_max) = (self.supervisor.q_min_rad, self.supervisor.q_max_rad);
        finite(&q_min, "supervisor.q_min_rad")?;
        finite(&q_max, "supervisor.q_max_rad")?;
        if let Some(i) = (0..N).find(|&i| q_min[i] >= q_max[i]) {
            return Err(ScenarioError::new(
                format!("supervisor.q_min_rad[{i}]"),
                "must be below supervisor.q_max_rad",
            ));
        }
        let factor = self.nominal.factor;
        positive(factor, "nominal.factor")?;
        let (lo, hi) = crate::limits::NOMINAL_FACTOR_RANGE;
        if !(lo..=hi).contains(&factor) {
            return Err(ScenarioError::new(
                "nominal.factor",
                format!("{factor} is outside [{lo}, {hi}]: a nominal model off by more than an order of magnitude leaves the robust terms a lumped uncertainty larger than the dynamics (docs/limits.md)"),
            ));
        }
        let nominal = arm_cfg
            .scaled(factor)
            .build()
            .map_err(ScenarioError::from_config)?;

        let hydraulics = self.hydraulics;
        hydraulics.validate().map_err(ScenarioError::from_config)?;
        for (i, j) in hydraulics.joints.iter().enumerate() {
            if j.actuator == Actuator::Rotary && j.area_1 != j.area_2 {
                return Err(ScenarioError::new(
                    format!("hydraulics.joints[{i}].area_2"),
                    "a rotary actuator's area_1 and area_2 are its displacement D (m³/rad): they must be equal",
                ));
            }
        }
        // Chamber volumes must stay positive over the joint range (sampled finely).
        for k in 0..=200 {
            let q = q_min + (q_max - q_min) * (k as f64 / 200.0);
            let (v1, v2) = hydraulics.chamber_volumes(&q);
            for i in 0..N {
                if !(v1[i] > 0.0 && v2[i] > 0.0) {
                    return Err(ScenarioError::new(
                        format!("hydraulics.joints[{i}]"),
                        format!(
                            "chamber volume not positive at q = {:.4} rad inside the joint range (V1 = {:.3e}, V2 = {:.3e} m³)",
                            q[i], v1[i], v2[i]
                        ),
                    ));
                }
            }
        }
        // J_a must keep one sign over the range (α2 of (33) divides by ρ Ja).
        hydraulics
            .validate_range(&q_min, &q_max)
            .map_err(ScenarioError::from_config)?;

        let p = &self.ppf;
        let r = &self.rbf;
        if r.grid.len() != N {
            return Err(ScenarioError::new(
                "rbf.grid",
                format!(
                    "expected {N} [[rbf.grid]] tables (one per joint), got {}",
                    r.grid.len()
                ),
            ));
        }
        let mut layout = [RbfLayout {
            count: 0,
            centres: hydro_core::na::SMatrix::zeros(),
            widths: SVector::zeros(),
        }; N];
        for (i, (l, g)) in layout.iter_mut().zip(&r.grid).enumerate() {
            *l = RbfLayout::grid(
                Vector3::from(g.centre),
                Vector3::from(g.half_span),
                g.drop_corners,
            )
            .map_err(|e| {
                let key = if e.field() == "rbf.centres" {
                    "centre"
                } else {
                    "half_span"
                };
                ScenarioError::new(format!("rbf.grid[{i}].{key}"), e.rule())
            })?;
        }
        let rbf = RbfConfig {
            layout,
            gamma: r.gamma,
            w_min: r.w_min,
            w_max: r.w_max,
            w_dot_max: r.w_dot_max,
        };
        let controller = ControllerConfig {
            gains: self.gains,
            transform: ErrorTransform::Ppf,
            compensator: Compensator::Rbf,
            ppf: *p,
            rbf,
            hydraulics,
            valve_limit_v: self.valve_limit_v,
            acceleration: self.acceleration,
            anti_windup: self.anti_windup,
            supervisor: self.supervisor,
        };
        controller.validate().map_err(ScenarioError::from_config)?;
        if let SafeMode::HoldPosition { limit_v, .. } = &self.supervisor.safe_mode {
            if let Some(i) = (0..N).find(|&i| limit_v[i] > self.valve_limit_v[i]) {
                return Err(ScenarioError::new(
                    format!("supervisor.safe_mode.hold-position.limit_v[{i}]"),
                    "must not exceed the valve limit (valve_limit_v)",
                ));
            }
        }

        let trajectory = self.trajectory;
        finite_sine(&trajectory, "trajectory")?;
        let (traj_lo, traj_hi) = trajectory.range();
        if let Some(i) = (0..N).find(|&i| traj_lo[i] < q_min[i] || traj_hi[i] > q_max[i]) {
            return Err(ScenarioError::new(
                format!("trajectory.offset[{i}]"),
                format!(
                    "the trajectory spans [{:.4}, {:.4}] rad, outside the joint range [{:.4}, {:.4}] rad of supervisor.q_min_rad/q_max_rad",
                    traj_lo[i], traj_hi[i], q_min[i], q_max[i]
                ),
            ));
        }
        let disturbance = self.disturbance;
        finite_sine(&disturbance.tau1, "disturbance.tau1")?;
        finite_sine(&disturbance.tau2, "disturbance.tau2")?;
        let s = &self.sim;
        positive(s.ts_s, "sim.ts_s")?;
        positive(s.duration_s, "sim.duration_s")?;
        if s.ts_s > s.duration_s {
            return Err(ScenarioError::new(
                "sim.ts_s",
                "must not exceed sim.duration_s",
            ));
        }
        crate::limits::check_run("sim", s.ts_s, s.substeps, s.duration_s, s.record_every, N)?;
        // T_s against the law's fastest rate (forward Euler; docs/limits.md).
        let g = &self.gains;
        let rates = [
            (&g.k1, "gains.k1"),
            (&g.k2, "gains.k2"),
            (&g.k3, "gains.k3"),
            (&g.kr2, "gains.kr2"),
        ];
        let (fastest, which) = rates
            .iter()
            .flat_map(|(v, name)| v.iter().map(move |&k| (k, *name)))
            .chain(std::iter::once((p.kappa, "ppf.kappa")))
            .fold(
                (0.0, "gains.k1"),
                |(m, n), (k, name)| if k > m { (k, name) } else { (m, n) },
            );
        if fastest * s.ts_s > crate::limits::MAX_RATE_TS {
            return Err(ScenarioError::new(
                "sim.ts_s",
                format!(
                    "T_s = {} s times the fastest rate of the law ({which} = {} 1/s) is {:.3}, above {}: forward Euler of that rate is unstable; lower T_s to at most {} s or the rate",
                    crate::limits::num(s.ts_s),
                    crate::limits::num(fastest),
                    fastest * s.ts_s,
                    crate::limits::MAX_RATE_TS,
                    crate::limits::num(crate::limits::MAX_RATE_TS / fastest)
                ),
            ));
        }
        let sim = *s;

        let init = &self.initial;
        finite(&init.q_rad, "initial.q_rad")?;
        finite(&init.dq_rad_s, "initial.dq_rad_s")?;
        finite(&init.p2_pa, "initial.p2_pa")?;
        // The arm's inertia at q(0) as a stop sees it (the other joints
        // free: 1/(M⁻¹)_ii) sets the end stops' contact frequency.
        let mass = hydro_core::ArmDynamics::mass_matrix(&arm, &init.q_rad);
        // A valid arm's M is positive definite; the diagonal is the fallback.
        let inertia = match mass.try_inverse() {
            Some(m_inv) => SVector::from_fn(|i, _| 1.0 / m_inv[(i, i)]),
            None => SVector::from_fn(|i, _| mass[(i, i)]),
        };
        let h = s.ts_s / f64::from(s.substeps);
        let physics = self.physics_for(
            &hydraulics,
            &self.valve_limit_v,
            (&q_min, &q_max),
            (&inertia, h),
        )?;
        let plant = HydraulicArm {
            arm,
            hydraulics,
            disturbance,
            physics,
        };
        let (q0, dq0, p2) = (init.q_rad, init.dq_rad_s, init.p2_pa);
        if let Some(i) = (0..N).find(|&i| !(q0[i] >= q_min[i] && q0[i] <= q_max[i])) {
            return Err(ScenarioError::new(
                format!("initial.q_rad[{i}]"),
                "must lie inside the joint range supervisor.q_min_rad..supervisor.q_max_rad",
            ));
        }
        let p1 = plant.static_pressures(&q0, &p2, 0.0);
        let (pr, ps) = (
            hydraulics.supply.return_pressure_pa,
            hydraulics.supply.supply_pressure_pa,
        );
        for i in 0..N {
            if !(p2[i] >= pr && p2[i] <= ps) {
                return Err(ScenarioError::new(
                    format!("initial.p2_pa[{i}]"),
                    "must lie in [P_r, P_s]",
                ));
            }
            if !(p1[i] >= pr && p1[i] <= ps) {
                return Err(ScenarioError::new(
                    format!("initial.p2_pa[{i}]"),
                    format!(
                        "the static balance needs P1 = {:.4e} Pa, outside [P_r, P_s]",
                        p1[i]
                    ),
                ));
            }
        }
        let x0 = ArmState {
            q: q0,
            dq: dq0,
            p1,
            p2,
        };
        let built = controller
            .build(nominal)
            .map_err(ScenarioError::from_config)?;
        built
            .check_remark1(&q0, &trajectory.value(0.0))
            .map_err(ScenarioError::from_config)?;
        Ok(Setup {
            plant,
            nominal,
            controller,
            trajectory,
            x0,
            sim,
        })
    }

    fn physics_for(
        &self,
        h: &Hydraulics<f64, N>,
        valve_limit: &SVector<f64, N>,
        range: (&SVector<f64, N>, &SVector<f64, N>),
        contact: (&SVector<f64, N>, f64),
    ) -> Result<Physics<N>, ScenarioError> {
        let (q_min, q_max) = range;
        let (inertia, step) = contact;
        let p = &self.physics;
        let fluid = Fluid {
            atmospheric_pa: p.atmospheric_pa.unwrap_or(101_325.0),
            vapour_pa: p.vapour_pressure_pa.unwrap_or(DEFAULT_VAPOUR_PA),
            entrained_air: p.entrained_air.unwrap_or(DEFAULT_ENTRAINED_AIR),
            polytropic_index: p.polytropic_index.unwrap_or(1.4),
        };
        positive(fluid.atmospheric_pa, "physics.atmospheric_pa")?;
        let ratio = fluid.atmospheric_pa / h.supply.supply_pressure_pa;
        if !(5e-4..=0.2).contains(&ratio) {
            return Err(ScenarioError::new(
                "physics.atmospheric_pa",
                format!("{:e} is {ratio:.2e} of the supply pressure, outside [5e-4, 0.2]: give it (and physics.vapour_pressure_pa) in the scenario's pressure unit (101 325 Pa)", fluid.atmospheric_pa),
            ));
        }
        positive(fluid.vapour_pa, "physics.vapour_pressure_pa")?;
        if fluid.vapour_pa > 0.1 * fluid.atmospheric_pa {
            return Err(ScenarioError::new(
                "physics.vapour_pressure_pa",
                "must be at most 0.1 × physics.atmospheric_pa (both absolute): hydraulic oils' vapour pressure is far below that, and a floor close to gauge zero is sharper than RK4 resolves",
            ));
        }
        positive(fluid.entrained_air, "physics.entrained_air")?;
        if fluid.entrained_air < MIN_ENTRAINED_AIR {
            return Err(ScenarioError::new(
                "physics.entrained_air",
                format!("below {MIN_ENTRAINED_AIR:e} the cavitation floor is sharper than a 0.1 ms RK4 step resolves (pressures overshoot past it); use model = \"ideal\" for the constant-βe plant"),
            ));
        }
        if fluid.entrained_air > 0.2 {
            return Err(ScenarioError::new(
                "physics.entrained_air",
                "above 0.2 the fluid is a foam, not a liquid with bubbles: (P1) does not hold",
            ));
        }
        let n = fluid.polytropic_index;
        if !(n.is_finite() && (1.0..=1.4).contains(&n)) {
            return Err(ScenarioError::new(
                "physics.polytropic_index",
                "must lie in [1, 1.4] (isothermal to adiabatic air)",
            ));
        }
        let (ps, pr) = (h.supply.supply_pressure_pa, h.supply.return_pressure_pa);
        let relief: SVector<f64, N> = match &p.relief_pa {
            Some(v) => {
                finite(v, "physics.relief_pa")?;
                *v
            }
            None => SVector::repeat(DEFAULT_RELIEF_FACTOR * ps),
        };
        if let Some(i) = (0..N).find(|&i| relief[i] <= ps) {
            return Err(ScenarioError::new(
                format!("physics.relief_pa[{i}]"),
                format!("must lie above the supply pressure {ps:e} Pa (a relief at or below it opens in normal operation)"),
            ));
        }
        let over = p.relief_override.unwrap_or(0.1);
        positive(over, "physics.relief_override")?;
        if over > 1.0 {
            return Err(ScenarioError::new(
                "physics.relief_override",
                "must be at most 1 (100 % of the setting)",
            ));
        }
        let per_joint = |v: &Option<SVector<f64, N>>,
                         key: &str,
                         cyl: f64,
                         rot: f64|
         -> Result<SVector<f64, N>, ScenarioError> {
            match v {
                Some(v) => finite(v, &format!("physics.{key}")).map(|()| *v),
                None => Ok(SVector::from_fn(|i, _| match h.joints[i].actuator {
                    Actuator::Cylinder(_) => cyl,
                    Actuator::Rotary => rot,
                })),
            }
        };
        let k = per_joint(&p.stop_stiffness, "stop_stiffness", 1e9, 1e7)?;
        let c = per_joint(&p.stop_damping, "stop_damping", 3e5, 3e3)?;
        let mut joints = [JointLimits {
            relief: Relief {
                setting_pa: 0.0,
                gain: 0.0,
            },
            stop: EndStop {
                lower: 0.0,
                upper: 0.0,
                stiffness: 0.0,
                damping: 0.0,
            },
            q_range: (0.0, 0.0),
        }; N];
        for (i, (l, j)) in joints.iter_mut().zip(&h.joints).enumerate() {
            positive(k[i], &format!("physics.stop_stiffness[{i}]"))?;
            if c[i] < 0.0 {
                return Err(ScenarioError::new(
                    format!("physics.stop_damping[{i}]"),
                    "must be non-negative",
                ));
            }
            // The actuator's travel over the joint range (x_a is monotone
            // there), and the geometric travel of a cylinder: ℓ runs from
            // |d2 − d1| (the toggle at q + θ0 = 0, J_a = 0) to d1 + d2.
            let (xa, xb) = (
                j.actuator.displacement(q_min[i]),
                j.actuator.displacement(q_max[i]),
            );
            let (x_lo, x_hi) = (xa.min(xb), xa.max(xb));
            let (g_lo, g_hi) = match j.actuator {
                Actuator::Cylinder(cyl) => (
                    (cyl.d2_m - cyl.d1_m).abs() - cyl.d0_m,
                    cyl.d1_m + cyl.d2_m - cyl.d0_m,
                ),
                Actuator::Rotary => (f64::NEG_INFINITY, f64::INFINITY),
            };
            let margin = DEFAULT_STOP_MARGIN * (x_hi - x_lo);
            let lower = match &p.stop_lower {
                Some(v) => {
                    finite(v, "physics.stop_lower")?;
                    v[i]
                }
                None => (x_lo - margin).max(0.5 * (x_lo + g_lo)),
            };
            let upper = match &p.stop_upper {
                Some(v) => {
                    finite(v, "physics.stop_upper")?;
                    v[i]
                }
                None => (x_hi + margin).min(0.5 * (x_hi + g_hi)),
            };
            if lower >= x_lo {
                return Err(ScenarioError::new(
                    format!("physics.stop_lower[{i}]"),
                    format!("{lower} must lie below the joint range's travel [{x_lo:.6}, {x_hi:.6}] (the stops bound the range, not the reverse)"),
                ));
            }
            if upper <= x_hi {
                return Err(ScenarioError::new(
                    format!("physics.stop_upper[{i}]"),
                    format!(
                        "{upper} must lie above the joint range's travel [{x_lo:.6}, {x_hi:.6}]"
                    ),
                ));
            }
            if lower <= g_lo || upper >= g_hi {
                let key = if lower <= g_lo {
                    "stop_lower"
                } else {
                    "stop_upper"
                };
                return Err(ScenarioError::new(
                    format!("physics.{key}[{i}]"),
                    format!("beyond the cylinder's toggle points: its travel is ({g_lo:.6}, {g_hi:.6}) m, where J_a = 0 at both ends (a stop there is never reached or cannot hold the joint)"),
                ));
            }
            let (v1, v2) = (
                j.dead_volume_1_m3 + j.area_1 * lower,
                j.dead_volume_2_m3 - j.area_2 * upper,
            );
            if v1 <= 0.0 {
                return Err(ScenarioError::new(
                    format!("physics.stop_lower[{i}]"),
                    format!("chamber 1 has no volume at the stop (V1 = {v1:.3e} m³)"),
                ));
            }
            if v2 <= 0.0 {
                return Err(ScenarioError::new(
                    format!("physics.stop_upper[{i}]"),
                    format!("chamber 2 has no volume at the stop (V2 = {v2:.3e} m³)"),
                ));
            }
            // J_a at its largest over the joint range.
            let ja = (0..=64)
                .map(|s| {
                    let q = q_min[i] + (q_max[i] - q_min[i]) * f64::from(s) / 64.0;
                    j.actuator.jacobian(q).abs()
                })
                .fold(0.0, f64::max);
            // Both roots of m s² + c s + k (m = M_eff/J_a²) must lie well
            // inside RK4's stability region at the plant step.
            let a = ja * ja / inertia[i];
            let (ka, ca) = (k[i] * a, c[i] * a);
            let disc = ca * ca - 4.0 * ka;
            let root = if disc < 0.0 {
                ka.sqrt()
            } else {
                0.5 * (ca + disc.sqrt())
            };
            let omega_h = root * step;
            // (The ideal plant only detects the limits: nothing to resolve.)
            let integrated = p.model == PlantModel::Physical;
            if integrated && omega_h > MAX_STOP_OMEGA_H {
                let key = if disc < 0.0 {
                    "stop_stiffness"
                } else {
                    "stop_damping"
                };
                return Err(ScenarioError::new(
                    format!("physics.{key}[{i}]"),
                    format!("the contact's fastest mode is {root:.3e} 1/s, ·h = {omega_h:.2} at the plant step h = {step:e} s (at most {MAX_STOP_OMEGA_H}): lower the stiffness or damping, or raise sim.substeps to at least {}", (f64::from(self.sim.substeps) * omega_h / MAX_STOP_OMEGA_H).ceil()),
                ));
            }
            // The relief's pressure loop β_l G_r / V at the smallest chamber
            // volume (at the stops) must be resolved too.
            let v_min =
                (j.dead_volume_1_m3 + j.area_1 * lower).min(j.dead_volume_2_m3 - j.area_2 * upper);
            let gain = default_relief_gain(j.valve_gain, valve_limit[i], ps - pr, relief[i], over);
            let relief_h = h.supply.bulk_modulus_pa * gain / v_min * step;
            if integrated && relief_h > MAX_STOP_OMEGA_H {
                return Err(ScenarioError::new(
                    "physics.relief_override",
                    format!("the relief valve of joint {i} closes its pressure loop at β G_r/V = {:.3e} 1/s, ·h = {relief_h:.2} at the plant step h = {step:e} s (at most {MAX_STOP_OMEGA_H}): a larger override, or more sim.substeps", relief_h / step),
                ));
            }
            *l = JointLimits {
                relief: Relief {
                    setting_pa: relief[i],
                    gain,
                },
                stop: EndStop {
                    lower,
                    upper,
                    stiffness: k[i],
                    damping: c[i],
                },
                q_range: (q_min[i], q_max[i]),
            };
        }
        Ok(Physics {
            model: p.model,
            fluid,
            joints,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::Scenario;

    /// Issue 13: a schema error names the key by its full TOML path, table
    /// prefix included (it used to be `foo`, not `gains.foo`), from text, from
    /// a file and from a TOML value.
    #[test]
    fn toml_error_fields_carry_their_table_prefix() {
        let paper = Scenario::paper().to_toml();
        let cases = [
            (paper.replace("[gains]", "[gains]\nfoo = 1.0"), "gains.foo"),
            (
                paper.replace("[ppf]", "[ppf]\nmu_zero = 1.0"),
                "ppf.mu_zero",
            ),
            (format!("top = 1\n{paper}"), "top"),
            (paper.replace("k1 = [", "k1 = [\"a\", "), "gains.k1"),
            (paper.replace("mu_inf = 0.05\n", ""), "ppf.mu_inf"),
            (
                paper.replace("substeps = 1\n", "substeps = 1.5\n"),
                "sim.substeps",
            ),
            // `[sim]` is `run::SimConfig` itself: its unknown keys are refused too.
            (paper.replace("[sim]", "[sim]\nts = 1e-4"), "sim.ts"),
        ];
        for (text, field) in &cases {
            assert_ne!(text, &paper, "{field}: the edit did not apply");
            let e = Scenario::from_toml_str(text).unwrap_err();
            assert_eq!(e.field, *field, "{e}");
            assert!(e.reason.contains("line"), "{e}");
        }
        // A key of the second table of an array of tables: its index too.
        let mut v: toml::Value = toml::from_str(&paper).unwrap();
        v["hydraulics"]["joints"][1]
            .as_table_mut()
            .unwrap()
            .insert("bogus".into(), toml::Value::Float(1.0));
        let e = Scenario::from_toml_value(v.clone()).unwrap_err();
        assert_eq!(e.field, "hydraulics.joints[1].bogus", "{e}");
        let text = toml::to_string(&v).unwrap();
        assert_eq!(
            Scenario::from_toml_str(&text).unwrap_err().field,
            "hydraulics.joints[1].bogus"
        );
        // A syntax error has no field.
        assert_eq!(
            Scenario::from_toml_str("[gains\n").unwrap_err().field,
            "(toml)"
        );
    }

    /// An outside review of the schema: arrays longer than their length
    /// were dropped unseen from a file (a third joint's table with an
    /// invalid value, a fourth centre coordinate) and said with serde's
    /// count; a variant's table took unknown keys from a value; a variant
    /// with values given by name, the oracle's file name and several keys
    /// of the first format had no hint.
    #[test]
    fn schema_errors_found_by_review() {
        let paper = Scenario::paper().to_toml();
        let err = |text: &str| Scenario::from_toml_str(text).unwrap_err();
        let third = "[[hydraulics.joints]]\nactuator = \"rotary\"\narea_1 = -1.0\narea_2 = -1.0\ndead_volume_1_m3 = 1e-5\ndead_volume_2_m3 = 1e-5\nleakage = 0.0\nvalve_gain = 1e-9\n\n[gains]";
        let text = paper.replacen("[gains]", third, 1);
        assert_ne!(text, paper);
        let e = err(&text);
        assert_eq!(e.field, "hydraulics.joints", "{e}");
        assert!(
            e.reason.contains("expected 2 values") && e.reason.ends_with("got 3"),
            "{e}"
        );
        let e = err(&paper.replacen(
            "centre = [1.0, 0.0, 0.0]",
            "centre = [1.0, 0.0, 0.0, 5.0]",
            1,
        ));
        assert_eq!(e.field, "rbf.grid[0].centre");
        assert!(
            e.reason
                .starts_with("expected 3 values (q_d, q̇_d, q̈_d), got 4"),
            "{e}"
        );
        let e = err(&paper.replacen(
            "half_span = [0.4, 0.48, 0.576]",
            "half_span = [0.4, 0.48]",
            1,
        ));
        assert_eq!(e.field, "rbf.grid[0].half_span");
        assert!(
            e.reason
                .starts_with("expected 3 values (q_d, q̇_d, q̈_d), got 2"),
            "{e}"
        );
        let e = err(&paper.replacen("k1 = [5.0, 5.0]", "k1 = [5.0, 5.0, 5.0, 5.0, 5.0]", 1));
        assert_eq!(e.field, "gains.k1");
        assert!(e.reason.starts_with("expected 2 values (one per joint: n = 2, the length of `arm.link_length_m`), got 5"), "{e}");
        let edit = |text: &str, from: &str, to: &str| {
            let t = text.replacen(from, to, 1);
            assert_ne!(t, text, "`{from}` not found");
            t
        };
        let e = err(&edit(
            super::PAPER_TOML,
            "edge = { relaxed = { margin = 0.2 } }",
            "edge = \"relaxed\"",
        ));
        assert_eq!(e.field, "ppf.edge");
        assert!(e.reason.contains("`relaxed` has values"), "{e}");
        let no_observer = edit(
            &paper,
            "[acceleration.observer]\nbandwidth_rad_s = [300.0, 300.0]\n",
            "",
        );
        let e = err(&edit(
            &no_observer,
            "valve_limit_v",
            "acceleration = \"oracle\"\nvalve_limit_v",
        ));
        assert_eq!(e.field, "acceleration");
        assert!(e.reason.contains("is `measured` in a scenario file"), "{e}");
        let mut s = Scenario::paper();
        for (path, value) in [
            (
                "ppf.edge",
                toml::toml! { relaxed = { margin = 0.2, margn = 0.1 } },
            ),
            (
                "anti_windup",
                toml::toml! { back-calculation = { time_s = 0.05, time = 9.0 } },
            ),
            (
                "acceleration",
                toml::toml! { observer = { bandwidth_rad_s = [300.0, 300.0], bogus = 1 } },
            ),
        ] {
            let e = s.set(path, value).unwrap_err();
            assert!(
                e.field.starts_with(path) && e.reason.contains("unknown field"),
                "{path}: {e}"
            );
        }
        assert_eq!(s, Scenario::paper());
        let old =
            "[arm]\nq_min_rad = [0.0]\n[valve]\nlimit_v = [1.0]\n[safety]\nanti_windup_s = 0.1\n";
        let e = err(old);
        assert_eq!(e.field, "arm.q_min_rad");
        assert!(
            e.reason.contains("also `valve`") && e.reason.contains("also `safety`"),
            "{e}"
        );
    }
}
