//! Closed-loop fault injection and the edge-safety parts (issues 6 and 11)
//! on the shipped scenarios. What is asserted holds with a margin; the
//! numbers of the full fault table (14 fault times, `hydro faults`) are in
//! the README's Reliability section and `docs/edge-safety.md`.

use hydro::core::Variant;
use hydro::sim::faults::{fault_table_setup, standard_faults};
use hydro::sim::physics::PlantModel;
use hydro::sim::robustness::{monte_carlo_run, McConfig};
use hydro::sim::run::{simulate, Method};
use hydro::sim::scenario::Scenario;

/// Every standard fault at t = 4 s on the paper scenario: the command stays
/// within ±10 V and the plant finite; the flags say what happened; every
/// fault within the actuators' authority is recovered from within 1 s of
/// its end (measured at most 0.68 s on the physical plant, 0.24 s on the
/// ideal one), without a latch. The 600 N·m pulse on joint 2 (beyond its
/// 350 N·m authority) pushes the joint out of its range: on the physical
/// plant, whose chambers cavitate instead of pulling back with negative
/// pressure, the supervisor latches `joint-range` (the stop it ends on:
/// `tests/physics.rs`); on the ideal plant (8) the joint comes back inside
/// 1.37 s after the pulse without a latch (asserted: within 2 s), as
/// before the physical plant.
#[test]
fn faults_at_4_s() {
    for model in [PlantModel::Physical, PlantModel::Ideal] {
        let mut s = Scenario::paper();
        s.set_plant_model(model);
        faults_at_4_s_on(&s, model == PlantModel::Ideal);
    }
}

fn faults_at_4_s_on(scenario: &Scenario, ideal: bool) {
    let setup = scenario.build::<2>().unwrap();
    let cases = standard_faults();
    let report = fault_table_setup("paper", &setup, &cases, &[4.0], 5.0, 2);
    println!("{}", hydro::sim::faults::FaultReport::to_text(&report));
    for row in &report.rows {
        let o = &row.runs[0];
        let name = row.case.name;
        assert!(o.failure.is_none(), "{name}: {:?}", o.failure);
        assert!(o.max_abs_u <= 10.0, "{name}: max|u| {}", o.max_abs_u);
        let flagged = |f: &str| o.flags_during.iter().any(|x| x == f);
        let expected = if name.contains("NaN") || name.contains("inf") {
            "nonfinite_input"
        } else if name.contains("1e300") {
            "implausible_input"
        } else if name.contains("+12 MPa") {
            "pressure_out_of_range"
        } else if name.contains("600") {
            "phi1_floored"
        } else if name.contains("5e-324") || name.contains("high") {
            "envelope_violated"
        } else {
            ""
        };
        assert!(
            expected.is_empty() || flagged(expected),
            "{name}: flags {:?}",
            o.flags_during
        );
        if name.contains("600") && ideal {
            assert!(o.latch.is_none(), "{name}: latched {:?}", o.latch);
            let back = o.last_outside_s.expect("it left the envelope") - o.end_s;
            assert!(back < 2.0, "{name}: back inside {back} s after the pulse");
            continue;
        }
        if name.contains("600") {
            let latch = o.latch.as_ref().expect("the 600 N·m pulse latches");
            assert_eq!(
                (latch.reason.as_str(), latch.joint),
                ("joint-range", 2),
                "{name}"
            );
            continue;
        }
        assert!(o.latch.is_none(), "{name}: latched {:?}", o.latch);
        let rec = o
            .recovery_s
            .unwrap_or_else(|| panic!("{name}: not recovered: {o:?}"));
        assert!(rec < 1.0, "{name}: recovered after {rec} s");
    }
}

/// A run that stays inside the relaxed barrier's threshold and never
/// saturates is the paper's law bit for bit: the 20 s paper and heavy
/// scenarios with the edge parts (relaxed barrier, back-calculation,
/// supervisor) and with SPEC.md 2.6's clamp alone give the same record,
/// metrics and final state.
#[test]
fn edge_parts_change_nothing_inside_the_threshold() {
    for scenario in [Scenario::paper(), Scenario::heavy()] {
        let runs: Vec<_> = [false, true]
            .into_iter()
            .map(|clamp| {
                let mut s = scenario.clone();
                if clamp {
                    s.set_clamp_alone();
                }
                s.sim_mut().record_every = 1;
                let setup = s.build::<2>().unwrap();
                let (ctrl, envelope) = setup.controller_and_envelope(Variant::PpfRiseNn);
                let l = setup.closed_loop(&envelope, Method::Rk4);
                simulate(&l, &ctrl, None).expect("shipped scenario runs")
            })
            .collect();
        let (edge, clamp) = (&runs[0], &runs[1]);
        let name = scenario.name();
        assert!(
            edge.metrics.iter().all(|m| m.max_envelope_use
                < 1.0 - hydro::core::ppc::RELAXED_MARGIN
                && m.saturated_s == 0.0),
            "{name}: the run left the threshold or saturated, the comparison means nothing"
        );
        assert!(edge.latch.is_none());
        assert_eq!(
            edge.recording, clamp.recording,
            "{name}: a recorded signal differs"
        );
        assert_eq!(edge.metrics, clamp.metrics, "{name}: metrics differ");
        assert!(
            edge.final_state
                .iter()
                .zip(&clamp.final_state)
                .all(|(a, b)| a.to_bits() == b.to_bits()),
            "{name}: final state differs"
        );
    }
}

/// The runaway of the reliability review, replayed: heavy_2dof, T_s = 1 ms,
/// ±40 % mismatch, `hydro study` seed 1, run 81. It was found with the
/// envelope restart policy (since removed) and the nominal-model α̇2: the
/// joints ran to 2.4 and 21.7 rad. Now, with either estimator, it does not
/// run away, and it is not stopped where the clamp alone would have done
/// well: it either latches safe where the clamp alone also ends outside the
/// envelope, or tracks no worse than the clamp. Measured: both latch
/// (stuck, at 2.8 s with the observer, 5.4 s with the nominal estimate);
/// the clamp alone ends at 0.073 / 0.068 rad, 7× the late envelope.
#[test]
fn the_runaway_ends_tracking_or_latched_safe() {
    let cfg = McConfig {
        runs: 1,
        seed: 1,
        ..McConfig::default()
    };
    let run = |estimator: &str, clamp: bool| {
        let mut s = Scenario::heavy();
        s.set_estimator(estimator).unwrap();
        if clamp {
            s.set_clamp_alone();
        }
        let setup = s.build::<2>().unwrap();
        let envelope = setup.controller.ppf.mu_inf * setup.controller.ppf.delta_up[0];
        (monte_carlo_run(&setup, &cfg, 81), envelope)
    };
    let (clamp, envelope) = run("nominal", true);
    let late = |r: &hydro::sim::robustness::McRun| r.late_max_abs_e;
    println!(
        "clamp alone: late max|e| {:.4}, runaway {}",
        late(&clamp),
        clamp.runaway
    );
    assert!(!clamp.runaway);
    for estimator in ["nominal", "observer"] {
        let (r, _) = run(estimator, false);
        println!(
            "{}: late max|e| {:.4}, latch {:?}, runaway {}",
            estimator,
            late(&r),
            r.latch,
            r.runaway
        );
        assert!(!r.runaway, "{estimator}: ran away");
        if r.latch.is_some() {
            assert!(
                late(&clamp) > 2.0 * envelope,
                "latched although the clamp alone ends at {}",
                late(&clamp)
            );
        } else {
            assert!(
                late(&r) <= 1.1 * late(&clamp) + 1e-3,
                "worse than the clamp: {}",
                late(&r)
            );
        }
    }
}

/// The starts near the envelope's edge. The arm starts at rest while the
/// reference moves (q̇d(0) = 0.48 / 0.40 rad/s), so an error below the
/// reference first grows whatever the controller does: with the valve fully
/// open in the right direction from t = 0 (`max_effort`) joint 1 still
/// reaches 1.001 of the initial bound δ μ0 from 99 % and 1.011 from 99.9 %.
/// "No excursion beyond the initial bound" is therefore physically
/// impossible there. Measured (joint 1 below its reference, the worst): at
/// most 0.659 of the bound from 50 %, 1.0000 from 90 % (at the bound to four digits;
/// 0.9994 on the ideal plant), 1.084 from 99 % and 1.093 from 99.9 % (the clamp alone: 1.003,
/// 1.010; joint 2: 1.019, 1.028 where the valve could keep 0.994, 1.003).
/// Asserted: within the bound from 50 %, within 1.05 of it from 90 %, 1.15
/// from 99 % and 99.9 %, never a latch. The first version swung to 0.73 rad
/// from 99.9 %.
#[test]
fn no_start_inside_the_envelope_swings_out() {
    let base = Scenario::paper();
    let bound = 0.2 * 0.8;
    let mut worst: f64 = 0.0;
    for joint in 0..2 {
        for share in [0.5, 0.9, 0.99, 0.999] {
            for sign in [-1.0, 1.0] {
                let mut s = base.clone();
                s.sim_mut().duration_s = 3.0;
                let qd0 = [1.0, 0.2][joint];
                // The other joint starts on its reference.
                let c = s.config_mut::<2>().unwrap();
                c.initial.q_rad = [1.0, 0.2].into();
                c.initial.q_rad[joint] = qd0 + sign * share * bound;
                let Ok(setup) = s.build::<2>() else {
                    // A start that leaves the joint range or the static
                    // balance's pressure range is not a valid scenario.
                    continue;
                };
                let (ctrl, envelope) = setup.controller_and_envelope(Variant::PpfRiseNn);
                let l = setup.closed_loop(&envelope, Method::Rk4);
                let out = simulate(&l, &ctrl, None).expect("runs");
                let use_ = out.metrics[joint].max_abs_e / bound;
                let limit = max_effort(&s, joint, -sign) / bound;
                println!(
                    "joint {} at {share} × {sign}: max|e| {use_:.4} of the bound (max effort: {limit:.4}), latch {:?}",
                    joint + 1,
                    out.latch
                );
                worst = worst.max(use_);
                assert!(
                    out.latch.is_none(),
                    "latched from a start inside the envelope"
                );
                let allowed = match share {
                    s if s <= 0.5 => 1.0,
                    s if s <= 0.9 => 1.05,
                    _ => 1.15,
                };
                assert!(
                    use_ <= allowed,
                    "joint {} at {share}: {use_} of the bound",
                    joint + 1
                );
                if joint == 0 && sign < 0.0 && share == 0.999 {
                    assert!(limit > 1.005, "max effort keeps it inside: {limit}");
                }
            }
        }
    }
    println!("worst: {worst:.4} of the initial bound");
}

/// The largest |e| of `joint` over the first 50 ms with its valve fully
/// open in direction `dir` from t = 0 (the other joint under control): what
/// the actuator allows at best.
fn max_effort(s: &Scenario, joint: usize, dir: f64) -> f64 {
    use hydro::core::na::SVector;
    use hydro::sim::run::{simulate_with, Hooks};
    struct Open(usize, f64);
    impl<S> Hooks<S, 2> for Open {
        fn actuate(&mut self, _k: u64, _t: f64, u: &mut SVector<f64, 2>) {
            u[self.0] = self.1;
        }
    }
    let mut s = s.clone();
    s.sim_mut().duration_s = 0.05;
    let setup = s.build::<2>().expect("valid");
    let (ctrl, envelope) = setup.controller_and_envelope(Variant::PpfRiseNn);
    let l = setup.closed_loop(&envelope, Method::Rk4);
    let limit = setup.controller.valve_limit_v[joint];
    let out = simulate_with(&l, &ctrl, &mut Open(joint, dir * limit), None).expect("runs");
    out.metrics[joint].max_abs_e
}
