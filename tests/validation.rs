//! One test per validation rule (issue 6, part 1): every class of bad
//! parameter is rejected, and the error names the field and the rule.
//!
//! The first half checks hydro-core's configurations directly (what firmware
//! builds without a scenario file); the second half checks hydro-sim's
//! `Scenario` (what the CLI and Python load), including the TOML layer.

use hydro::core::na::{Vector2, Vector3};
use hydro::core::{paper, Actuator, ConfigError, ControllerConfig, Cylinder, PpfConfig, RbfLayout};
use hydro::sim::scenario::{Scenario, ScenarioError};

#[path = "support/scenario_edit.rs"]
#[macro_use]
mod scenario_edit;
use scenario_edit::c2;

type Cfg = ControllerConfig<f64, 2, { paper::NODES }>;

/// The core error for the paper configuration after `edit`, checking that
/// its message names the field and the rule.
fn core_err(edit: impl FnOnce(&mut Cfg)) -> ConfigError {
    let mut cfg = paper::controller_config::<f64>();
    edit(&mut cfg);
    let e = cfg.validate().expect_err("invalid configuration accepted");
    assert_eq!(
        cfg.build(paper::nominal_arm()).err(),
        Some(e),
        "build must fail like validate"
    );
    let text = e.to_string();
    // A per-joint table's field with its joint filled in (`joints[1]`).
    let field = match e.joint() {
        Some(j) if e.field().contains("[]") => e.field().replacen("[]", &format!("[{j}]"), 1),
        _ => e.field().to_string(),
    };
    assert!(
        text.contains(&field) && text.contains(e.rule()),
        "`{text}` must name field `{field}` and rule"
    );
    e
}

// ---- hydro-core: gains (the Theorem assumes positive diagonal gains) ----

#[test]
fn core_gain_not_finite() {
    assert_eq!(
        core_err(|c| c.gains.k1[0] = f64::NAN),
        ConfigError::NonFinite("gains.k1").in_joint(0)
    );
    assert_eq!(
        core_err(|c| c.gains.beta2[1] = f64::INFINITY),
        ConfigError::NonFinite("gains.beta2").in_joint(1)
    );
}

#[test]
fn core_gain_not_positive() {
    assert_eq!(
        core_err(|c| c.gains.kr2[1] = 0.0),
        ConfigError::NonPositive("gains.kr2").in_joint(1)
    );
    assert_eq!(
        core_err(|c| c.gains.ks[0] = -1.0),
        ConfigError::NonPositive("gains.ks").in_joint(0)
    );
}

// ---- PPF (16)–(17) ----

#[test]
fn core_ppf_mu0_not_above_mu_inf() {
    assert_eq!(
        core_err(|c| c.ppf.mu0 = c.ppf.mu_inf),
        ConfigError::InvertedRange("ppf.mu_inf")
    );
}

#[test]
fn core_ppf_mu_inf_not_positive() {
    assert_eq!(
        core_err(|c| c.ppf.mu_inf = 0.0),
        ConfigError::NonPositive("ppf.mu_inf")
    );
}

#[test]
fn core_ppf_kappa_not_positive() {
    assert_eq!(
        core_err(|c| c.ppf.kappa = -2.0),
        ConfigError::NonPositive("ppf.kappa")
    );
}

#[test]
fn core_ppf_delta_not_positive() {
    assert_eq!(
        core_err(|c| c.ppf.delta_low[0] = 0.0),
        ConfigError::NonPositive("ppf.delta_low").in_joint(0)
    );
    assert_eq!(
        core_err(|c| c.ppf.delta_up[1] = -0.2),
        ConfigError::NonPositive("ppf.delta_up").in_joint(1)
    );
}

#[test]
fn core_ppf_relax_margin_out_of_range() {
    // m ∈ [0.01, 0.5]: below, ρ ≤ 2/(m δ μ∞) returns to the clamp's
    // near-singular regime (m = 5e-324 even underflows k = m δ to 0).
    let relaxed = |m: f64| hydro::core::EdgePolicy::Relaxed { margin: m };
    for m in [1.0, 0.6, 0.009, 1e-12, 5e-324] {
        assert_eq!(
            core_err(|c| c.ppf.edge = relaxed(m)),
            ConfigError::OutOfRange("ppf.edge.relaxed.margin"),
            "m = {m}"
        );
    }
    for m in [0.01, 0.5] {
        let mut cfg = hydro::core::paper::controller_config::<f64>();
        cfg.ppf.edge = relaxed(m);
        assert!(cfg.validate().is_ok(), "m = {m}");
    }
    assert_eq!(
        core_err(|c| c.ppf.edge = relaxed(0.0)),
        ConfigError::NonPositive("ppf.edge.relaxed.margin")
    );
    assert_eq!(
        core_err(|c| c.ppf.edge = relaxed(f64::NAN)),
        ConfigError::NonFinite("ppf.edge.relaxed.margin")
    );
}

#[test]
fn core_anti_windup_time_not_positive() {
    assert_eq!(
        core_err(|c| c.anti_windup = hydro::core::AntiWindup::BackCalculation { time_s: 0.0 }),
        ConfigError::NonPositive("anti_windup.back-calculation.time_s")
    );
}

#[test]
fn core_supervisor_rules() {
    assert_eq!(
        core_err(|c| c.supervisor.max_stuck_s = f64::NAN),
        ConfigError::NonFinite("supervisor.max_stuck_s")
    );
    assert_eq!(
        core_err(|c| c.supervisor.max_outside_s = -1.0),
        ConfigError::NonPositive("supervisor.max_outside_s")
    );
    assert_eq!(
        core_err(|c| c.supervisor.max_exits = 9),
        ConfigError::OutOfRange("supervisor.max_exits")
    );
    assert_eq!(
        core_err(|c| c.supervisor.saturation_window_s = 0.0),
        ConfigError::NonPositive("supervisor.saturation_window_s")
    );
    assert_eq!(
        core_err(|c| c.supervisor.q_max_rad[1] = c.supervisor.q_min_rad[1]),
        ConfigError::InvertedRange("supervisor.q_min_rad")
    );
    assert_eq!(
        core_err(|c| c.supervisor.exit_margin = -0.1),
        ConfigError::Negative("supervisor.exit_margin")
    );
    assert_eq!(
        core_err(|c| c.supervisor.max_outside_share = 1.5),
        ConfigError::OutOfRange("supervisor.max_outside_share")
    );
    assert_eq!(
        core_err(|c| c.supervisor.outside_window_s = f64::INFINITY),
        ConfigError::NonFinite("supervisor.outside_window_s")
    );
    assert_eq!(
        core_err(|c| c.supervisor.max_fault_s = 0.0),
        ConfigError::NonPositive("supervisor.max_fault_s")
    );
    // Checked while disabled too, so that enabling it cannot fail.
    assert_eq!(
        core_err(|c| {
            c.supervisor.enabled = false;
            c.supervisor.max_saturated_share = 2.0;
        }),
        ConfigError::OutOfRange("supervisor.max_saturated_share")
    );
    assert_eq!(
        core_err(|c| {
            c.supervisor.safe_mode = hydro::core::SafeMode::HoldPosition {
                kp_v_per_rad: hydro::core::na::Vector2::new(1.0, -1.0),
                kd_v_s_per_rad: hydro::core::na::Vector2::zeros(),
                limit_v: hydro::core::na::Vector2::repeat(5.0),
            }
        }),
        ConfigError::Negative("supervisor.safe_mode.hold-position.kp_v_per_rad").in_joint(1)
    );
}

#[test]
fn core_ppf_is_checked_only_when_used() {
    // The baselines have no envelope: a broken PPF does not stop them.
    let mut cfg = paper::controller_config::<f64>().with_variant(hydro::core::Variant::Rise);
    cfg.ppf.mu0 = -1.0;
    assert!(cfg.validate().is_ok());
    let bad = PpfConfig::<f64, 2> {
        mu0: -1.0,
        ..PpfConfig::paper()
    };
    assert_eq!(bad.build().err(), Some(ConfigError::NonPositive("ppf.mu0")));
}

// ---- RBF network (29)–(36) ----

#[test]
fn core_rbf_width_not_positive() {
    assert_eq!(
        core_err(|c| c.rbf.layout[1].widths[3] = 0.0),
        ConfigError::NonPositive("rbf.widths")
    );
}

#[test]
fn core_rbf_centre_not_finite() {
    assert_eq!(
        core_err(|c| c.rbf.layout[0].centres[(2, 5)] = f64::NAN),
        ConfigError::NonFinite("rbf.centres")
    );
}

#[test]
fn core_rbf_node_count_above_capacity() {
    assert_eq!(
        core_err(|c| c.rbf.layout[0].count = paper::NODES + 1),
        ConfigError::Capacity("rbf.count")
    );
    // The grid constructor checks its own capacity: 27 nodes into 19 slots.
    assert_eq!(
        RbfLayout::<f64, 19>::grid(Vector3::zeros(), Vector3::repeat(0.5), false).err(),
        Some(ConfigError::Capacity("rbf.count"))
    );
}

#[test]
fn core_rbf_grid_half_span_not_positive() {
    assert_eq!(
        RbfLayout::<f64, 27>::grid(Vector3::zeros(), Vector3::new(0.4, 0.0, 0.5), true).err(),
        Some(ConfigError::NonPositive("rbf.half_span"))
    );
}

#[test]
fn core_rbf_w_min_not_below_w_max() {
    assert_eq!(
        core_err(|c| {
            c.rbf.w_min[0] = 5.0;
            c.rbf.w_max[0] = 5.0;
        }),
        ConfigError::InvertedRange("rbf.w_min")
    );
}

#[test]
fn core_rbf_initial_weights_outside_bounds() {
    // Ŵ(0) = 0 must lie in [W_min, W_max] (Property 5).
    assert_eq!(
        core_err(|c| c.rbf.w_min[1] = 1.0),
        ConfigError::OutOfRange("rbf.w_min")
    );
}

#[test]
fn core_rbf_gamma_not_positive() {
    assert_eq!(
        core_err(|c| c.rbf.gamma[0] = 0.0),
        ConfigError::NonPositive("rbf.gamma").in_joint(0)
    );
}

#[test]
fn core_rbf_rate_bound_not_positive() {
    assert_eq!(
        core_err(|c| c.rbf.w_dot_max[1] = -1.0),
        ConfigError::NonPositive("rbf.w_dot_max").in_joint(1)
    );
}

// ---- valve and hydraulics (8)–(13) ----

#[test]
fn core_valve_limit_not_positive() {
    assert_eq!(
        core_err(|c| c.valve_limit_v[1] = 0.0),
        ConfigError::NonPositive("valve_limit_v").in_joint(1)
    );
}

#[test]
fn core_bulk_modulus_not_positive() {
    assert_eq!(
        core_err(|c| c.hydraulics.supply.bulk_modulus_pa = 0.0),
        ConfigError::NonPositive("hydraulics.supply.bulk_modulus_pa")
    );
}

#[test]
fn core_supply_pressure_not_finite() {
    assert_eq!(
        core_err(|c| c.hydraulics.supply.supply_pressure_pa = f64::INFINITY),
        ConfigError::NonFinite("hydraulics.supply.supply_pressure_pa")
    );
}

#[test]
fn core_return_pressure_negative() {
    assert_eq!(
        core_err(|c| c.hydraulics.supply.return_pressure_pa = -1.0),
        ConfigError::Negative("hydraulics.supply.return_pressure_pa")
    );
}

#[test]
fn core_return_pressure_not_below_supply() {
    assert_eq!(
        core_err(|c| c.hydraulics.supply.return_pressure_pa = 10e6),
        ConfigError::InvertedRange("hydraulics.supply.return_pressure_pa")
    );
}

#[test]
fn core_area_not_positive() {
    assert_eq!(
        core_err(|c| c.hydraulics.joints[0].area_2 = 0.0),
        ConfigError::NonPositive("hydraulics.joints[].area_2").in_joint(0)
    );
}

#[test]
fn core_dead_volume_not_positive() {
    assert_eq!(
        core_err(|c| c.hydraulics.joints[1].dead_volume_1_m3 = -1e-5),
        ConfigError::NonPositive("hydraulics.joints[].dead_volume_1_m3").in_joint(1)
    );
}

#[test]
fn core_leakage_negative() {
    assert_eq!(
        core_err(|c| c.hydraulics.joints[1].leakage = -1e-13),
        ConfigError::Negative("hydraulics.joints[].leakage").in_joint(1)
    );
}

#[test]
fn core_valve_gain_not_positive() {
    assert_eq!(
        core_err(|c| c.hydraulics.joints[0].valve_gain = 0.0),
        ConfigError::NonPositive("hydraulics.joints[].valve_gain").in_joint(0)
    );
}

#[test]
fn core_cylinder_geometry_invalid() {
    let cyl = |c: &mut Cfg, f: &dyn Fn(&mut Cylinder<f64>)| {
        if let Actuator::Cylinder(ref mut k) = c.hydraulics.joints[0].actuator {
            f(k);
        }
    };
    assert_eq!(
        core_err(|c| cyl(c, &|k| k.d1_m = 0.0)),
        ConfigError::NonPositive("hydraulics.joints[].actuator.cylinder.d1_m").in_joint(0)
    );
    assert_eq!(
        core_err(|c| cyl(c, &|k| k.d0_m = f64::NAN)),
        ConfigError::NonFinite("hydraulics.joints[].actuator.cylinder.d0_m").in_joint(0)
    );
}

#[test]
fn core_chamber_volume_not_positive_over_the_joint_range() {
    let mut h = paper::hydraulics::<f64>();
    // Chamber 2 of the cylinder too small for the stroke: V2 = V02 − A2 x_a < 0 near q1 = 1.7.
    h.joints[0].dead_volume_2_m3 = 5e-5;
    let e = h
        .validate_range(&Vector2::new(0.4, -0.6), &Vector2::new(1.7, 1.0))
        .unwrap_err();
    assert_eq!(e, ConfigError::ChamberVolumeNotPositive { joint: 0 });
    assert!(
        e.to_string().contains("hydraulics.chamber_volume") && e.to_string().contains("joint 1")
    );
    // The rotary actuator's chambers too: V = V0 ± D q.
    let h = paper::hydraulics::<f64>();
    assert_eq!(
        h.validate_range(&Vector2::new(0.4, -0.6), &Vector2::new(1.7, 2.5)),
        Err(ConfigError::ChamberVolumeNotPositive { joint: 1 })
    );
}

#[test]
fn core_jacobian_vanishes_over_the_joint_range() {
    let h = paper::hydraulics::<f64>();
    // J_a1 = d1 d2 sin(q1)/ℓ changes sign at q1 = 0.
    let e = h
        .validate_range(&Vector2::new(-0.3, -0.6), &Vector2::new(1.7, 1.0))
        .unwrap_err();
    assert_eq!(e, ConfigError::JacobianVanishes { joint: 0 });
    assert!(e.to_string().contains("must not vanish"), "{e}");
}

#[test]
fn core_joint_range_inverted() {
    let h = paper::hydraulics::<f64>();
    assert_eq!(
        h.validate_range(&Vector2::new(1.0, -0.6), &Vector2::new(1.0, 1.0)),
        Err(ConfigError::InvertedRange("hydraulics.q_range"))
    );
}

// ---- the arm (1)–(2) ----

#[test]
fn core_arm_parameters_invalid() {
    let arm = paper::arm_config::<f64>();
    let mut a = arm;
    a.link_length_m[0] = 0.0;
    assert_eq!(
        a.validate(),
        Err(ConfigError::NonPositive("arm.link_length_m").in_joint(0))
    );
    let mut a = arm;
    a.mass_kg[1] = -1.0;
    assert_eq!(
        a.validate(),
        Err(ConfigError::Negative("arm.mass_kg").in_joint(1))
    );
    let mut a = arm;
    a.com_distance_m[1] = 0.6; // beyond L2 = 0.55
    assert_eq!(
        a.validate(),
        Err(ConfigError::OutOfRange("arm.com_distance_m"))
    );
    let mut a = arm;
    a.gravity_mps2 = f64::NAN;
    assert_eq!(
        a.validate(),
        Err(ConfigError::NonFinite("arm.gravity_mps2"))
    );
    let mut a = arm;
    a.friction.beta2[0] = -10.0;
    assert_eq!(
        a.validate(),
        Err(ConfigError::Negative("arm.friction.beta2").in_joint(0))
    );
}

#[test]
fn core_arm_mass_matrix_singular() {
    let mut a = paper::arm_config::<f64>();
    a.mass_kg = Vector2::zeros();
    a.inertia_kgm2 = Vector2::zeros();
    a.payload_kg = 0.0;
    assert_eq!(
        a.validate(),
        Err(ConfigError::NonPositive("arm.inertia_kgm2"))
    );
}

// ---- Remark 1 ----

#[test]
fn core_remark1_initial_error_outside_envelope() {
    let ctrl = paper::controller_config::<f64>()
        .build(paper::nominal_arm())
        .unwrap();
    let qd0 = Vector2::new(1.0, 0.2);
    // μ(0) δ = 0.16 rad
    let e = ctrl
        .check_remark1(&(qd0 + Vector2::new(0.0, -0.17)), &qd0)
        .unwrap_err();
    assert_eq!(e, ConfigError::InitialErrorOutsideEnvelope { joint: 1 });
    assert!(e.to_string().contains("Remark 1"), "{e}");
    assert!(ctrl
        .check_remark1(&(qd0 + Vector2::new(0.15, -0.15)), &qd0)
        .is_ok());
}

// =========================== hydro-sim: Scenario ===========================

fn scen_err(edit: impl FnOnce(&mut Scenario)) -> ScenarioError {
    let mut s = Scenario::paper();
    edit(&mut s);
    let e = s.validate().expect_err("invalid scenario accepted");
    let text = e.to_string();
    assert!(
        text.contains(&e.field) && !e.reason.is_empty(),
        "`{text}` must name the field and the rule"
    );
    e
}

fn assert_scen(e: ScenarioError, field: &str, reason_contains: &str) {
    assert_eq!(e.field, field, "{e}");
    assert!(
        e.reason.contains(reason_contains),
        "`{e}` should say `{reason_contains}`"
    );
}

/// The paper scenario's TOML text with `from` replaced by `to` (which must
/// occur), parsed: its error.
fn paper_text_err(from: &str, to: &str) -> ScenarioError {
    let text = Scenario::paper().to_toml();
    assert!(
        text.contains(from),
        "no `{from}` in the serialised paper scenario"
    );
    Scenario::from_toml_str(&text.replacen(from, to, 1)).expect_err("accepted")
}

#[test]
fn scenario_array_length_mismatch() {
    assert_scen(
        set_err!("gains.k3", [20.0, 20.0, 20.0]),
        "gains.k3",
        "expected 2 values",
    );
}

#[test]
fn scenario_value_not_finite() {
    assert_scen(
        scen_err(|s| c2(s).disturbance.tau1.amplitude[1] = f64::INFINITY),
        "disturbance.tau1.amplitude[1]",
        "finite",
    );
    assert_scen(
        scen_err(|s| c2(s).arm.payload_kg = f64::NAN),
        "arm.payload_kg",
        "finite",
    );
}

#[test]
fn scenario_gain_not_positive() {
    assert_scen(
        scen_err(|s| c2(s).gains.k2[0] = 0.0),
        "gains.k2[0]",
        "positive",
    );
    // The core's rule names the joint (`ConfigError::InJoint`), and the
    // scenario error the array's element.
    assert_scen(
        scen_err(|s| c2(s).gains.kr2[1] = -1.0),
        "gains.kr2[1]",
        "positive",
    );
}

#[test]
fn scenario_mu0_not_above_mu_inf() {
    assert_scen(
        scen_err(|s| c2(s).ppf.mu0 = 0.04),
        "ppf.mu_inf",
        "must be below `ppf.mu0`",
    );
}

#[test]
fn scenario_delta_not_positive() {
    assert_scen(
        scen_err(|s| c2(s).ppf.delta_low[1] = 0.0),
        "ppf.delta_low[1]",
        "positive",
    );
}

#[test]
fn scenario_edge_and_safety_keys() {
    use hydro::core::{AntiWindup, EdgePolicy, SafeMode};
    assert_scen(
        scen_err(|s| c2(s).ppf.edge = EdgePolicy::Relaxed { margin: 1.5 }),
        "ppf.edge.relaxed.margin",
        "out of range",
    );
    // A margin given with the clamp cannot be written any more (it lives
    // in the relaxed variant); the first format's key is refused with
    // where it went.
    let e = paper_text_err("[ppf]\n", "[ppf]\nrelax_margin = 0.1\n");
    assert_scen(e, "ppf.relax_margin", "ppf.edge = { relaxed = { margin");
    assert_scen(
        scen_err(|s| c2(s).anti_windup = AntiWindup::BackCalculation { time_s: -0.05 }),
        "anti_windup.back-calculation.time_s",
        "positive",
    );
    // A back-calculation time given with the hold: likewise not writable;
    // the first format's `[safety]` table is refused naming where it went.
    let e = paper_text_err(
        "[supervisor]\n",
        "[safety]\nanti_windup = \"hold\"\nanti_windup_s = 0.05\n\n[supervisor]\n",
    );
    assert_scen(e, "safety", "anti_windup");
    assert_scen(
        scen_err(|s| c2(s).supervisor.max_stuck_s = f64::NAN),
        "supervisor.max_stuck_s",
        "finite",
    );
    assert_scen(
        scen_err(|s| c2(s).supervisor.max_exits = 0),
        "supervisor.max_exits",
        "out of range",
    );
    assert_scen(
        scen_err(|s| {
            let c = c2(s);
            let SafeMode::HoldPosition {
                kp_v_per_rad,
                kd_v_s_per_rad,
                ..
            } = SafeMode::hold_for_envelope(&c.ppf, &c.valve_limit_v)
            else {
                unreachable!()
            };
            c.supervisor.safe_mode = SafeMode::HoldPosition {
                kp_v_per_rad,
                kd_v_s_per_rad,
                limit_v: [20.0, 5.0].into(),
            };
        }),
        "supervisor.safe_mode.hold-position.limit_v[0]",
        "valve limit",
    );
    assert_scen(
        set_err!("supervisor.max_error_rad", [0.1]),
        "supervisor.max_error_rad",
        "expected 2 values",
    );
    // Hold gains given with the close-valve safe mode: the unit variant
    // takes no keys.
    let e = paper_text_err(
        "safe_mode = \"close-valve\"",
        "safe_mode = { close-valve = { kp_v_per_rad = [1.0, 1.0] } }",
    );
    assert_scen(e, "supervisor.safe_mode.close-valve", "empty table");
    // And the first format's key with it.
    let e = paper_text_err(
        "[supervisor]\n",
        "[safety]\nsafe_mode = \"close-valve\"\nhold_kp_v_per_rad = [1.0, 1.0]\n\n[supervisor]\n",
    );
    assert_scen(e, "safety", "[supervisor]");
}

#[test]
fn scenario_acceleration_keys() {
    use hydro::core::AccelerationEstimator;
    assert_scen(
        scen_err(|s| {
            c2(s).acceleration = AccelerationEstimator::Observer {
                bandwidth_rad_s: [300.0, 0.0].into(),
            }
        }),
        "acceleration.observer.bandwidth_rad_s[1]",
        "positive",
    );
    assert_scen(
        scen_err(|s| {
            c2(s).acceleration = AccelerationEstimator::Observer {
                bandwidth_rad_s: [300.0, f64::INFINITY].into(),
            }
        }),
        "acceleration.observer.bandwidth_rad_s[1]",
        "finite",
    );
    // A bandwidth given with another estimator cannot be written any more
    // (it lives in the observer variant); the first format's keys are
    // refused with where they went.
    let e = paper_text_err(
        "[acceleration.observer]\n",
        "[acceleration]\nestimator = \"desired\"\n",
    );
    assert_scen(e, "acceleration.estimator", "[acceleration.observer]");
    let e = paper_text_err("[acceleration.observer]\n", "[acceleration.desired]\n");
    assert_scen(e, "acceleration.desired", "empty table");
}

#[test]
fn scenario_remark1_initial_error_outside_envelope() {
    assert_scen(
        scen_err(|s| c2(s).initial.q_rad[1] = 0.5),
        "initial.q_rad[1]",
        "Remark 1",
    );
}

#[test]
fn scenario_rbf_half_span_not_positive() {
    assert_scen(
        scen_err(|s| c2(s).rbf.grid[1].half_span[0] = -0.2),
        "rbf.grid[1].half_span",
        "positive",
    );
}

#[test]
fn scenario_rbf_table_count_mismatch() {
    assert_scen(
        scen_err(|s| {
            c2(s).rbf.grid.pop();
        }),
        "rbf.grid",
        "expected 2",
    );
}

#[test]
fn scenario_w_min_not_below_w_max() {
    assert_scen(
        scen_err(|s| {
            let c = c2(s);
            c.rbf.w_max[0] = c.rbf.w_min[0];
        }),
        "rbf.w_min",
        "below upper bound",
    );
}

#[test]
fn scenario_sample_period_not_positive() {
    assert_scen(
        scen_err(|s| s.sim_mut().ts_s = -1e-4),
        "sim.ts_s",
        "positive",
    );
}

#[test]
fn scenario_sample_period_longer_than_run() {
    assert_scen(
        scen_err(|s| s.sim_mut().ts_s = 30.0),
        "sim.ts_s",
        "duration",
    );
}

#[test]
fn scenario_substeps_zero() {
    assert_scen(
        scen_err(|s| s.sim_mut().substeps = 0),
        "sim.substeps",
        "at least 1",
    );
}

#[test]
fn scenario_duration_not_positive() {
    assert_scen(
        scen_err(|s| s.sim_mut().duration_s = 0.0),
        "sim.duration_s",
        "positive",
    );
}

#[test]
fn scenario_too_many_samples() {
    assert_scen(
        scen_err(|s| {
            s.sim_mut().ts_s = 1e-9;
            s.sim_mut().duration_s = 1e3;
        }),
        "sim.ts_s",
        "1e10",
    );
}

#[test]
fn scenario_record_every_zero() {
    assert_scen(
        scen_err(|s| s.sim_mut().record_every = 0),
        "sim.record_every",
        "at least 1",
    );
}

#[test]
fn scenario_chamber_volume_not_positive_over_the_joint_range() {
    assert_scen(
        scen_err(|s| c2(s).hydraulics.joints[0].dead_volume_2_m3 = 5e-5),
        "hydraulics.joints[0]",
        "chamber volume",
    );
}

#[test]
fn scenario_jacobian_vanishes_over_the_joint_range() {
    // A cylinder triangle that passes through 0 inside the range.
    assert_scen(
        scen_err(|s| match &mut c2(s).hydraulics.joints[0].actuator {
            hydro::core::Actuator::Cylinder(c) => c.theta0_rad = -1.0,
            other => panic!("joint 1 of the paper is a cylinder, not {other:?}"),
        }),
        "hydraulics.joints[0]",
        "must not vanish",
    );
}

#[test]
fn scenario_joint_range_inverted() {
    assert_scen(
        scen_err(|s| c2(s).supervisor.q_max_rad[1] = -0.6),
        "supervisor.q_min_rad[1]",
        "below",
    );
}

#[test]
fn scenario_trajectory_outside_the_joint_range() {
    assert_scen(
        scen_err(|s| c2(s).trajectory.amplitude[0] = 0.8),
        "trajectory.offset[0]",
        "outside the joint range",
    );
}

#[test]
fn scenario_initial_state_outside_the_joint_range() {
    assert_scen(
        scen_err(|s| c2(s).initial.q_rad[1] = 1.1),
        "initial.q_rad[1]",
        "joint range",
    );
}

#[test]
fn scenario_valve_limit_not_positive() {
    assert_scen(
        scen_err(|s| c2(s).valve_limit_v[1] = -10.0),
        "valve_limit_v[1]",
        "positive",
    );
}

#[test]
fn scenario_nominal_factor_not_positive() {
    assert_scen(
        scen_err(|s| c2(s).nominal.factor = 0.0),
        "nominal.factor",
        "positive",
    );
}

#[test]
fn scenario_supply_range_inverted() {
    assert_scen(
        scen_err(|s| c2(s).hydraulics.supply.return_pressure_pa = 10e6),
        "hydraulics.supply.return_pressure_pa",
        "below upper bound",
    );
}

#[test]
fn scenario_actuator_parameter_not_positive() {
    assert_scen(
        // A rotary actuator's displacement is its area_1 = area_2.
        scen_err(|s| {
            let j = &mut c2(s).hydraulics.joints[1];
            j.area_1 = 0.0;
            j.area_2 = 0.0;
        }),
        "hydraulics.joints[1].area_1",
        "positive",
    );
    assert_scen(
        scen_err(|s| c2(s).hydraulics.joints[0].area_2 = -1e-4),
        "hydraulics.joints[0].area_2",
        "positive",
    );
    // The file's key is the core field's name.
    assert_scen(
        scen_err(|s| c2(s).hydraulics.joints[0].leakage = -1.0),
        "hydraulics.joints[0].leakage",
        "negative",
    );
    // One actuator's rule, checked by `HydraulicJoint::validate`, names its
    // joint (no fake one-joint `Hydraulics` any more).
    assert_scen(
        scen_err(|s| c2(s).hydraulics.joints[1].valve_gain = 0.0),
        "hydraulics.joints[1].valve_gain",
        "positive",
    );
}

#[test]
fn scenario_actuator_kind_unknown_or_fields_wrong() {
    assert_scen(
        set_err!("hydraulics.joints[0].actuator", "piston"),
        "hydraulics.joints[0].actuator",
        "expected",
    );
    // A rotary actuator has one displacement: an area_1 of its own (the
    // old `area_1_m2` on a rotary joint) is refused at area_2.
    assert_scen(
        scen_err(|s| c2(s).hydraulics.joints[1].area_1 = 1e-4),
        "hydraulics.joints[1].area_2",
        "rotary",
    );
}

/// A key of an enum variant's table missing: the error names the key by
/// its TOML path, the variant's table included.
#[test]
fn scenario_cylinder_key_missing() {
    let mut s = Scenario::paper();
    let e = s
        .remove("hydraulics.joints[0].actuator.cylinder.d2_m")
        .expect_err("a cylinder without d2_m accepted");
    assert_eq!(
        s,
        Scenario::paper(),
        "a refused remove changed the scenario"
    );
    assert_scen(e, "hydraulics.joints[0].actuator.cylinder.d2_m", "missing");
}

#[test]
fn scenario_hydraulic_joint_count_mismatch() {
    let one = Scenario::paper()
        .get("hydraulics.joints[0]")
        .expect("the paper's first joint");
    assert_scen(
        set_err!("hydraulics.joints", [one]),
        "hydraulics.joints",
        "expected 2",
    );
}

#[test]
fn scenario_joint_count_unsupported() {
    assert_scen(
        set_err!("arm.link_length_m", [0.5; 4]),
        "arm.link_length_m",
        "supported joint counts",
    );
}

#[test]
fn scenario_initial_pressure_outside_supply_range() {
    assert_scen(
        scen_err(|s| c2(s).initial.p2_pa[1] = -1.0),
        "initial.p2_pa[1]",
        "[P_r, P_s]",
    );
    // The static balance needs a chamber-1 pressure above P_s.
    assert_scen(
        scen_err(|s| c2(s).initial.p2_pa[1] = 9.9e6),
        "initial.p2_pa[1]",
        "static balance",
    );
}

#[test]
fn scenario_arm_rules_reach_the_scenario() {
    assert_scen(
        scen_err(|s| c2(s).arm.com_distance_m[0] = 0.9),
        "arm.com_distance_m",
        "out of range",
    );
    assert_scen(
        scen_err(|s| c2(s).arm.friction.alpha1[1] = -1.0),
        "arm.friction.alpha1[1]",
        "negative",
    );
}

// ---- the TOML layer ----

fn toml_err(text: &str) -> ScenarioError {
    Scenario::from_toml_str(text).expect_err("malformed TOML accepted")
}

#[test]
fn toml_unknown_field() {
    let text = Scenario::paper()
        .to_toml()
        .replace("[ppf]", "[ppf]\nmu_zero = 0.8");
    let e = toml_err(&text);
    assert_eq!(e.field, "ppf.mu_zero", "{e}");
    assert!(
        e.reason.contains("unknown field") && e.reason.contains("line"),
        "{e}"
    );
}

#[test]
fn toml_missing_field() {
    let text = Scenario::paper().to_toml().replace("kappa = 2.0\n", "");
    let e = toml_err(&text);
    assert_eq!(e.field, "ppf.kappa", "{e}");
    assert!(e.reason.contains("missing"), "{e}");
}

#[test]
fn toml_edge_safety_and_acceleration_tables_are_optional() {
    // Scenario files without the optional keys load with the defaults:
    // `ppf.edge`, `anti_windup`, `acceleration` and every key of
    // `[supervisor]` but the joint range.
    let mut s = Scenario::paper();
    for key in ["ppf.edge", "anti_windup", "acceleration"] {
        s.remove(key).unwrap_or_else(|e| panic!("{key}: {e}"));
    }
    let supervisor = Scenario::paper()
        .get("supervisor")
        .expect("a supervisor table");
    let keys: Vec<String> = supervisor
        .as_table()
        .expect("a table")
        .keys()
        .filter(|k| !k.starts_with("q_m"))
        .cloned()
        .collect();
    assert!(keys.len() >= 10, "supervisor keys: {keys:?}");
    for key in &keys {
        let path = format!("supervisor.{key}");
        s.remove(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    }
    let setup = s.build::<2>().unwrap();
    let paper = Scenario::paper().build::<2>().unwrap();
    assert_eq!(setup.controller, paper.controller);
}

#[test]
fn toml_restart_keys_are_rejected_with_a_pointer() {
    // The restart policy was replaced: an old file says what to write
    // instead (now when it is read, not when it is validated).
    let e = paper_text_err("[ppf]", "[ppf]\nrestart = true");
    assert_eq!(e.field, "ppf.restart");
    assert!(e.reason.contains("ppf.edge"), "{e}");
}

#[test]
fn toml_wrong_type() {
    let text = Scenario::paper()
        .to_toml()
        .replace("substeps = 1", "substeps = \"one\"");
    let e = toml_err(&text);
    assert!(e.reason.contains("line"), "{e}");
    let text = Scenario::paper()
        .to_toml()
        .replace("substeps = 1", "substeps = -1");
    assert!(Scenario::from_toml_str(&text).is_err());
}

#[test]
fn toml_syntax_error() {
    let e = toml_err("name = \"x\"\n[arm\nlink_length_m = [1.0]\n");
    assert!(e.reason.contains("line"), "{e}");
    let e = toml_err("");
    assert!(!e.reason.is_empty(), "{e}");
}

#[test]
fn toml_non_finite_literal() {
    // TOML has nan and inf literals: they parse, and validation rejects them.
    let text = Scenario::paper()
        .to_toml()
        .replace("mu0 = 0.8", "mu0 = nan");
    let s = Scenario::from_toml_str(&text).unwrap();
    let e = s.validate().unwrap_err();
    assert_scen(e, "ppf.mu0", "finite");
}

// ---- hydro-sim: [physics] (issue 12) ----

#[test]
fn scenario_physics_fluid_rules() {
    let f = |edit: fn(&mut hydro::sim::scenario::PhysicsSpec<2>)| {
        scen_err(|s| edit(&mut c2(s).physics))
    };
    assert_scen(
        f(|p| p.entrained_air = Some(0.0)),
        "physics.entrained_air",
        "positive",
    );
    assert_scen(
        f(|p| p.entrained_air = Some(-0.0)),
        "physics.entrained_air",
        "positive",
    );
    assert_scen(
        f(|p| p.entrained_air = Some(0.5)),
        "physics.entrained_air",
        "foam",
    );
    assert_scen(
        f(|p| p.entrained_air = Some(f64::NAN)),
        "physics.entrained_air",
        "finite",
    );
    assert_scen(
        f(|p| p.polytropic_index = Some(2.0)),
        "physics.polytropic_index",
        "[1, 1.4]",
    );
    assert_scen(
        f(|p| p.polytropic_index = Some(f64::NAN)),
        "physics.polytropic_index",
        "[1, 1.4]",
    );
    assert_scen(
        f(|p| p.vapour_pressure_pa = Some(0.0)),
        "physics.vapour_pressure_pa",
        "positive",
    );
    assert_scen(
        f(|p| p.vapour_pressure_pa = Some(2e5)),
        "physics.vapour_pressure_pa",
        "below",
    );
    assert_scen(
        f(|p| p.atmospheric_pa = Some(f64::INFINITY)),
        "physics.atmospheric_pa",
        "finite",
    );
}

#[test]
fn scenario_physics_relief_and_stop_rules() {
    let f = |edit: fn(&mut hydro::sim::scenario::PhysicsSpec<2>)| {
        scen_err(|s| edit(&mut c2(s).physics))
    };
    assert_scen(
        f(|p| p.relief_pa = Some([10e6, 12e6].into())),
        "physics.relief_pa[0]",
        "above the supply",
    );
    assert_scen(
        set_err!("physics.relief_pa", [12e6]),
        "physics.relief_pa",
        "expected 2 values",
    );
    assert_scen(
        f(|p| p.relief_override = Some(0.0)),
        "physics.relief_override",
        "positive",
    );
    assert_scen(
        f(|p| p.relief_override = Some(2.0)),
        "physics.relief_override",
        "at most 1",
    );
    // The stops must enclose the joint range's travel (paper joint 1:
    // x_a in [0.0165, 0.190] m) and leave both chambers a volume.
    assert_scen(
        f(|p| p.stop_lower = Some([0.02, -0.8].into())),
        "physics.stop_lower[0]",
        "below the joint range",
    );
    assert_scen(
        f(|p| p.stop_upper = Some([0.22, 0.9].into())),
        "physics.stop_upper[1]",
        "above the joint range",
    );
    assert_scen(
        f(|p| p.stop_upper = Some([0.30, 1.2].into())),
        "physics.stop_upper[0]",
        "no volume",
    );
    assert_scen(
        f(|p| p.stop_lower = Some([0.01, -2.5].into())),
        "physics.stop_lower[1]",
        "no volume",
    );
    assert_scen(
        f(|p| p.stop_stiffness = Some([0.0, 1e6].into())),
        "physics.stop_stiffness[0]",
        "positive",
    );
    assert_scen(
        f(|p| p.stop_damping = Some([1e5, -1.0].into())),
        "physics.stop_damping[1]",
        "non-negative",
    );
    assert_scen(
        f(|p| p.stop_damping = Some([1e5, f64::NAN].into())),
        "physics.stop_damping[1]",
        "finite",
    );
}

/// The rules added after the outside reviews, each tested at its boundary.
#[test]
fn scenario_physics_review_rules() {
    let ok = |edit: fn(&mut hydro::sim::scenario::PhysicsSpec<2>)| {
        let mut s = Scenario::paper();
        edit(&mut c2(&mut s).physics);
        s.validate().expect("just inside the rule");
    };
    let f = |edit: fn(&mut hydro::sim::scenario::PhysicsSpec<2>)| {
        scen_err(|s| edit(&mut c2(s).physics))
    };
    // A floor sharper than RK4 resolves: α ≥ 3e-4.
    assert_scen(
        f(|p| p.entrained_air = Some(2.9e-4)),
        "physics.entrained_air",
        "sharper",
    );
    ok(|p| p.entrained_air = Some(3e-4));
    // The vapour pressure at most 0.1 p_atm.
    assert_scen(
        f(|p| p.vapour_pressure_pa = Some(10_200.0)),
        "physics.vapour_pressure_pa",
        "0.1",
    );
    ok(|p| p.vapour_pressure_pa = Some(10_100.0));
    // Atmospheric pressure in another unit than the scenario's pressures.
    assert_scen(
        f(|p| p.atmospheric_pa = Some(0.101325)),
        "physics.atmospheric_pa",
        "pressure unit",
    );
    // The paper's cylinder toggles at x_a = 0 and 0.30 m (ℓ from 0.35 to 0.65 m);
    // chamber 2 runs out of volume at 0.2923 m.
    assert_scen(
        f(|p| p.stop_lower = Some([-0.0005, -0.8].into())),
        "physics.stop_lower[0]",
        "toggle",
    );
    assert_scen(
        f(|p| p.stop_upper = Some([0.31, 1.2].into())),
        "physics.stop_upper[0]",
        "toggle",
    );
    assert_scen(
        f(|p| p.stop_upper = Some([0.295, 1.2].into())),
        "physics.stop_upper[0]",
        "no volume",
    );
    // A contact RK4 cannot resolve at the plant step (0.1 ms): on joint 2
    // (1/(M⁻¹)_22 at q(0)) |s| h = 1.43 at k = 5e7, 1.56 at 6e7.
    ok(|p| p.stop_stiffness = Some([1e9, 5e7].into()));
    let e = f(|p| p.stop_stiffness = Some([1e9, 6e7].into()));
    assert_scen(e.clone(), "physics.stop_stiffness[1]", "plant step");
    assert!(e.reason.contains("sim.substeps"), "{e}");
    // The ideal plant only detects the stops: nothing for RK4 to resolve.
    ok(|p| {
        p.model = hydro::sim::physics::PlantModel::Ideal;
        p.stop_stiffness = Some([1e9, 1e11].into());
    });
    // ... and an overdamped one: the fast root (c = 4e3: below 1.5; 5e3: 1.81).
    ok(|p| p.stop_damping = Some([3e5, 4e3].into()));
    assert_scen(
        f(|p| p.stop_damping = Some([3e5, 5e3].into())),
        "physics.stop_damping[1]",
        "plant step",
    );
    // A relief loop β G_r / V too fast for the step (joint 1: ·h = 1.23 at a
    // 2.5 % override, 2.05 at 1.5 %).
    ok(|p| p.relief_override = Some(0.025));
    assert_scen(
        f(|p| p.relief_override = Some(0.015)),
        "physics.relief_override",
        "plant step",
    );
}

#[test]
fn scenario_physics_table_is_optional_and_typed() {
    // Without the table: the physical defaults.
    let text = Scenario::paper().to_toml();
    let i = text
        .find("[physics]")
        .expect("the paper declares its physics");
    let bare = Scenario::from_toml_str(&text[..i]).unwrap();
    let setup = bare.build::<2>().unwrap();
    assert_eq!(
        setup.plant.physics.model,
        hydro::sim::physics::PlantModel::Physical
    );
    assert_eq!(setup.plant.physics.joints[0].relief.setting_pa, 12e6); // 1.2 P_s
    let e = toml_err(&text.replace("model = \"physical\"", "model = \"rigid\""));
    assert!(
        e.to_string().contains("expected `physical` or `ideal`"),
        "{e}"
    );
    let e = toml_err(&text.replace("[physics]", "[physics]\nbulk = 1.0"));
    assert!(e.to_string().contains("unknown field"), "{e}");
}
