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
//! The schema mirrors hydro-core's configuration types; per-joint values are
//! arrays with one entry per joint, and the number of joints n is the length
//! of `arm.link_length_m`.
//!
//! The simulator is compiled for n ∈ [`SUPPORTED_JOINTS`] (1, 2, 3, 6);
//! [`with_joints!`](crate::with_joints) is the one dispatch from the run-time
//! n to the const `N` of [`Scenario::build`], used by every study, the CLI
//! and the Python bindings, and the one place that refuses another n
//! ([`ScenarioError::unsupported_joints`]).
//!
//! A core rule that fails on one joint ([`ConfigError::InJoint`], and the
//! range checks that name their joint) is reported at that joint's key:
//! `hydraulics.joint[1].displacement_m3_per_rad` for an actuator's parameter
//! (checked one [`HydraulicJoint`] at a time with `HydraulicJoint::validate`,
//! whose field is mapped to its `[[hydraulics.joint]]` key for the
//! actuator's kind), and at the array's element
//! for any other per-joint value (`gains.kr2[1]`), as the length and
//! finiteness checks name it.

use crate::hydraulic_arm::{ArmState, Disturbance, HydraulicArm};
use crate::physics::{
    default_relief_gain, EndStop, Fluid, JointLimits, Physics, PlantModel, Relief,
};
use crate::reference::Sinusoid;
use crate::run::{HydraulicLoop, Loop, Method, SimConfig};
use hydro_core::na::{SVector, Vector3};
use hydro_core::{
    AccelerationEstimator, Actuator, AntiWindup, Compensator, ConfigError, ControllerConfig,
    Cylinder, EdgePolicy, ErrorTransform, Friction, Gains, HydraulicJoint, Hydraulics, PlanarArm,
    PlanarArmConfig, PpfConfig, RbfConfig, RbfLayout, SafeMode, SupervisorConfig, Supply,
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
    /// The offending field as a TOML path (`gains.k1`, `hydraulics.joint[0].area_1_m2`).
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

    fn from_config(e: ConfigError) -> Self {
        let field = match (e.field(), e) {
            ("valve_limit_v", _) => "valve.limit_v".to_string(),
            ("rbf.widths" | "rbf.centres" | "rbf.half_span", _) => {
                "rbf.joint.half_span".to_string()
            }
            ("rbf.count", _) => "rbf.joint".to_string(),
            ("initial_state.q", _) => "initial.q_rad".to_string(),
            ("supervisor.q_min_rad" | "supervisor.q_max_rad", _) => "arm.q_min_rad".to_string(),
            (f, _) if f.starts_with("supervisor.") => {
                format!("safety.{}", f.trim_start_matches("supervisor."))
            }
            ("hydraulics.chamber_volume" | "hydraulics.jacobian", _) => match e.joint() {
                Some(j) => format!("hydraulics.joint[{j}]"),
                None => "hydraulics.joint".to_string(),
            },
            (f, _) => f.to_string(),
        };
        // A per-joint rule of any other array names its element, as the
        // length and finiteness checks do (`gains.k2[0]`).
        let field = match e {
            ConfigError::InJoint { joint, .. } if !field.contains('[') => {
                format!("{field}[{joint}]")
            }
            _ => field,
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
/// (`hydraulics.joint[1].valve_gain`).
fn schema_field(path: &serde_path_to_error::Path, message: &str) -> String {
    use serde_path_to_error::Segment;
    let mut field = String::new();
    let mut trailing_index = 0;
    for seg in path.iter() {
        match seg {
            Segment::Map { key } => {
                if !field.is_empty() {
                    field.push('.');
                }
                field.push_str(key);
                trailing_index = field.len();
            }
            Segment::Seq { index } => field.push_str(&format!("[{index}]")),
            Segment::Enum { .. } | Segment::Unknown => {}
        }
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

/// `[arm]`: the rigid arm (true parameters).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmSpec {
    /// Link lengths L_k (m).
    pub link_length_m: Vec<f64>,
    /// Centre-of-gravity distances Lc_k (m).
    pub com_distance_m: Vec<f64>,
    /// Link masses (kg).
    pub mass_kg: Vec<f64>,
    /// Link inertias about the centre of gravity (kg·m²).
    pub inertia_kgm2: Vec<f64>,
    /// Tip payload (kg).
    pub payload_kg: f64,
    /// Gravity (m/s²).
    pub gravity_mps2: f64,
    /// Joint range used to check the chamber volumes (rad).
    pub q_min_rad: Vec<f64>,
    /// Upper end of the joint range (rad).
    pub q_max_rad: Vec<f64>,
    /// `[arm.friction]`: (2).
    pub friction: FrictionSpec,
}

/// `[arm.friction]`: per-joint coefficients of (2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrictionSpec {
    /// α1 (N·m).
    pub alpha1: Vec<f64>,
    /// α2 (N·m).
    pub alpha2: Vec<f64>,
    /// α3 (N·m·s/rad).
    pub alpha3: Vec<f64>,
    /// β1 (s/rad).
    pub beta1: Vec<f64>,
    /// β2 (s/rad).
    pub beta2: Vec<f64>,
    /// β3 (s/rad).
    pub beta3: Vec<f64>,
}

/// `[nominal]`: the controller's model of the arm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NominalSpec {
    /// Masses, inertias, payload and friction levels of the nominal model
    /// are this fraction of the true ones (Section V: 0.6). Must lie in
    /// [0.1, 10] ([`crate::limits::NOMINAL_FACTOR_RANGE`]).
    pub factor: f64,
}

/// `[hydraulics]`: supply and actuators.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HydraulicsSpec {
    /// βe (Pa).
    pub bulk_modulus_pa: f64,
    /// P_s (Pa).
    pub supply_pressure_pa: f64,
    /// P_r (Pa).
    pub return_pressure_pa: f64,
    /// `[[hydraulics.joint]]`, one per joint.
    pub joint: Vec<JointSpec>,
}

/// `[[hydraulics.joint]]`: one actuator. `actuator = "cylinder"` needs the
/// mounting geometry and both areas; `actuator = "rotary"` needs
/// `displacement_m3_per_rad`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointSpec {
    /// `"cylinder"` or `"rotary"`.
    pub actuator: String,
    /// d_i1 (m), cylinder only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub d1_m: Option<f64>,
    /// d_i2 (m), cylinder only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub d2_m: Option<f64>,
    /// d_i0 (m), cylinder only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub d0_m: Option<f64>,
    /// θ_i0 (rad), cylinder only; default 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub theta0_rad: Option<f64>,
    /// A_i1 (m²), cylinder only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub area_1_m2: Option<f64>,
    /// A_i2 (m²), cylinder only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub area_2_m2: Option<f64>,
    /// D_i (m³/rad), rotary only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub displacement_m3_per_rad: Option<f64>,
    /// V_0i1 (m³).
    pub dead_volume_1_m3: f64,
    /// V_0i2 (m³).
    pub dead_volume_2_m3: f64,
    /// C_ti (m⁵/(N·s)).
    pub leakage_m5_per_ns: f64,
    /// k_it (m³/(s·V·√Pa)).
    pub valve_gain: f64,
}

/// `[gains]`: per-joint diagonal gains of (33), (45).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GainsSpec {
    /// k1 (1/s).
    pub k1: Vec<f64>,
    /// k2 (1/s).
    pub k2: Vec<f64>,
    /// k3 (1/s).
    pub k3: Vec<f64>,
    /// ks (N·m·s).
    pub ks: Vec<f64>,
    /// kr1 (N·m·s).
    pub kr1: Vec<f64>,
    /// kr2 (1/s).
    pub kr2: Vec<f64>,
    /// β1 (N·m/s: the integrand of (33) is at torque level times ρ).
    pub beta1: Vec<f64>,
    /// β2 (N/s², N·m/s² for a rotary actuator: the integrand of (45) is at ẋ3 level).
    pub beta2: Vec<f64>,
}

/// `[ppf]`: (16)–(17).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PpfSpec {
    /// μ0.
    pub mu0: f64,
    /// μ∞.
    pub mu_inf: f64,
    /// κ (1/s); κ · T_s ≤ 1, as for the gains' rates (see [`SimConfig::ts_s`]).
    pub kappa: f64,
    /// δ per joint.
    pub delta_low: Vec<f64>,
    /// δ̄ per joint.
    pub delta_up: Vec<f64>,
    /// What the transform does at the envelope's edge (not in the paper):
    /// `"relaxed"` (the default: the relaxed barrier of `hydro_core::ppc`)
    /// or `"clamp"` (SPEC.md 2.6's clamp, the joint's adaptation held).
    #[serde(default)]
    pub edge: EdgeKind,
    /// m ∈ (0, 1): the relaxed barrier starts at |λ| = (1 − m) δ; optional,
    /// `hydro_core::ppc::RELAXED_MARGIN`; `relaxed` only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub relax_margin: Option<f64>,
    /// Replaced by `edge` (the restart policy was removed): rejected with a
    /// message that says so.
    #[serde(default, skip_serializing)]
    pub restart: Option<toml::Value>,
    /// Replaced by `edge` (rejected).
    #[serde(default, skip_serializing)]
    pub restart_lambda: Option<toml::Value>,
    /// Replaced by `edge` (rejected).
    #[serde(default, skip_serializing)]
    pub restart_kappa: Option<toml::Value>,
}

/// `[ppf]` `edge`: see `hydro_core::ppc::EdgePolicy`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EdgeKind {
    /// The relaxed barrier (default).
    #[default]
    Relaxed,
    /// SPEC.md 2.6's clamp.
    Clamp,
}

/// `[safety]` `anti_windup`: see `hydro_core::AntiWindup`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AntiWindupKind {
    /// Back-calculation with `anti_windup_s` (default).
    #[default]
    BackCalculation,
    /// Hold the integrals while saturated (the first version's).
    Hold,
}

/// `[safety]` `safe_mode`: see `hydro_core::SafeMode`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SafeModeKind {
    /// u = 0 (default).
    #[default]
    CloseValve,
    /// Hold the position at the latch.
    Hold,
}

/// `[safety]`: what the controller does beyond the paper's law at a
/// saturated valve and when the envelope cannot be regained (optional; every
/// key optional; the defaults are hydro-core's, see
/// `hydro_core::supervisor`). The supervisor's joint range is the arm's
/// `q_min_rad`/`q_max_rad`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SafetySpec {
    /// `"back-calculation"` or `"hold"`.
    #[serde(default)]
    pub anti_windup: AntiWindupKind,
    /// T_aw (s) of the back-calculation.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub anti_windup_s: Option<f64>,
    /// The supervisor on (default) or off.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub supervisor: Option<bool>,
    /// e_max per joint (rad); default none (the criterion off).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_error_rad: Option<Vec<f64>>,
    /// h_x: an exit counts, and a step is well outside, above use 1 + h_x.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub exit_margin: Option<f64>,
    /// T_s (s): stuck outside without progress.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_stuck_s: Option<f64>,
    /// T_o (s): outside without a break.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_outside_s: Option<f64>,
    /// n_x.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_exits: Option<usize>,
    /// W_x (s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub exit_window_s: Option<f64>,
    /// s_o: the share of time well outside.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_outside_share: Option<f64>,
    /// W_o (s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub outside_window_s: Option<f64>,
    /// s_max: the share of time saturated while outside.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_saturated_share: Option<f64>,
    /// W_s (s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub saturation_window_s: Option<f64>,
    /// T_f (s): safe commands (input faults) without a break.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_fault_s: Option<f64>,
    /// `"hold"` or `"close-valve"`.
    #[serde(default)]
    pub safe_mode: SafeModeKind,
    /// k_p of the hold (V/rad) per joint.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hold_kp_v_per_rad: Option<Vec<f64>>,
    /// k_d of the hold (V·s/rad) per joint.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hold_kd_v_s_per_rad: Option<Vec<f64>>,
    /// The hold's command limit (V) per joint.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hold_limit_v: Option<Vec<f64>>,
}

/// `[rbf]`: network layout and update law (29)–(36).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RbfSpec {
    /// Γ_i (Γ_i = gamma_i I).
    pub gamma: Vec<f64>,
    /// W_min per joint.
    pub w_min: Vec<f64>,
    /// W_max per joint.
    pub w_max: Vec<f64>,
    /// Ẇ_M per joint.
    pub w_dot_max: Vec<f64>,
    /// `[[rbf.joint]]`: the node grid of each joint (SPEC.md 2.3).
    pub joint: Vec<RbfJointSpec>,
}

/// `[[rbf.joint]]`: a 3×3×3 grid over `centre ± half_span` in
/// (q_d, q̇_d, q̈_d), without its 8 corners if `drop_corners`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RbfJointSpec {
    /// Centre of the box (rad, rad/s, rad/s²).
    pub centre: [f64; 3],
    /// Half-spans of the box.
    pub half_span: [f64; 3],
    /// 19 instead of 27 nodes.
    pub drop_corners: bool,
}

/// `[valve]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ValveSpec {
    /// Command limit per joint (V).
    pub limit_v: Vec<f64>,
}

/// `[trajectory]`: x1d = amplitude sin(omega t + phase) + offset (71).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrajectorySpec {
    /// Amplitude (rad).
    pub amplitude_rad: Vec<f64>,
    /// Angular frequency (rad/s).
    pub omega_rad_s: Vec<f64>,
    /// Phase (rad).
    pub phase_rad: Vec<f64>,
    /// Offset (rad).
    pub offset_rad: Vec<f64>,
}

/// A sinusoidal disturbance, amplitude sin(omega t + phase) + offset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SineSpec {
    /// Amplitude.
    pub amplitude: Vec<f64>,
    /// Angular frequency (rad/s).
    pub omega_rad_s: Vec<f64>,
    /// Phase (rad).
    pub phase_rad: Vec<f64>,
    /// Offset.
    pub offset: Vec<f64>,
}

/// `[disturbance]`: τ1 (72) and τ2 (73).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DisturbanceSpec {
    /// τ1 (N·m).
    pub tau1: SineSpec,
    /// τ2 (N/s for cylinders, N·m/s for rotary actuators).
    pub tau2: SineSpec,
}

/// `[initial]`: the state at t = 0. The chamber-1 pressures are computed
/// from the static balance at `q_rad` (gravity and τ1(0)).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialSpec {
    /// q(0) (rad).
    pub q_rad: Vec<f64>,
    /// q̇(0) (rad/s).
    pub dq_rad_s: Vec<f64>,
    /// P2(0) (Pa).
    pub p2_pa: Vec<f64>,
}

/// `[acceleration]` `estimator`: where α̇2 takes the joint acceleration
/// from (SPEC.md 2.6, `hydro_core::acceleration`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EstimatorKind {
    /// The nominal model under the measured load force (the first version's).
    Nominal,
    /// The desired acceleration ẍ1d.
    Desired,
    /// The nominal model plus the network's Δ̂d.
    NominalNetwork,
    /// The nominal model corrected by a disturbance observer (`bandwidth_rad_s`).
    Observer,
    /// Simulation only, **not realizable**: the runner hands the controller
    /// the plant's true q̈ (a diagnostic of what a perfect estimate would give).
    Oracle,
}

impl EstimatorKind {
    /// Every kind, in the order of the documentation.
    pub const ALL: [EstimatorKind; 5] = [
        EstimatorKind::Nominal,
        EstimatorKind::Desired,
        EstimatorKind::NominalNetwork,
        EstimatorKind::Observer,
        EstimatorKind::Oracle,
    ];

    /// The name in scenario files: `nominal`, `desired`, `nominal-network`,
    /// `observer`, `oracle`.
    pub fn name(self) -> &'static str {
        match self {
            EstimatorKind::Nominal => "nominal",
            EstimatorKind::Desired => "desired",
            EstimatorKind::NominalNetwork => "nominal-network",
            EstimatorKind::Observer => "observer",
            EstimatorKind::Oracle => "oracle",
        }
    }

    /// Parses a name of [`name`](Self::name).
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }
}

/// The default estimator of a scenario without an `[acceleration]` table.
pub const DEFAULT_ESTIMATOR: EstimatorKind = EstimatorKind::Observer;

/// The default observer bandwidth (rad/s), every joint.
pub const DEFAULT_OBSERVER_BANDWIDTH_RAD_S: f64 = 300.0;

/// `[acceleration]`: the joint-acceleration estimate inside α̇2 (optional;
/// the default is [`DEFAULT_ESTIMATOR`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AccelerationSpec {
    /// Which estimator.
    pub estimator: EstimatorKind,
    /// Observer bandwidth ℓ per joint (rad/s), `observer` only; optional,
    /// [`DEFAULT_OBSERVER_BANDWIDTH_RAD_S`] on every joint.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bandwidth_rad_s: Option<Vec<f64>>,
}

impl Default for AccelerationSpec {
    fn default() -> Self {
        Self {
            estimator: DEFAULT_ESTIMATOR,
            bandwidth_rad_s: None,
        }
    }
}

/// `[physics]`: the plant's physical limits ([`crate::physics`]). Every key
/// is optional; per-joint keys are arrays with one entry per joint, in the
/// actuator's coordinate (m for a cylinder, rad for a rotary actuator).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct PhysicsSpec {
    /// `"physical"` (the default) or `"ideal"`.
    #[serde(default)]
    pub model: PlantModel,
    /// p_atm, the absolute pressure of gauge zero (Pa); default 101 325.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub atmospheric_pa: Option<f64>,
    /// p_v, the absolute vapour pressure (Pa); default [`DEFAULT_VAPOUR_PA`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vapour_pressure_pa: Option<f64>,
    /// α, free air per volume of liquid at p_atm; default [`DEFAULT_ENTRAINED_AIR`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub entrained_air: Option<f64>,
    /// n, the air's polytropic index in [1, 1.4]; default 1.4.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub polytropic_index: Option<f64>,
    /// p_cr, the relief setting of both chambers (Pa, gauge); default
    /// [`DEFAULT_RELIEF_FACTOR`] × P_s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub relief_pa: Option<Vec<f64>>,
    /// The relief's pressure override at the servo valve's rated flow, as a
    /// fraction of the setting (sets Gr); default 0.1.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub relief_override: Option<f64>,
    /// x_lo, the lower end stops; default: the joint range's lower end
    /// widened by [`DEFAULT_STOP_MARGIN`] of its travel (for a cylinder at
    /// most halfway to its toggle point).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stop_lower: Option<Vec<f64>>,
    /// x_hi, the upper end stops; default as `stop_lower`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stop_upper: Option<Vec<f64>>,
    /// k, the stops' stiffness (N/m, N·m/rad); default 1e9 N/m, 1e7 N·m/rad.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stop_stiffness: Option<Vec<f64>>,
    /// c, the stops' damping (N·s/m, N·m·s/rad); default 3e5 N·s/m, 3e3 N·m·s/rad.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stop_damping: Option<Vec<f64>>,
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

/// A whole scenario (the TOML file's schema).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name (used in outputs): 1 to 256 characters, no control
    /// characters (NUL, escapes, newlines) and no bidirectional formatting
    /// characters (U+202A–U+202E, U+2066–U+2069, U+200E/F, U+061C), which
    /// would be printed raw ([`crate::limits::check_name`]).
    pub name: String,
    /// One-paragraph description.
    #[serde(default)]
    pub description: String,
    /// The true arm.
    pub arm: ArmSpec,
    /// The nominal model.
    pub nominal: NominalSpec,
    /// Actuators and supply.
    pub hydraulics: HydraulicsSpec,
    /// Gains.
    pub gains: GainsSpec,
    /// Prescribed performance.
    pub ppf: PpfSpec,
    /// Network.
    pub rbf: RbfSpec,
    /// Valve.
    pub valve: ValveSpec,
    /// Desired trajectory.
    pub trajectory: TrajectorySpec,
    /// Disturbances.
    pub disturbance: DisturbanceSpec,
    /// Initial state.
    pub initial: InitialSpec,
    /// Sampling (`[sim]`, straight into the runner's type).
    pub sim: SimConfig,
    /// The acceleration estimate inside α̇2 (optional table).
    #[serde(default)]
    pub acceleration: AccelerationSpec,
    /// Anti-windup and the supervisor (optional table).
    #[serde(default)]
    pub safety: SafetySpec,
    /// The plant's physical limits (optional table).
    #[serde(default)]
    pub physics: PhysicsSpec,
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

/// The `[[hydraulics.joint]]` key (see [`JointSpec`]) of the
/// [`HydraulicJoint`] field that `HydraulicJoint::validate` names: a rotary
/// actuator's `area_1 = area_2` is its `displacement_m3_per_rad`.
fn joint_key(field: &'static str, actuator: Actuator<f64>) -> &'static str {
    match (field, actuator) {
        ("hydraulics.area_1" | "hydraulics.area_2", Actuator::Rotary) => "displacement_m3_per_rad",
        ("hydraulics.area_1", _) => "area_1_m2",
        ("hydraulics.area_2", _) => "area_2_m2",
        ("hydraulics.leakage", _) => "leakage_m5_per_ns",
        (f, _) => f
            .trim_start_matches("hydraulics.")
            .trim_start_matches("cylinder."),
    }
}

fn vector<const N: usize>(v: &[f64], field: &str) -> Result<SVector<f64, N>, ScenarioError> {
    if v.len() != N {
        return Err(ScenarioError::new(
            field,
            format!("expected {N} values (one per joint), got {}", v.len()),
        ));
    }
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(ScenarioError::new(
            format!("{field}[{i}]"),
            "must be finite",
        ));
    }
    Ok(SVector::from_column_slice(v))
}

fn sine<const N: usize>(s: &SineSpec, field: &str) -> Result<Sinusoid<N>, ScenarioError> {
    Ok(Sinusoid {
        amplitude: vector(&s.amplitude, &format!("{field}.amplitude"))?,
        omega: vector(&s.omega_rad_s, &format!("{field}.omega_rad_s"))?,
        phase: vector(&s.phase_rad, &format!("{field}.phase_rad"))?,
        offset: vector(&s.offset, &format!("{field}.offset"))?,
    })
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

impl Scenario {
    /// Parses TOML text (no validation beyond the schema: see [`validate`](Self::validate)).
    ///
    /// # Errors
    /// A [`ScenarioError`] naming the field that is missing, unknown or
    /// malformed by its full TOML path (`gains.foo`, not `foo`;
    /// `hydraulics.joint[1].valve_gain`), or `(toml)` for a syntax error or a
    /// text longer than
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
        let doc = toml::de::Deserializer::parse(text).map_err(|e| {
            ScenarioError::new("(toml)", format!("{}{}", e.message().trim(), line(&e)))
        })?;
        serde_path_to_error::deserialize(doc).map_err(|e| {
            let field = schema_field(e.path(), e.inner().message());
            let reason = format!("{}{}", e.inner().message().trim(), line(e.inner()));
            ScenarioError::new(field, reason)
        })
    }

    /// Deserialises a scenario from a TOML value (no validation beyond the
    /// schema), e.g. a parsed file changed in place.
    ///
    /// # Errors
    /// As [`from_toml_str`](Self::from_toml_str), without the line.
    pub fn from_toml_value(value: toml::Value) -> Result<Self, ScenarioError> {
        serde_path_to_error::deserialize(value).map_err(|e| {
            let field = schema_field(e.path(), e.inner().message());
            ScenarioError::new(field, e.inner().message().trim())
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

    /// Selects the acceleration estimator `kind` (SPEC.md 2.6), keeping the
    /// observer's bandwidths only for the observer.
    pub fn set_estimator(&mut self, kind: EstimatorKind) {
        self.acceleration.estimator = kind;
        if kind != EstimatorKind::Observer {
            self.acceleration.bandwidth_rad_s = None;
        }
    }

    /// Selects SPEC.md 2.6's policies alone: `ppf.edge = "clamp"`,
    /// `safety.anti_windup = "hold"`, `safety.supervisor = false` (see
    /// [`Setup::clamp_alone`]).
    pub fn set_clamp_alone(&mut self) {
        self.ppf.edge = EdgeKind::Clamp;
        self.ppf.relax_margin = None;
        self.safety.anti_windup = AntiWindupKind::Hold;
        self.safety.anti_windup_s = None;
        self.safety.supervisor = Some(false);
    }

    /// Number of joints n (length of `arm.link_length_m`).
    pub fn joints(&self) -> usize {
        self.arm.link_length_m.len()
    }

    /// Validates everything, for the scenario's own joint count.
    ///
    /// # Errors
    /// The first failing rule, naming the field.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        crate::with_joints!(self.joints(), N => self.build::<N>().map(|_| ()))?
    }

    /// Converts and validates for `N` joints.
    ///
    /// Checks, in order: array lengths and finiteness, the arm, the nominal
    /// factor, the hydraulics (positive chamber volumes and a J_a of one
    /// sign over the joint range), gains, PPF, network, valve limit, the
    /// trajectory inside the joint range, sampling (T_s ≤ duration), the
    /// initial state inside the joint range, the initial pressures inside
    /// [P_r, P_s] and Remark 1 on the initial state.
    ///
    /// # Errors
    /// The first failing rule, naming the field.
    pub fn build<const N: usize>(&self) -> Result<Setup<N>, ScenarioError> {
        crate::limits::check_name(&self.name)?;
        let a = &self.arm;
        let f = &a.friction;
        let arm_cfg = PlanarArmConfig {
            link_length_m: vector(&a.link_length_m, "arm.link_length_m")?,
            com_distance_m: vector(&a.com_distance_m, "arm.com_distance_m")?,
            mass_kg: vector(&a.mass_kg, "arm.mass_kg")?,
            inertia_kgm2: vector(&a.inertia_kgm2, "arm.inertia_kgm2")?,
            payload_kg: a.payload_kg,
            gravity_mps2: a.gravity_mps2,
            friction: Friction {
                alpha1: vector(&f.alpha1, "arm.friction.alpha1")?,
                alpha2: vector(&f.alpha2, "arm.friction.alpha2")?,
                alpha3: vector(&f.alpha3, "arm.friction.alpha3")?,
                beta1: vector(&f.beta1, "arm.friction.beta1")?,
                beta2: vector(&f.beta2, "arm.friction.beta2")?,
                beta3: vector(&f.beta3, "arm.friction.beta3")?,
            },
        };
        let arm = arm_cfg.build().map_err(ScenarioError::from_config)?;
        let q_min: SVector<f64, N> = vector(&a.q_min_rad, "arm.q_min_rad")?;
        let q_max: SVector<f64, N> = vector(&a.q_max_rad, "arm.q_max_rad")?;
        if let Some(i) = (0..N).find(|&i| q_min[i] >= q_max[i]) {
            return Err(ScenarioError::new(
                format!("arm.q_min_rad[{i}]"),
                "must be below arm.q_max_rad",
            ));
        }
        positive(self.nominal.factor, "nominal.factor")?;
        let (lo, hi) = crate::limits::NOMINAL_FACTOR_RANGE;
        if !(lo..=hi).contains(&self.nominal.factor) {
            return Err(ScenarioError::new(
                "nominal.factor",
                format!("{} is outside [{lo}, {hi}]: a nominal model off by more than an order of magnitude leaves the robust terms a lumped uncertainty larger than the dynamics (docs/limits.md)", self.nominal.factor),
            ));
        }
        let nominal = arm_cfg
            .scaled(self.nominal.factor)
            .build()
            .map_err(ScenarioError::from_config)?;

        let hydraulics = self.hydraulics_for::<N>()?;
        // Chamber volumes must stay positive over the joint range (sampled finely).
        for k in 0..=200 {
            let q = q_min + (q_max - q_min) * (k as f64 / 200.0);
            let (v1, v2) = hydraulics.chamber_volumes(&q);
            for i in 0..N {
                if !(v1[i] > 0.0 && v2[i] > 0.0) {
                    return Err(ScenarioError::new(
                        format!("hydraulics.joint[{i}]"),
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

        let g = &self.gains;
        let gains = Gains {
            k1: vector(&g.k1, "gains.k1")?,
            k2: vector(&g.k2, "gains.k2")?,
            k3: vector(&g.k3, "gains.k3")?,
            ks: vector(&g.ks, "gains.ks")?,
            kr1: vector(&g.kr1, "gains.kr1")?,
            kr2: vector(&g.kr2, "gains.kr2")?,
            beta1: vector(&g.beta1, "gains.beta1")?,
            beta2: vector(&g.beta2, "gains.beta2")?,
        };
        let p = &self.ppf;
        let ppf = PpfConfig {
            mu0: p.mu0,
            mu_inf: p.mu_inf,
            kappa: p.kappa,
            delta_low: vector(&p.delta_low, "ppf.delta_low")?,
            delta_up: vector(&p.delta_up, "ppf.delta_up")?,
            edge: match p.edge {
                EdgeKind::Relaxed => EdgePolicy::Relaxed {
                    margin: p.relax_margin.unwrap_or(hydro_core::ppc::RELAXED_MARGIN),
                },
                EdgeKind::Clamp => EdgePolicy::Clamp,
            },
        };
        for (v, key) in [
            (&p.restart, "ppf.restart"),
            (&p.restart_lambda, "ppf.restart_lambda"),
            (&p.restart_kappa, "ppf.restart_kappa"),
        ] {
            if v.is_some() {
                return Err(ScenarioError::new(
                    key,
                    "the restart policy was replaced by `ppf.edge` (\"relaxed\", the default, or \"clamp\") and `ppf.relax_margin`",
                ));
            }
        }
        if p.edge == EdgeKind::Clamp && p.relax_margin.is_some() {
            return Err(ScenarioError::new(
                "ppf.relax_margin",
                "not used by the `clamp` edge policy",
            ));
        }
        let r = &self.rbf;
        if r.joint.len() != N {
            return Err(ScenarioError::new(
                "rbf.joint",
                format!("expected {N} [[rbf.joint]] tables, got {}", r.joint.len()),
            ));
        }
        let mut layout = [RbfLayout {
            count: 0,
            centres: hydro_core::na::SMatrix::zeros(),
            widths: SVector::zeros(),
        }; N];
        for (i, (l, spec)) in layout.iter_mut().zip(&r.joint).enumerate() {
            *l = RbfLayout::grid(
                Vector3::from(spec.centre),
                Vector3::from(spec.half_span),
                spec.drop_corners,
            )
            .map_err(|e| ScenarioError::new(format!("rbf.joint[{i}].half_span"), e.rule()))?;
        }
        let rbf = RbfConfig {
            layout,
            gamma: vector(&r.gamma, "rbf.gamma")?,
            w_min: vector(&r.w_min, "rbf.w_min")?,
            w_max: vector(&r.w_max, "rbf.w_max")?,
            w_dot_max: vector(&r.w_dot_max, "rbf.w_dot_max")?,
        };
        let valve_limit: SVector<f64, N> = vector(&self.valve.limit_v, "valve.limit_v")?;
        let controller = ControllerConfig {
            gains,
            transform: ErrorTransform::Ppf,
            compensator: Compensator::Rbf,
            ppf,
            rbf,
            hydraulics,
            valve_limit_v: valve_limit,
            acceleration: self.acceleration_for::<N>()?,
            anti_windup: AntiWindup::default(),
            supervisor: SupervisorConfig::default(),
        };
        let controller = self.safety_for::<N>(controller, &q_min, &q_max)?;
        controller.validate().map_err(ScenarioError::from_config)?;

        let trajectory = Sinusoid {
            amplitude: vector(&self.trajectory.amplitude_rad, "trajectory.amplitude_rad")?,
            omega: vector(&self.trajectory.omega_rad_s, "trajectory.omega_rad_s")?,
            phase: vector(&self.trajectory.phase_rad, "trajectory.phase_rad")?,
            offset: vector(&self.trajectory.offset_rad, "trajectory.offset_rad")?,
        };
        let (traj_lo, traj_hi) = trajectory.range();
        if let Some(i) = (0..N).find(|&i| traj_lo[i] < q_min[i] || traj_hi[i] > q_max[i]) {
            return Err(ScenarioError::new(
                format!("trajectory.offset_rad[{i}]"),
                format!(
                    "the trajectory spans [{:.4}, {:.4}] rad, outside the joint range [{:.4}, {:.4}] rad of arm.q_min_rad/q_max_rad",
                    traj_lo[i], traj_hi[i], q_min[i], q_max[i]
                ),
            ));
        }
        let disturbance = Disturbance {
            tau1: sine(&self.disturbance.tau1, "disturbance.tau1")?,
            tau2: sine(&self.disturbance.tau2, "disturbance.tau2")?,
        };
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

        // The arm's inertia at q(0) as a stop sees it (the other joints
        // free: 1/(M⁻¹)_ii) sets the end stops' contact frequency.
        let q_start: SVector<f64, N> = vector(&self.initial.q_rad, "initial.q_rad")?;
        let mass = hydro_core::ArmDynamics::mass_matrix(&arm, &q_start);
        // A valid arm's M is positive definite; the diagonal is the fallback.
        let inertia = match mass.try_inverse() {
            Some(m_inv) => SVector::from_fn(|i, _| 1.0 / m_inv[(i, i)]),
            None => SVector::from_fn(|i, _| mass[(i, i)]),
        };
        let h = s.ts_s / f64::from(s.substeps);
        let physics =
            self.physics_for::<N>(&hydraulics, &valve_limit, (&q_min, &q_max), (&inertia, h))?;
        let plant = HydraulicArm {
            arm,
            hydraulics,
            disturbance,
            physics,
        };
        let q0: SVector<f64, N> = vector(&self.initial.q_rad, "initial.q_rad")?;
        let dq0: SVector<f64, N> = vector(&self.initial.dq_rad_s, "initial.dq_rad_s")?;
        if let Some(i) = (0..N).find(|&i| !(q0[i] >= q_min[i] && q0[i] <= q_max[i])) {
            return Err(ScenarioError::new(
                format!("initial.q_rad[{i}]"),
                "must lie inside the joint range arm.q_min_rad..arm.q_max_rad",
            ));
        }
        let p2: SVector<f64, N> = vector(&self.initial.p2_pa, "initial.p2_pa")?;
        let p1 = plant.static_pressures(&q0, &p2, 0.0);
        let (pr, ps) = (
            self.hydraulics.return_pressure_pa,
            self.hydraulics.supply_pressure_pa,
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

    /// The `[safety]` table applied to `c` (the supervisor's range: the arm's).
    fn safety_for<const N: usize>(
        &self,
        mut c: ControllerConfig<f64, N, NODES>,
        q_min: &SVector<f64, N>,
        q_max: &SVector<f64, N>,
    ) -> Result<ControllerConfig<f64, N, NODES>, ScenarioError> {
        let f = &self.safety;
        if f.anti_windup == AntiWindupKind::Hold && f.anti_windup_s.is_some() {
            return Err(ScenarioError::new(
                "safety.anti_windup_s",
                "not used by the `hold` anti-windup",
            ));
        }
        c.anti_windup = match f.anti_windup {
            AntiWindupKind::Hold => AntiWindup::Hold,
            AntiWindupKind::BackCalculation => AntiWindup::BackCalculation {
                time_s: f
                    .anti_windup_s
                    .unwrap_or(hydro_core::backstepping::ANTI_WINDUP_S),
            },
        };
        let hold_default = SafeMode::hold_for_envelope(&c.ppf, &c.valve_limit_v);
        let sup = &mut c.supervisor;
        sup.enabled = f.supervisor.unwrap_or(true);
        sup.q_min_rad = *q_min;
        sup.q_max_rad = *q_max;
        if let Some(v) = &f.max_error_rad {
            sup.max_error_rad = vector(v, "safety.max_error_rad")?;
        }
        let scalar = |v: Option<f64>, field: &str, into: &mut f64| -> Result<(), ScenarioError> {
            if let Some(x) = v {
                if x.is_nan() {
                    return Err(ScenarioError::new(field, "must not be NaN"));
                }
                *into = x;
            }
            Ok(())
        };
        scalar(f.exit_margin, "safety.exit_margin", &mut sup.exit_margin)?;
        scalar(f.max_stuck_s, "safety.max_stuck_s", &mut sup.max_stuck_s)?;
        scalar(
            f.max_outside_share,
            "safety.max_outside_share",
            &mut sup.max_outside_share,
        )?;
        scalar(
            f.outside_window_s,
            "safety.outside_window_s",
            &mut sup.outside_window_s,
        )?;
        scalar(f.max_fault_s, "safety.max_fault_s", &mut sup.max_fault_s)?;
        scalar(
            f.max_outside_s,
            "safety.max_outside_s",
            &mut sup.max_outside_s,
        )?;
        scalar(
            f.exit_window_s,
            "safety.exit_window_s",
            &mut sup.exit_window_s,
        )?;
        scalar(
            f.max_saturated_share,
            "safety.max_saturated_share",
            &mut sup.max_saturated_share,
        )?;
        scalar(
            f.saturation_window_s,
            "safety.saturation_window_s",
            &mut sup.saturation_window_s,
        )?;
        if let Some(n) = f.max_exits {
            sup.max_exits = n;
        }
        let hold_keys = f.hold_kp_v_per_rad.is_some()
            || f.hold_kd_v_s_per_rad.is_some()
            || f.hold_limit_v.is_some();
        sup.safe_mode = match f.safe_mode {
            SafeModeKind::CloseValve if hold_keys => {
                return Err(ScenarioError::new(
                    "safety.hold_kp_v_per_rad",
                    "the hold gains are not used by the `close-valve` safe mode",
                ))
            }
            SafeModeKind::CloseValve => SafeMode::CloseValve,
            SafeModeKind::Hold => {
                let SafeMode::HoldPosition {
                    kp_v_per_rad,
                    kd_v_s_per_rad,
                    limit_v,
                } = hold_default
                else {
                    unreachable!("hold_for_envelope builds a hold")
                };
                SafeMode::HoldPosition {
                    kp_v_per_rad: match &f.hold_kp_v_per_rad {
                        Some(v) => vector(v, "safety.hold_kp_v_per_rad")?,
                        None => kp_v_per_rad,
                    },
                    kd_v_s_per_rad: match &f.hold_kd_v_s_per_rad {
                        Some(v) => vector(v, "safety.hold_kd_v_s_per_rad")?,
                        None => kd_v_s_per_rad,
                    },
                    limit_v: match &f.hold_limit_v {
                        Some(v) => vector(v, "safety.hold_limit_v")?,
                        None => limit_v,
                    },
                }
            }
        };
        if let SafeMode::HoldPosition { limit_v, .. } = &sup.safe_mode {
            if let Some(i) =
                (0..N).find(|&i| c.valve_limit_v[i] > 0.0 && limit_v[i] > c.valve_limit_v[i])
            {
                return Err(ScenarioError::new(
                    format!("safety.hold_limit_v[{i}]"),
                    "must not exceed the valve limit (valve.limit_v)",
                ));
            }
        }
        Ok(c)
    }

    fn acceleration_for<const N: usize>(
        &self,
    ) -> Result<AccelerationEstimator<f64, N>, ScenarioError> {
        let a = &self.acceleration;
        if a.estimator != EstimatorKind::Observer && a.bandwidth_rad_s.is_some() {
            return Err(ScenarioError::new(
                "acceleration.bandwidth_rad_s",
                format!("not used by the `{}` estimator", a.estimator.name()),
            ));
        }
        Ok(match a.estimator {
            EstimatorKind::Nominal => AccelerationEstimator::Nominal,
            EstimatorKind::Desired => AccelerationEstimator::Desired,
            EstimatorKind::NominalNetwork => AccelerationEstimator::NominalNetwork,
            EstimatorKind::Oracle => AccelerationEstimator::Measured,
            EstimatorKind::Observer => {
                let bandwidth_rad_s = match &a.bandwidth_rad_s {
                    Some(v) => vector(v, "acceleration.bandwidth_rad_s")?,
                    None => SVector::repeat(DEFAULT_OBSERVER_BANDWIDTH_RAD_S),
                };
                let est = AccelerationEstimator::Observer { bandwidth_rad_s };
                est.validate().map_err(ScenarioError::from_config)?;
                est
            }
        })
    }

    /// The `[physics]` table for `N` joints, every value checked by name.
    ///
    /// `range` is the joint range; `contact` the diagonal of the arm's mass
    /// matrix at q(0) and the plant's RK4 step, which bound the end stops'
    /// stiffness (RK4 must resolve the contact oscillation).
    fn physics_for<const N: usize>(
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
            Some(v) => vector(v, "physics.relief_pa")?,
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
        let per_joint = |v: &Option<Vec<f64>>,
                         key: &str,
                         cyl: f64,
                         rot: f64|
         -> Result<SVector<f64, N>, ScenarioError> {
            match v {
                Some(v) => vector(v, &format!("physics.{key}")),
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
                Some(v) => vector::<N>(v, "physics.stop_lower")?[i],
                None => (x_lo - margin).max(0.5 * (x_lo + g_lo)),
            };
            let upper = match &p.stop_upper {
                Some(v) => vector::<N>(v, "physics.stop_upper")?[i],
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

    fn hydraulics_for<const N: usize>(&self) -> Result<Hydraulics<f64, N>, ScenarioError> {
        let h = &self.hydraulics;
        if h.joint.len() != N {
            return Err(ScenarioError::new(
                "hydraulics.joint",
                format!(
                    "expected {N} [[hydraulics.joint]] tables, got {}",
                    h.joint.len()
                ),
            ));
        }
        let need = |v: Option<f64>, i: usize, key: &str| {
            v.ok_or_else(|| ScenarioError::new(format!("hydraulics.joint[{i}].{key}"), "missing"))
        };
        let forbid = |v: Option<f64>, i: usize, key: &str, kind: &str| match v {
            Some(_) => Err(ScenarioError::new(
                format!("hydraulics.joint[{i}].{key}"),
                format!("not used by a {kind} actuator"),
            )),
            None => Ok(()),
        };
        let mut joints = Vec::with_capacity(N);
        for (i, j) in h.joint.iter().enumerate() {
            let (actuator, a1, a2) = match j.actuator.as_str() {
                "cylinder" => {
                    forbid(
                        j.displacement_m3_per_rad,
                        i,
                        "displacement_m3_per_rad",
                        "cylinder",
                    )?;
                    let cyl = Cylinder {
                        d1_m: need(j.d1_m, i, "d1_m")?,
                        d2_m: need(j.d2_m, i, "d2_m")?,
                        d0_m: need(j.d0_m, i, "d0_m")?,
                        theta0_rad: j.theta0_rad.unwrap_or(0.0),
                    };
                    (
                        Actuator::Cylinder(cyl),
                        need(j.area_1_m2, i, "area_1_m2")?,
                        need(j.area_2_m2, i, "area_2_m2")?,
                    )
                }
                "rotary" => {
                    for (v, key) in [
                        (j.d1_m, "d1_m"),
                        (j.d2_m, "d2_m"),
                        (j.d0_m, "d0_m"),
                        (j.theta0_rad, "theta0_rad"),
                        (j.area_1_m2, "area_1_m2"),
                        (j.area_2_m2, "area_2_m2"),
                    ] {
                        forbid(v, i, key, "rotary")?;
                    }
                    let d = need(j.displacement_m3_per_rad, i, "displacement_m3_per_rad")?;
                    (Actuator::Rotary, d, d)
                }
                other => {
                    return Err(ScenarioError::new(
                        format!("hydraulics.joint[{i}].actuator"),
                        format!("`{other}`: expected \"cylinder\" or \"rotary\""),
                    ))
                }
            };
            let joint = HydraulicJoint {
                actuator,
                area_1: a1,
                area_2: a2,
                dead_volume_1_m3: j.dead_volume_1_m3,
                dead_volume_2_m3: j.dead_volume_2_m3,
                leakage: j.leakage_m5_per_ns,
                valve_gain: j.valve_gain,
            };
            joint.validate().map_err(|e| {
                let key = joint_key(e.field(), actuator);
                ScenarioError::new(format!("hydraulics.joint[{i}].{key}"), e.rule())
            })?;
            joints.push(joint);
        }
        let joints: [HydraulicJoint<f64>; N] = joints
            .try_into()
            .map_err(|_| ScenarioError::new("hydraulics.joint", "joint count mismatch"))?;
        let hydraulics = Hydraulics {
            supply: Supply {
                bulk_modulus_pa: h.bulk_modulus_pa,
                supply_pressure_pa: h.supply_pressure_pa,
                return_pressure_pa: h.return_pressure_pa,
            },
            joints,
        };
        hydraulics.validate().map_err(ScenarioError::from_config)?;
        Ok(hydraulics)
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
        v["hydraulics"]["joint"][1]
            .as_table_mut()
            .unwrap()
            .insert("bogus".into(), toml::Value::Float(1.0));
        let e = Scenario::from_toml_value(v.clone()).unwrap_err();
        assert_eq!(e.field, "hydraulics.joint[1].bogus", "{e}");
        let text = toml::to_string(&v).unwrap();
        assert_eq!(
            Scenario::from_toml_str(&text).unwrap_err().field,
            "hydraulics.joint[1].bogus"
        );
        // A syntax error has no field.
        assert_eq!(
            Scenario::from_toml_str("[gains\n").unwrap_err().field,
            "(toml)"
        );
    }
}
