//! Runs of scenarios with the paper's controllers, and the three-controller
//! comparison of Section V with its `metrics.json`.

use crate::run::{simulate, Method, Progress, RunOutput, SimFailure};
use crate::scenario::{Scenario, ScenarioError, Setup};
use hydro_core::Variant;
use serde_json::json;
use std::time::Instant;

/// Why a study could not run.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// The scenario is invalid.
    #[error("{0}")]
    Scenario(#[from] ScenarioError),
    /// The simulation failed (the partial run is inside).
    #[error("{0}")]
    Simulation(Box<SimFailure>),
}

/// One controller's run.
#[derive(Debug, Clone)]
pub struct ControllerRun {
    /// Which controller.
    pub variant: Variant,
    /// Its recording and metrics.
    pub output: RunOutput,
    /// Wall-clock time of the simulation alone (s).
    pub wall_s: f64,
}

/// Runs `variant` on a validated setup.
///
/// # Errors
/// The failure of the run, with its partial record.
pub fn run_setup<const N: usize>(
    setup: &Setup<N>,
    variant: Variant,
    method: Method,
    progress: Progress<'_>,
) -> Result<ControllerRun, Box<SimFailure>> {
    let (controller, envelope) = setup.controller_and_envelope(variant);
    let l = setup.closed_loop(&envelope, method);
    let start = Instant::now();
    let output = simulate(&l, &controller, progress)?;
    Ok(ControllerRun {
        variant,
        output,
        wall_s: start.elapsed().as_secs_f64(),
    })
}

/// Runs one controller on a scenario (any supported joint count).
///
/// # Errors
/// [`StudyError`] if the scenario is invalid or the run fails.
pub fn run_scenario(
    scenario: &Scenario,
    variant: Variant,
    method: Method,
    progress: Progress<'_>,
) -> Result<ControllerRun, StudyError> {
    crate::with_joints!(scenario.joints(), N => {
        run_setup(&scenario.build::<N>()?, variant, method, progress).map_err(StudyError::Simulation)
    })?
}

/// Runs several controllers on one scenario, one thread each
/// ([`crate::batch::map`]).
///
/// # Errors
/// The first failing run's error.
pub fn compare(
    scenario: &Scenario,
    variants: &[Variant],
    method: Method,
) -> Result<Vec<ControllerRun>, StudyError> {
    scenario.validate()?;
    crate::batch::map(variants.len(), variants.len(), |i| {
        run_scenario(scenario, variants[i], method, None)
    })
    .into_iter()
    .collect()
}

/// The `metrics.json` document for a set of runs:
/// `{"scenario": name, "controllers": {name: {"joints": [...], "latch": null | {...}, "wall_s": ...}}, "claims": {...}}`
/// (`claims` only when all three controllers ran; see [`claims_json`]).
pub fn metrics_json(scenario: &Scenario, runs: &[ControllerRun]) -> serde_json::Value {
    let controllers: serde_json::Map<String, serde_json::Value> = runs
        .iter()
        .map(|r| {
            (
                r.variant.name().to_string(),
                controller_json(&r.output, r.wall_s),
            )
        })
        .collect();
    let plant = scenario.plant_model().name();
    let mut doc =
        json!({ "scenario": scenario.name(), "plant": plant, "controllers": controllers });
    let claims = claims_json(runs);
    if !claims.is_null() {
        doc["claims"] = claims;
    }
    doc
}

/// One controller's entry of `metrics.json`:
/// `{"joints": [...], "latch": null | {...}, "at_limits": bool, "wall_s": ...}`.
pub fn controller_json(output: &RunOutput, wall_s: f64) -> serde_json::Value {
    json!({
        "joints": output.metrics,
        "latch": output.latch,
        "at_limits": output.metrics.iter().any(crate::metrics::JointMetrics::at_limits),
        "wall_s": wall_s,
    })
}

/// The paper's claims (SPEC.md section 3) measured on a three-controller
/// comparison, each with whether it holds, the criterion and its margin.
///
/// Criteria (decided here, since the paper states the claims in words):
/// 1. PPF-RISE-NN keeps the envelope: no sample outside; margin 1 − max use.
/// 2. RISE and RISE-NN leave it: both have samples outside; margin max use − 1
///    (the smaller of the two). 2b. RISE-NN tracks better than RISE: the
///    summed late RMS error ratio RISE-NN / RISE < 1; margin 1 − ratio.
/// 3. Asymptotic convergence of PPF-RISE-NN: the RMS error of the last
///    quarter is at most half that of the third quarter on every joint;
///    margin 0.5 − worst ratio.
/// 4. Δ̂d follows Δd (PPF-RISE-NN): RMS(Δ̂d − Δd) ≤ 0.5 RMS(Δd) on every
///    joint; margin 0.5 − worst ratio.
/// 5. Inputs bounded and smooth: no saturation for any controller; the
///    largest per-sample change of u is reported.
/// 6. ρ and z1 of PPF-RISE-NN bounded: finite maxima, reported.
///
/// Also the late-RMS advantage of PPF-RISE-NN over each baseline.
pub fn claims_json(runs: &[ControllerRun]) -> serde_json::Value {
    let get = |v: Variant| {
        runs.iter()
            .find(|r| r.variant == v)
            .map(|r| &r.output.metrics)
    };
    let (Some(ppf), Some(nn), Some(rise)) = (
        get(Variant::PpfRiseNn),
        get(Variant::RiseNn),
        get(Variant::Rise),
    ) else {
        return json!(null);
    };
    let max_use = |m: &[crate::metrics::JointMetrics]| {
        m.iter().map(|j| j.max_envelope_use).fold(0.0, f64::max)
    };
    let violations =
        |m: &[crate::metrics::JointMetrics]| m.iter().map(|j| j.envelope_violations).sum::<u64>();
    let sum_rms = |m: &[crate::metrics::JointMetrics]| m.iter().map(|j| j.rms_e_late).sum::<f64>();
    let conv: Vec<f64> = ppf.iter().map(|j| j.rms_e_q4 / j.rms_e_q3).collect();
    let conv_worst = conv.iter().copied().fold(0.0, f64::max);
    let nn_ratio: Vec<f64> = ppf
        .iter()
        .map(|j| j.nn_rms_err.unwrap_or(f64::NAN) / j.delta_rms)
        .collect();
    let nn_worst = nn_ratio.iter().copied().fold(0.0, f64::max);
    let ratio_nn_rise = sum_rms(nn) / sum_rms(rise);
    let baseline_leave_margin = (max_use(nn) - 1.0).min(max_use(rise) - 1.0);
    let saturated: f64 = runs
        .iter()
        .flat_map(|r| r.output.metrics.iter().map(|j| j.saturated_s))
        .sum();
    let advantage = |b: &[crate::metrics::JointMetrics]| -> Vec<f64> {
        b.iter()
            .zip(ppf)
            .map(|(bj, pj)| bj.rms_e_late / pj.rms_e_late)
            .collect()
    };
    json!({
        "1_ppf_keeps_envelope": {
            "holds": violations(ppf) == 0,
            "criterion": "no sample of PPF-RISE-NN outside -delta mu < e < delta_bar mu",
            "max_envelope_use": ppf.iter().map(|j| j.max_envelope_use).collect::<Vec<_>>(),
            "margin": 1.0 - max_use(ppf),
        },
        "2_baselines_leave_envelope": {
            "holds": violations(nn) > 0 && violations(rise) > 0,
            "criterion": "RISE-NN and RISE both have samples outside the envelope",
            "first_violation_s": { "rise-nn": nn.iter().map(|j| j.first_violation_s).collect::<Vec<_>>(), "rise": rise.iter().map(|j| j.first_violation_s).collect::<Vec<_>>() },
            "margin": baseline_leave_margin,
        },
        "2b_rise_nn_beats_rise": {
            "holds": ratio_nn_rise < 1.0,
            "criterion": "sum over joints of late RMS e: RISE-NN / RISE < 1",
            "ratio": ratio_nn_rise,
            "margin": 1.0 - ratio_nn_rise,
        },
        "3_asymptotic_convergence": {
            "holds": conv_worst <= 0.5,
            "criterion": "PPF-RISE-NN: RMS e on [3T/4, T] at most half of RMS e on [T/2, 3T/4], every joint",
            "ratio_q4_over_q3": conv,
            "margin": 0.5 - conv_worst,
        },
        "4_nn_follows_uncertainty": {
            "holds": nn_worst <= 0.5,
            "criterion": "PPF-RISE-NN: RMS(delta_hat - delta) <= 0.5 RMS(delta) on [T/2, T], every joint",
            "ratio": nn_ratio,
            "margin": 0.5 - nn_worst,
        },
        "5_inputs_bounded_smooth": {
            "holds": saturated == 0.0,
            "criterion": "no controller saturates the valve",
            "max_abs_u": runs.iter().map(|r| (r.variant.name(), r.output.metrics.iter().map(|j| j.max_abs_u).collect::<Vec<_>>())).collect::<std::collections::BTreeMap<_, _>>(),
            "max_du_per_sample": runs.iter().map(|r| (r.variant.name(), r.output.metrics.iter().map(|j| j.max_du).collect::<Vec<_>>())).collect::<std::collections::BTreeMap<_, _>>(),
            "saturated_s": saturated,
        },
        "6_rho_z1_bounded": {
            "holds": ppf.iter().all(|j| j.max_rho.is_finite() && j.max_abs_z1.is_finite()),
            "criterion": "PPF-RISE-NN: max rho and max |z1| finite",
            "max_rho": ppf.iter().map(|j| j.max_rho).collect::<Vec<_>>(),
            "max_abs_z1": ppf.iter().map(|j| j.max_abs_z1).collect::<Vec<_>>(),
        },
        "ppf_late_rms_advantage": {
            "over_rise_nn": advantage(nn),
            "over_rise": advantage(rise),
        },
    })
}
