//! The shipped scenario files, their validation errors, and their agreement
//! with hydro-core's built-in paper configuration.

use hydro::core::{paper, Variant};
use hydro::sim::run::Method;
use hydro::sim::scenario::{Scenario, ScenarioError};

#[path = "support/scenario_edit.rs"]
#[macro_use]
mod scenario_edit;
use hydro::sim::study::{run_scenario, StudyError};
use scenario_edit::c2;
use std::path::Path;

fn scenario_files() -> Vec<std::path::PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    files
}

#[test]
fn every_shipped_scenario_validates() {
    let files = scenario_files();
    assert!(
        files.len() >= 3,
        "expected the paper, heavy and excavator scenarios, found {files:?}"
    );
    for f in files {
        let s = Scenario::from_file(&f).unwrap_or_else(|e| panic!("{e}"));
        // Round trip through TOML text.
        assert_eq!(
            Scenario::from_toml_str(&s.to_toml()).unwrap(),
            s,
            "{}",
            f.display()
        );
    }
}

fn err(edit: impl FnOnce(&mut Scenario)) -> ScenarioError {
    let mut s = Scenario::paper();
    edit(&mut s);
    match s.validate() {
        Err(e) => e,
        Ok(()) => ScenarioError {
            file: None,
            field: "(accepted)".into(),
            reason: "invalid scenario accepted".into(),
        },
    }
}

#[test]
fn validation_errors_name_the_field() {
    let mut removed = Scenario::paper();
    let missing_area = removed
        .remove("hydraulics.joints[0].area_1")
        .expect_err("the schema accepted a joint without area_1");
    assert_eq!(
        removed,
        Scenario::paper(),
        "a refused remove changed the scenario"
    );
    let cases: Vec<(ScenarioError, &str)> = vec![
        (set_err!("gains.k1", [5.0]), "gains.k1"),
        (err(|s| c2(s).gains.kr2[1] = -1.0), "gains.kr2[1]"),
        (err(|s| c2(s).gains.beta1[0] = f64::NAN), "gains.beta1[0]"),
        (err(|s| c2(s).ppf.mu0 = 0.01), "ppf.mu_inf"),
        (err(|s| c2(s).ppf.mu_inf = 0.9), "ppf.mu_inf"),
        (err(|s| c2(s).ppf.delta_up[0] = 0.0), "ppf.delta_up[0]"),
        (err(|s| c2(s).rbf.w_min[1] = 500.0), "rbf.w_min"),
        (
            err(|s| c2(s).rbf.grid[0].half_span[2] = 0.0),
            "rbf.grid[0].half_span",
        ),
        (err(|s| c2(s).valve_limit_v[0] = 0.0), "valve_limit_v[0]"),
        (err(|s| s.sim_mut().ts_s = 0.0), "sim.ts_s"),
        (err(|s| s.sim_mut().substeps = 0), "sim.substeps"),
        (err(|s| s.sim_mut().record_every = 0), "sim.record_every"),
        (err(|s| c2(s).nominal.factor = -0.6), "nominal.factor"),
        (err(|s| c2(s).arm.mass_kg[1] = -4.0), "arm.mass_kg[1]"),
        (
            err(|s| c2(s).arm.friction.alpha2[0] = -1.0),
            "arm.friction.alpha2[0]",
        ),
        (
            err(|s| c2(s).supervisor.q_min_rad[0] = 2.0),
            "supervisor.q_min_rad[0]",
        ),
        (
            err(|s| c2(s).hydraulics.supply.return_pressure_pa = 20e6),
            "hydraulics.supply.return_pressure_pa",
        ),
        (
            err(|s| c2(s).hydraulics.joints[1].valve_gain = 0.0),
            "hydraulics.joints[1].valve_gain",
        ),
        (missing_area, "hydraulics.joints[0].area_1"),
        (
            set_err!("hydraulics.joints[1].actuator", "linear"),
            "hydraulics.joints[1].actuator",
        ),
        (
            err(|s| c2(s).hydraulics.joints[0].dead_volume_2_m3 = 1e-5),
            "hydraulics.joints[0]",
        ),
        (err(|s| c2(s).initial.q_rad[0] = 1.4), "initial.q_rad[0]"),
        (err(|s| c2(s).initial.p2_pa[0] = 12e6), "initial.p2_pa[0]"),
    ];
    for (e, field) in cases {
        assert_eq!(e.field, field, "error `{e}` names the wrong field");
        assert!(!e.reason.is_empty());
    }
}

/// Issue 13: μ∞ above μ0 blamed `ppf.mu0`; it names `ppf.mu_inf` and says
/// what it must stay below.
#[test]
fn mu_inf_above_mu0_names_mu_inf() {
    let e = err(|s| c2(s).ppf.mu_inf = 0.9);
    assert_eq!(e.field, "ppf.mu_inf", "{e}");
    assert!(e.reason.contains("ppf.mu0"), "{e}");
}

#[test]
fn toml_errors_name_file_field_and_line() {
    let text = Scenario::paper()
        .to_toml()
        .replace("[gains]", "[gains]\nk9 = [1.0, 2.0]");
    let e = Scenario::from_toml_str(&text).unwrap_err();
    assert_eq!(e.field, "gains.k9", "{e}");
    assert!(e.reason.contains("line"), "{e}");
    let missing = Scenario::paper().to_toml().replace("mu0 = 0.8\n", "");
    let e = Scenario::from_toml_str(&missing).unwrap_err();
    assert_eq!(e.field, "ppf.mu0", "{e}");

    let dir = std::env::temp_dir().join(format!("hydro-scenario-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("bad.toml");
    std::fs::write(
        &file,
        Scenario::paper()
            .to_toml()
            .replace("ts_s = 0.0001", "ts_s = -1.0"),
    )
    .unwrap();
    let e = Scenario::from_file(&file).unwrap_err();
    assert_eq!(e.file.as_deref(), Some(file.display().to_string().as_str()));
    assert_eq!(e.field, "sim.ts_s");
    assert!(
        e.to_string().contains("bad.toml") && e.to_string().contains("sim.ts_s"),
        "{e}"
    );
    let e = Scenario::from_file(&dir.join("missing.toml")).unwrap_err();
    assert!(e.to_string().contains("missing.toml"), "{e}");
}

/// hydro-core's `paper` module (for firmware and doctests) holds the same
/// numbers as `scenarios/paper_2dof.toml`, except the supervisor's joint
/// range (`supervisor.q_min_rad`, `q_max_rad`, the scenario's joint range), which
/// the paper does not give and the core module leaves open.
#[test]
fn core_paper_module_matches_the_scenario_file() {
    let setup = Scenario::paper().build::<2>().unwrap();
    let mut want = paper::controller_config::<f64>();
    assert!(want.supervisor.q_max_rad.iter().all(|q| *q == f64::MAX));
    want.supervisor.q_min_rad = setup.controller.supervisor.q_min_rad;
    want.supervisor.q_max_rad = setup.controller.supervisor.q_max_rad;
    assert_eq!(setup.controller, want);
    assert_eq!(*setup.plant.arm.config(), paper::arm_config::<f64>());
    assert_eq!(setup.nominal, paper::nominal_arm::<f64>());
}

#[test]
fn initial_pressures_hold_the_arm_static() {
    // The static balance: at q(0) with u = 0 the joint accelerations vanish.
    use hydro::sim::plant::Plant;
    for s in [Scenario::paper(), Scenario::heavy()] {
        let setup = s.build::<2>().unwrap();
        let dx = setup
            .plant
            .derivative(0.0, &setup.x0, &hydro::core::na::Vector2::zeros());
        assert!(dx.dq.abs().max() < 1e-9, "{}: q̈(0) = {}", s.name(), dx.dq);
        assert_eq!(setup.x0.p2, hydro::core::na::Vector2::new(2e6, 3e6));
    }
}

/// The scenario document's negative result: the paper's gains verbatim on
/// the heavy arm (set H) are far too small at torque level (SPEC.md 2.7a):
/// the loop is unstable and every controller loses the trajectory within
/// a few seconds; PPF-RISE-NN's supervisor latches it safe.
#[test]
fn heavy_arm_with_the_paper_gains_diverges() {
    let light = Scenario::paper();
    let mut s = Scenario::heavy();
    let paper = light.config::<2>().unwrap();
    c2(&mut s).gains = paper.gains;
    c2(&mut s).rbf.gamma = paper.rbf.gamma;
    s.sim_mut().duration_s = 8.0;
    for v in Variant::ALL {
        match run_scenario(&s, v, Method::Rk4, None) {
            Err(StudyError::Simulation(f)) => println!("{}: diverged: {}", v.name(), f.error),
            Ok(r) => {
                let m = &r.output.metrics;
                let worst = m.iter().map(|m| m.max_abs_e).fold(0.0, f64::max);
                let saturated = m.iter().map(|m| m.saturated_s).fold(0.0, f64::max);
                println!(
                    "{}: max|e| {worst:.3} rad, saturated {saturated:.2} s of 8 s",
                    v.name()
                );
                if v == Variant::PpfRiseNn {
                    // It leaves the envelope at once and its supervisor latches
                    // safe (the clamp alone rode the valve limit instead).
                    println!("PPF-RISE-NN latch: {:?}", r.output.latch);
                    assert!(
                        m.iter().any(|j| j.envelope_violations > 0),
                        "PPF-RISE-NN kept the envelope"
                    );
                    // Measured on the physical plant: the repeated-exits
                    // criterion latches joint 1 at 4.64 s (on the ideal
                    // plant, whose negative pressures lent it authority,
                    // the saturation criterion latched joint 2 at 2.28 s).
                    let latch = r.output.latch.as_ref().expect("PPF-RISE-NN latched safe");
                    let at_s = latch.step as f64 * s.sim().ts_s;
                    println!("latched at {at_s:.3} s");
                    assert!(at_s < 7.0, "latched only at {at_s} s");
                } else {
                    assert!(worst > 0.5, "{}: max|e| only {worst} rad", v.name());
                }
            }
            Err(e) => panic!("{e}"),
        }
    }
    // On the ideal plant (8), as before the physical plant: the saturation
    // criterion latches joint 2 at 2.28 s.
    s.set_plant_model(hydro::sim::physics::PlantModel::Ideal);
    s.sim_mut().duration_s = 4.0;
    let r = run_scenario(&s, Variant::PpfRiseNn, Method::Rk4, None).unwrap();
    let latch = r.output.latch.expect("latched on the ideal plant");
    let at_s = latch.step as f64 * s.sim().ts_s;
    println!("ideal plant: latched at {at_s:.3} s ({})", latch.reason);
    assert!(at_s < 3.0, "ideal plant: latched only at {at_s} s");
}

/// Every way a joint count reaches the simulator refuses an unsupported
/// count with the one error of `ScenarioError::unsupported_joints`, naming
/// `arm.link_length_m`. A `Scenario` holds a `Config<N>` of a supported N
/// only, so the count is refused where a scenario is made (text, file,
/// TOML value, `set`) and the entry points that dispatch on it
/// (`run_scenario`, `gains::check_scenario`, `adversarial`, `fault_table`,
/// `long_run`) cannot be handed one.
#[test]
fn unsupported_joint_count_is_one_error_everywhere() {
    let want = ScenarioError::unsupported_joints(4);
    assert_eq!(want.field, "arm.link_length_m");
    assert_eq!(
        want.reason,
        "4 joints: supported joint counts are 1, 2, 3 and 6"
    );
    let mut s = Scenario::paper();
    assert_eq!(s.set("arm.link_length_m", [0.5; 4]), Err(want.clone()));
    assert_eq!(s, Scenario::paper(), "a refused set changed the scenario");
    let mut doc = Scenario::paper().to_value();
    doc["arm"]["link_length_m"] = Scenario::excavator().to_value()["arm"]["mass_kg"].clone();
    let three = Scenario::from_toml_value(doc.clone()).expect_err("3 link lengths, 2 of the rest");
    assert_ne!(three, want, "3 joints is a supported count: {three}");
    let text = Scenario::paper().to_toml().replace(
        "link_length_m = [0.7, 0.55]",
        "link_length_m = [0.5, 0.5, 0.5, 0.5]",
    );
    assert_ne!(text, Scenario::paper().to_toml(), "the edit did not apply");
    assert_eq!(Scenario::from_toml_str(&text).err(), Some(want.clone()));
    let dir = std::env::temp_dir().join(format!("hydro-joints-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("four.toml");
    std::fs::write(&file, &text).unwrap();
    assert_eq!(
        Scenario::from_file(&file).err(),
        Some(want.clone().in_file(file.display().to_string()))
    );
    // A build for a count the scenario does not have names the same key.
    assert_eq!(
        Scenario::paper().build::<3>().unwrap_err().field,
        "arm.link_length_m"
    );
    // Supported counts are exactly the macro's.
    for n in [1, 2, 3, 6] {
        assert_eq!(hydro::sim::with_joints!(n, N => N), Ok(n));
    }
    for n in [0, 4, 5, 7] {
        assert_eq!(
            hydro::sim::with_joints!(n, N => N),
            Err(ScenarioError::unsupported_joints(n))
        );
    }
}
