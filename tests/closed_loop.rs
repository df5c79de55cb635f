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

/// The three controllers on a shipped scenario (`paper`, `heavy`), with its
/// own acceleration estimator or, after a slash, another one
/// (`paper/nominal`).
fn runs(which: &str) -> &'static [ControllerRun] {
    type Cache = std::sync::Mutex<Vec<(String, &'static [ControllerRun])>>;
    static CACHE: OnceLock<Cache> = OnceLock::new();
    let cache = CACHE.get_or_init(Default::default);
    if let Some((_, r)) = cache.lock().unwrap().iter().find(|(k, _)| k == which) {
        return r;
    }
    let (name, estimator) = which.split_once('/').unwrap_or((which, ""));
    let mut scenario = match name {
        "paper" => Scenario::paper(),
        "heavy" => Scenario::heavy(),
        _ => Scenario::excavator(),
    };
    if !estimator.is_empty() {
        scenario
            .set_estimator(estimator)
            .expect("a name of scenario::ESTIMATORS");
    }
    let r: &'static [ControllerRun] = Box::leak(
        compare(&scenario, &Variant::ALL, Method::Rk4)
            .expect("shipped scenario runs")
            .into_boxed_slice(),
    );
    cache.lock().unwrap().push((which.to_string(), r));
    r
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
    // Expected with the default (observer) estimator: use 3.2–3.7× the
    // bound, first exit after 1.5–2.5 s (with the nominal estimator, as
    // published before: 6–15×, before 1 s).
    for v in [Variant::RiseNn, Variant::Rise] {
        let m = metrics("paper", v);
        let worst = m.iter().map(|j| j.max_envelope_use).fold(0.0, f64::max);
        assert!(
            m.iter().any(|j| j.envelope_violations > 0),
            "{}: never left the envelope (max use {worst})",
            v.name()
        );
        assert!(
            worst > 2.5,
            "{}: max envelope use {worst}, expected > 2.5",
            v.name()
        );
    }
}

/// PPF-RISE-NN's late RMS error against each baseline's: at most half on
/// set L (measured 0.09–0.21) and on joint 1 of set H (0.09–0.10); on
/// joint 2 of set H, where the baselines gain most from the observer, it is
/// 0.49 / 0.63 of RISE-NN's / RISE's (0.34 / 0.36 with the nominal
/// estimator), gated at 0.8.
#[test]
fn ppf_late_rms_is_below_each_baseline() {
    for set in ["paper", "heavy"] {
        let ppf = metrics(set, Variant::PpfRiseNn);
        for v in [Variant::RiseNn, Variant::Rise] {
            for (j, (p, b)) in ppf.iter().zip(metrics(set, v)).enumerate() {
                let ratio = p.rms_e_late / b.rms_e_late;
                let bound = if set == "heavy" && j == 1 { 0.8 } else { 0.5 };
                assert!(
                    ratio <= bound,
                    "{set}, joint {}: late RMS e of PPF-RISE-NN {:.3e} is {ratio:.3} of {}'s {:.3e} (bound {bound})",
                    j + 1,
                    p.rms_e_late,
                    v.name(),
                    b.rms_e_late
                );
            }
        }
    }
}

/// With the plant's true q̈ in α̇2 (the oracle, SPEC.md 2.6), set L gives
/// what two independent implementations found: late RMS e 4.83e-3 /
/// 1.55e-3 rad, max envelope use 0.71 / 0.71, RMS(Δ̂d − Δd)/RMS(Δd) 0.24 /
/// 0.14, within 5 % (measured: 0.0–2.9 %).
#[test]
fn the_oracle_reproduces_the_independent_implementations() {
    let m = metrics("paper/oracle", Variant::PpfRiseNn);
    let want = [([4.83e-3, 1.55e-3], [0.71, 0.71], [0.24, 0.14])];
    let (rms, usage, ratio) = want[0];
    for (j, m) in m.iter().enumerate() {
        let nn = m.nn_rms_err.unwrap() / m.delta_rms;
        for (name, have, want) in [
            ("late RMS e", m.rms_e_late, rms[j]),
            ("max use", m.max_envelope_use, usage[j]),
            ("Δ̂d ratio", nn, ratio[j]),
        ] {
            let rel = (have / want - 1.0).abs();
            assert!(
                rel < 0.05,
                "joint {}: {name} {have:.4e} vs {want:.4e} ({:.1} %)",
                j + 1,
                100.0 * rel
            );
        }
        assert_eq!(m.alpha2_dot_err_rms, 0.0, "the oracle's α̇2 is the true one");
    }
}

/// The default estimator (the observer) against the oracle and the nominal
/// model, PPF-RISE-NN on all three shipped scenarios: within 1.5× of the
/// oracle's late RMS error (measured: at most 1.005×) and within 0.1 of its
/// max envelope use (at most 0.03); max use never above the nominal
/// model's; late RMS error not above the nominal model's except where the
/// oracle's is above it too (joint 2 of set H: +8.6 %, the oracle +8.5 %:
/// there the nominal model's error in α̇2 happens to help); on set L max use
/// ≤ 0.8 (0.72) and claim 4's ratio ≤ 0.5 (0.24 / 0.15) on both joints.
#[test]
fn the_default_estimator_comes_close_to_the_oracle() {
    for set in ["paper", "heavy", "excavator"] {
        let default = metrics(set, Variant::PpfRiseNn);
        let oracle = metrics(&format!("{set}/oracle"), Variant::PpfRiseNn);
        let nominal = metrics(&format!("{set}/nominal"), Variant::PpfRiseNn);
        for (j, ((d, o), n)) in default.iter().zip(oracle).zip(nominal).enumerate() {
            let at = format!("{set} joint {}", j + 1);
            assert!(
                d.rms_e_late <= 1.5 * o.rms_e_late,
                "{at}: {:.3e} vs oracle {:.3e}",
                d.rms_e_late,
                o.rms_e_late
            );
            assert!(
                d.max_envelope_use <= o.max_envelope_use + 0.1,
                "{at}: use {} vs oracle {}",
                d.max_envelope_use,
                o.max_envelope_use
            );
            assert!(
                d.rms_e_late <= n.rms_e_late || o.rms_e_late > n.rms_e_late,
                "{at}: {:.3e} vs nominal {:.3e} (oracle {:.3e})",
                d.rms_e_late,
                n.rms_e_late,
                o.rms_e_late
            );
            assert!(
                d.max_envelope_use <= n.max_envelope_use,
                "{at}: use {} vs nominal {}",
                d.max_envelope_use,
                n.max_envelope_use
            );
            assert!(
                d.alpha2_dot_err_rms < 0.05 * n.alpha2_dot_err_rms,
                "{at}: α̇2 error {} vs nominal {}",
                d.alpha2_dot_err_rms,
                n.alpha2_dot_err_rms
            );
            if set == "paper" {
                let ratio = d.nn_rms_err.unwrap() / d.delta_rms;
                assert!(
                    d.max_envelope_use <= 0.8 && ratio <= 0.5,
                    "{at}: use {}, Δ̂d ratio {ratio}",
                    d.max_envelope_use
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
            assert!(rec["rho"]
                .iter()
                .chain(&rec["z1"])
                .chain(&rec["u"])
                .all(|x| x.is_finite()));
        }
    }
}

/// The numbers of the scenario document's independent implementation, to
/// the few per cent it asks for (late max|e| and late RMS e per joint). A
/// difference larger than 10 % would point at a bug in one of the two. That
/// implementation used the nominal-model acceleration in α̇2, so this runs
/// the `nominal` estimator.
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
        for (j, m) in metrics(&format!("{set}/nominal"), v).iter().enumerate() {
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
    fine.sim_mut().ts_s /= 2.0;
    fine.sim_mut().record_every *= 2;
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
        let (a, b) = (&rk.output.recording["q"], &dp.output.recording["q"]);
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
        for row in rec["q"].chunks(3) {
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
