//! Closed-loop checks on the shipped scenarios. They gate only on what holds
//! with a wide margin in the scenario document's "What to expect"; the thin
//! claims are measured and reported (`hydro paper`, README), not asserted.
//! Every failure message carries the measured number.

use hydro::core::Variant;
use hydro::sim::metrics::JointMetrics;
use hydro::sim::run::Method;
use hydro::sim::scenario::Scenario;
use hydro::sim::study::{compare, ControllerRun};
use std::sync::OnceLock;

fn runs(which: &str) -> &'static [ControllerRun] {
    static PAPER: OnceLock<Vec<ControllerRun>> = OnceLock::new();
    static HEAVY: OnceLock<Vec<ControllerRun>> = OnceLock::new();
    let (cell, scenario) = match which {
        "paper" => (&PAPER, Scenario::paper()),
        _ => (&HEAVY, Scenario::heavy()),
    };
    cell.get_or_init(|| {
        compare(&scenario, &Variant::ALL, Method::Rk4).expect("shipped scenario runs")
    })
}

fn metrics(which: &str, v: Variant) -> &'static [JointMetrics] {
    &runs(which)
        .iter()
        .find(|r| r.variant == v)
        .expect("variant ran")
        .output
        .metrics
}

#[test]
fn paper_baselines_leave_the_envelope() {
    // Expected: use 6–15× the bound, first exit before 1 s.
    for v in [Variant::RiseNn, Variant::Rise] {
        let m = metrics("paper", v);
        let worst = m.iter().map(|j| j.max_envelope_use).fold(0.0, f64::max);
        assert!(
            m.iter().any(|j| j.envelope_violations > 0),
            "{}: never left the envelope (max use {worst})",
            v.name()
        );
        assert!(
            worst > 3.0,
            "{}: max envelope use {worst}, expected > 3",
            v.name()
        );
    }
}

#[test]
fn ppf_late_rms_is_at_most_half_of_each_baseline() {
    for set in ["paper", "heavy"] {
        let ppf = metrics(set, Variant::PpfRiseNn);
        for v in [Variant::RiseNn, Variant::Rise] {
            for (j, (p, b)) in ppf.iter().zip(metrics(set, v)).enumerate() {
                let ratio = p.rms_e_late / b.rms_e_late;
                assert!(
                    ratio <= 0.5,
                    "{set}, joint {}: late RMS e of PPF-RISE-NN {:.3e} is {ratio:.3} of {}'s {:.3e}",
                    j + 1,
                    p.rms_e_late,
                    v.name(),
                    b.rms_e_late
                );
            }
        }
    }
}

#[test]
fn heavy_ppf_keeps_the_envelope() {
    // Expected: max use 0.45 / 0.71.
    for (j, m) in metrics("heavy", Variant::PpfRiseNn).iter().enumerate() {
        assert_eq!(
            m.envelope_violations,
            0,
            "joint {}: {} samples outside, first at {:?} s",
            j + 1,
            m.envelope_violations,
            m.first_violation_s
        );
        assert!(
            m.max_envelope_use < 0.9,
            "joint {}: max use {}",
            j + 1,
            m.max_envelope_use
        );
    }
}

#[test]
fn no_run_saturates_and_rho_z1_stay_finite() {
    for set in ["paper", "heavy"] {
        for r in runs(set) {
            for (j, m) in r.output.metrics.iter().enumerate() {
                assert_eq!(
                    m.saturated_s,
                    0.0,
                    "{set} {} joint {}: saturated {} s (max|u| {})",
                    r.variant.name(),
                    j + 1,
                    m.saturated_s,
                    m.max_abs_u
                );
                assert!(
                    m.max_rho.is_finite() && m.max_abs_z1.is_finite(),
                    "{set} {}: ρ {} z1 {}",
                    r.variant.name(),
                    m.max_rho,
                    m.max_abs_z1
                );
            }
            let rec = &r.output.recording;
            assert!(rec
                .rho
                .iter()
                .chain(&rec.z1)
                .chain(&rec.u)
                .all(|x| x.is_finite()));
        }
    }
}

/// The numbers of the scenario document's independent implementation, to
/// the few per cent it asks for (late max|e| and late RMS e per joint). A
/// difference larger than 10 % would point at a bug in one of the two.
#[test]
fn agrees_with_the_scenario_documents_table() {
    #[rustfmt::skip]
    let table: [(&str, Variant, [f64; 2], [f64; 2]); 6] = [
        ("paper", Variant::PpfRiseNn, [9.6e-3, 7.5e-3], [6.0e-3, 3.6e-3]),
        ("paper", Variant::RiseNn,    [0.135, 0.061],   [0.051, 0.036]),
        ("paper", Variant::Rise,      [0.152, 0.066],   [0.055, 0.035]),
        ("heavy", Variant::PpfRiseNn, [1.3e-3, 1.5e-3], [3.4e-4, 4.8e-4]),
        ("heavy", Variant::RiseNn,    [7.8e-3, 4.3e-3], [3.4e-3, 1.4e-3]),
        ("heavy", Variant::Rise,      [9.0e-3, 4.3e-3], [3.6e-3, 1.3e-3]),
    ];
    for (set, v, max_late, rms_late) in table {
        for (j, m) in metrics(set, v).iter().enumerate() {
            let d_max = (m.max_abs_e_late / max_late[j] - 1.0).abs();
            let d_rms = (m.rms_e_late / rms_late[j] - 1.0).abs();
            assert!(
                d_max < 0.1,
                "{set} {} joint {}: late max|e| {:.4e} vs {:.4e}",
                v.name(),
                j + 1,
                m.max_abs_e_late,
                max_late[j]
            );
            assert!(
                d_rms < 0.1,
                "{set} {} joint {}: late RMS e {:.4e} vs {:.4e}",
                v.name(),
                j + 1,
                m.rms_e_late,
                rms_late[j]
            );
        }
    }
}

fn late_max(s: &Scenario, v: Variant, method: Method) -> Vec<f64> {
    let r = hydro::sim::study::run_scenario(s, v, method, None).expect("runs");
    r.output.metrics.iter().map(|m| m.max_abs_e_late).collect()
}

#[test]
fn default_sampling_is_converged() {
    // Halving Ts and dt together changes late max|e| by < 5 % (SPEC: required).
    let base = Scenario::paper();
    let mut fine = base.clone();
    fine.sim.ts_s /= 2.0;
    fine.sim.record_every *= 2;
    for v in Variant::ALL {
        let (a, b) = (
            late_max(&base, v, Method::Rk4),
            late_max(&fine, v, Method::Rk4),
        );
        for j in 0..2 {
            let change = (a[j] / b[j] - 1.0).abs();
            println!(
                "{} joint {}: late max|e| {:.5e} at Ts, {:.5e} at Ts/2: {:.2} %",
                v.name(),
                j + 1,
                a[j],
                b[j],
                100.0 * change
            );
            assert!(
                change < 0.05,
                "{} joint {}: {:.2} % change",
                v.name(),
                j + 1,
                100.0 * change
            );
        }
    }
}

#[test]
fn fixed_step_agrees_with_adaptive_reference() {
    // Same sampled controller; the plant integrated by RK4 at dt = Ts against
    // Dormand–Prince 5(4) at rtol 1e-10 between the same samples.
    let s = Scenario::paper();
    for v in Variant::ALL {
        let rk = hydro::sim::study::run_scenario(&s, v, Method::Rk4, None).unwrap();
        let dp =
            hydro::sim::study::run_scenario(&s, v, Method::DormandPrince { rtol: 1e-10 }, None)
                .unwrap();
        let (a, b) = (&rk.output.recording.q, &dp.output.recording.q);
        let worst = a
            .iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        println!(
            "{}: max |q_rk4 − q_dp5| = {worst:.3e} rad over 20 s ({} accepted adaptive steps)",
            v.name(),
            dp.output.adaptive.accepted
        );
        assert!(
            worst < 1e-6,
            "{}: fixed-step and adaptive runs differ by {worst:e} rad",
            v.name()
        );
    }
}

/// The n = 3 scenario is physical in closed loop: pressures inside
/// [P_r, P_s], pistons inside their strokes (positive chamber volumes,
/// x_a ≥ 0), no saturation, for all three controllers.
#[test]
fn excavator_scenario_is_physical() {
    let s = Scenario::excavator();
    let setup = s.build::<3>().unwrap();
    let h = &setup.plant.hydraulics;
    let (pr, ps) = (h.supply.return_pressure_pa, h.supply.supply_pressure_pa);
    for r in compare(&s, &Variant::ALL, Method::Rk4).unwrap() {
        for (j, m) in r.output.metrics.iter().enumerate() {
            assert!(
                m.p_min_pa >= pr && m.p_max_pa <= ps,
                "{} joint {}: pressures {:.3e}..{:.3e} Pa",
                r.variant.name(),
                j + 1,
                m.p_min_pa,
                m.p_max_pa
            );
            assert_eq!(
                m.saturated_s,
                0.0,
                "{} joint {}: saturated",
                r.variant.name(),
                j + 1
            );
        }
        let rec = &r.output.recording;
        for row in rec.q.chunks(3) {
            let q = hydro::core::na::Vector3::from_column_slice(row);
            let (v1, v2) = h.chamber_volumes(&q);
            for (i, joint) in h.joints.iter().enumerate() {
                let xa = joint.actuator.displacement(q[i]);
                assert!(
                    xa >= 0.0 && v1[i] > 0.0 && v2[i] > 0.0,
                    "{} joint {}: x_a {xa}, V {} {}",
                    r.variant.name(),
                    i + 1,
                    v1[i],
                    v2[i]
                );
            }
        }
        println!(
            "{}: late RMS e {:?}, max envelope use {:?}",
            r.variant.name(),
            r.output
                .metrics
                .iter()
                .map(|m| m.rms_e_late)
                .collect::<Vec<_>>(),
            r.output
                .metrics
                .iter()
                .map(|m| m.max_envelope_use)
                .collect::<Vec<_>>()
        );
    }
}
