//! Runs of scenarios with the paper's controllers, and the three-controller
//! comparison of Section V with its `metrics.json`.

use crate::run::{simulate, Loop, Method, RunOutput, SimFailure};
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
    progress: Option<&mut dyn FnMut(f64)>,
) -> Result<ControllerRun, Box<SimFailure>> {
    let cfg = setup.controller.with_variant(variant);
    // The scenario was validated when the setup was built, so these cannot fail;
    // the envelope is the scenario's PPF for every controller.
    let controller = cfg.build(setup.nominal).unwrap_or_else(|e| unreachable!("validated setup: {e}"));
    let envelope = setup.controller.ppf.build().unwrap_or_else(|e| unreachable!("validated setup: {e}"));
    let l = Loop {
        plant: &setup.plant,
        nominal: &setup.nominal,
        trajectory: &setup.trajectory,
        envelope: &envelope,
        x0: setup.x0,
        sim: setup.sim,
        method,
        has_network: variant != Variant::Rise,
    };
    let start = Instant::now();
    let output = simulate(&l, &controller, progress)?;
    Ok(ControllerRun { variant, output, wall_s: start.elapsed().as_secs_f64() })
}

/// Runs one controller on a scenario (any supported joint count).
///
/// # Errors
/// [`StudyError`] if the scenario is invalid or the run fails.
pub fn run_scenario(
    scenario: &Scenario,
    variant: Variant,
    method: Method,
    progress: Option<&mut dyn FnMut(f64)>,
) -> Result<ControllerRun, StudyError> {
    macro_rules! dispatch {
        ($($n:literal),*) => {
            match scenario.joints() {
                $($n => {
                    let setup = scenario.build::<$n>()?;
                    run_setup(&setup, variant, method, progress).map_err(StudyError::Simulation)
                })*
                _ => Err(scenario.validate().err().map(StudyError::Scenario).unwrap_or_else(|| {
                    StudyError::Scenario(ScenarioError {
                        file: None,
                        field: "arm.link_length_m".into(),
                        reason: "unsupported joint count".into(),
                    })
                })),
            }
        };
    }
    dispatch!(1, 2, 3, 6)
}

/// Runs several controllers on one scenario, one thread each.
///
/// # Errors
/// The first failing run's error.
pub fn compare(scenario: &Scenario, variants: &[Variant], method: Method) -> Result<Vec<ControllerRun>, StudyError> {
    scenario.validate()?;
    std::thread::scope(|s| {
        let handles: Vec<_> = variants
            .iter()
            .map(|&v| s.spawn(move || run_scenario(scenario, v, method, None)))
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().unwrap_or_else(|p| std::panic::resume_unwind(p)))
            .collect()
    })
}

/// The `metrics.json` document for a set of runs:
/// `{"scenario": name, "controllers": {name: {"joints": [...], "wall_s": ...}}}`.
pub fn metrics_json(scenario: &Scenario, runs: &[ControllerRun]) -> serde_json::Value {
    let controllers: serde_json::Map<String, serde_json::Value> = runs
        .iter()
        .map(|r| {
            (
                r.variant.name().to_string(),
                json!({ "joints": r.output.metrics, "wall_s": r.wall_s }),
            )
        })
        .collect();
    json!({ "scenario": scenario.name, "controllers": controllers })
}
