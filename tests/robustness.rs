//! Short versions of the reliability studies (issue 6, part 4): the
//! hour-long run and the Monte-Carlo study are commands of their own
//! (`hydro long-run`, `hydro study`, results in the README); the test
//! command runs a few seconds of each and checks their bookkeeping.

use hydro::core::Variant;
use hydro::sim::robustness::{long_run, monte_carlo, McConfig};
use hydro::sim::run::Method;
use hydro::sim::scenario::Scenario;
use hydro::sim::study::run_scenario;

#[test]
fn short_long_run_is_finite_and_keeps_the_weights_inside() {
    let r = long_run(&Scenario::paper(), 4.0, 1.0, None).unwrap();
    println!("{}", r.to_text());
    assert!(r.finite, "{:?}", r.failure);
    assert_eq!(r.windows.len(), 4);
    assert_eq!(r.samples, 40_001);
    for (i, w) in r.max_weight_use.iter().enumerate() {
        assert!(*w <= 1.0, "joint {}: weight use {w}", i + 1);
    }
    assert!(r.windows.iter().all(|w| w.safe_commands == 0));
    assert!(r.rise1_drift_per_hour.iter().all(|d| d.is_finite()));
    // The windows see what the whole-run metrics see.
    for i in 0..2 {
        let max_use = r
            .windows
            .iter()
            .map(|w| w.max_envelope_use[i])
            .fold(0.0, f64::max);
        assert!(
            (max_use - r.metrics[i].max_envelope_use).abs() < 1e-12,
            "{max_use} vs {}",
            r.metrics[i].max_envelope_use
        );
    }
}

#[test]
fn short_monte_carlo_runs_and_is_reproducible() {
    let cfg = McConfig {
        runs: 4,
        duration_s: 2.0,
        threads: 2,
        ..McConfig::default()
    };
    let a = monte_carlo(&Scenario::paper(), &cfg, None).unwrap();
    println!("{}", a.to_text());
    assert_eq!(a.runs.len(), 4);
    assert_eq!(a.failed, 0);
    for r in &a.runs {
        let p = &r.perturbation;
        for f in p
            .mass
            .iter()
            .chain(&p.valve_gain)
            .chain([&p.payload, &p.bulk_modulus])
        {
            assert!((0.6..=1.4).contains(f), "factor {f}");
        }
        assert!(r.metrics.iter().all(|m| m.max_abs_u <= 10.0));
    }
    // Seeded: the same runs whatever the thread count.
    let b = monte_carlo(&Scenario::paper(), &McConfig { threads: 1, ..cfg }, None).unwrap();
    assert_eq!(a.runs, b.runs);
}

#[test]
fn monte_carlo_without_noise_or_mismatch_is_the_plain_run() {
    let s = {
        let mut s = Scenario::paper();
        s.sim_mut().duration_s = 1.0;
        s
    };
    let cfg = McConfig {
        runs: 1,
        duration_s: 1.0,
        ts_s: s.sim().ts_s,
        substeps: s.sim().substeps,
        mismatch: 0.0,
        q_step_rad: 0.0,
        p_sigma_pa: 0.0,
        threads: 1,
        ..McConfig::default()
    };
    let mc = monte_carlo(&s, &cfg, None).unwrap();
    let plain = run_scenario(&s, Variant::PpfRiseNn, Method::Rk4, None).unwrap();
    assert_eq!(mc.runs[0].metrics, plain.output.metrics);
}
