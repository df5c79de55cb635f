//! The control laws a scenario runs by name: one table, [`LAWS`], read by
//! the `hydro run --controller NAME` command, Python's
//! `simulate(s, controller=NAME)` and `simulate_many`, `hydro.LAWS` and
//! the unpickling of a `SimulationResult`.
//!
//! Each [`Entry`] gives a law's name, a one-line description, the plant it
//! drives ([`PlantKind`]: the unit of its command, the size of its final
//! state), its error transform (the units of z1, z2, ρ) and how to run it
//! from a [`Scenario`]: a plain function that dispatches on the scenario's
//! joint count once ([`crate::with_joints!`]) and runs a closed loop
//! monomorphised for that count, so the per-sample path is statically
//! dispatched (no `dyn` inside the loop).
//!
//! **Adding a law is its module plus two registrations**: `pub mod` in
//! `lib.rs` and its line in [`LAWS`] (its runner is a function of its
//! module, as [`crate::computed_torque::run_scenario`]). The paper's three
//! controllers are entries too (`hydro paper` still runs them through
//! [`crate::study::compare`], which also measures the paper's claims).

use crate::plant::PlantKind;
use crate::run::{Method, Progress, RunOutput};
use crate::scenario::Scenario;
use crate::study::{controller_json, run_scenario, StudyError};
use hydro_core::{ErrorTransform, Variant};
use serde_json::json;

/// How an [`Entry`] runs on a scenario: the run and the wall time of the
/// simulation alone (s). `progress` as for [`crate::run::simulate`].
pub type Runner = fn(&Scenario, Method, Progress<'_>) -> Result<(RunOutput, f64), StudyError>;

/// One control law of [`LAWS`].
#[derive(Debug, Clone, Copy)]
pub struct Entry {
    /// Its name (`--controller`, Python's `controller=`, the CSV's file
    /// name and `metrics.json`'s key).
    pub name: &'static str,
    /// What it is, in one line.
    pub description: &'static str,
    /// The plant it drives (the unit of `u`, the size of the final state).
    pub plant: PlantKind,
    /// Its error transform: the units of z1, z2 and ρ
    /// ([`crate::record::Unit::Transform`]).
    pub transform: ErrorTransform,
    /// The paper's controller it is, if it is one (the laws
    /// `hydro.Simulator`, `hydro.Controller` and `hydro paper` know).
    pub variant: Option<Variant>,
    /// How it runs.
    pub run: Runner,
}

impl Entry {
    /// The number of values of its final state for `n` joints
    /// ([`RunOutput::final_state`]; [`PlantKind::state_len`] of its plant).
    pub fn state_len(&self, n: usize) -> usize {
        self.plant.state_len(n)
    }

    /// Runs it on `scenario` (see [`Runner`]).
    ///
    /// # Errors
    /// [`StudyError`] if the scenario is invalid or the run fails (with the
    /// partial run).
    pub fn simulate(
        &'static self,
        scenario: &Scenario,
        method: Method,
        progress: Progress<'_>,
    ) -> Result<LawRun, StudyError> {
        let (output, wall_s) = (self.run)(scenario, method, progress)?;
        Ok(LawRun {
            law: self,
            output,
            wall_s,
        })
    }

    /// The plant as `metrics.json` names it: the scenario's plant model
    /// (`physical`, `ideal`) for the hydraulic arm, `torque-arm` otherwise.
    pub fn plant_label(&self, scenario: &Scenario) -> &'static str {
        match self.plant {
            PlantKind::HydraulicArm => scenario.physics.model.name(),
            PlantKind::TorqueArm => self.plant.name(),
        }
    }
}

/// One law's run on a scenario.
#[derive(Debug, Clone)]
pub struct LawRun {
    /// Which law.
    pub law: &'static Entry,
    /// Its recording and metrics.
    pub output: RunOutput,
    /// Wall-clock time of the simulation alone (s).
    pub wall_s: f64,
}

impl LawRun {
    /// The `metrics.json` document of this one run, as
    /// [`crate::study::metrics_json`] writes it for one controller:
    /// `{"scenario": name, "plant": ..., "controllers": {name: {...}}}`.
    pub fn metrics_json(&self, scenario: &Scenario) -> serde_json::Value {
        json!({
            "scenario": scenario.name,
            "plant": self.law.plant_label(scenario),
            "controllers": { self.law.name: controller_json(&self.output, self.wall_s) },
        })
    }
}

fn paper(
    scenario: &Scenario,
    variant: Variant,
    method: Method,
    progress: Progress<'_>,
) -> Result<(RunOutput, f64), StudyError> {
    run_scenario(scenario, variant, method, progress).map(|r| (r.output, r.wall_s))
}

fn ppf_rise_nn(s: &Scenario, m: Method, p: Progress<'_>) -> Result<(RunOutput, f64), StudyError> {
    paper(s, Variant::PpfRiseNn, m, p)
}

fn rise_nn(s: &Scenario, m: Method, p: Progress<'_>) -> Result<(RunOutput, f64), StudyError> {
    paper(s, Variant::RiseNn, m, p)
}

fn rise(s: &Scenario, m: Method, p: Progress<'_>) -> Result<(RunOutput, f64), StudyError> {
    paper(s, Variant::Rise, m, p)
}

/// Every law a scenario runs by name, the paper's three first (in
/// [`Variant::ALL`]'s order).
pub const LAWS: &[Entry] = &[
    Entry {
        name: "ppf-rise-nn",
        description:
            "the paper's law: prescribed performance, RISE and the RBF network on the hydraulic arm",
        plant: PlantKind::HydraulicArm,
        transform: ErrorTransform::Ppf,
        variant: Some(Variant::PpfRiseNn),
        run: ppf_rise_nn,
    },
    Entry {
        name: "rise-nn",
        description:
            "the paper's baseline without the prescribed performance: RISE and the RBF network",
        plant: PlantKind::HydraulicArm,
        transform: ErrorTransform::Identity,
        variant: Some(Variant::RiseNn),
        run: rise_nn,
    },
    Entry {
        name: "rise",
        description: "the paper's baseline without the network: RISE alone",
        plant: PlantKind::HydraulicArm,
        transform: ErrorTransform::Identity,
        variant: Some(Variant::Rise),
        run: rise,
    },
    Entry {
        name: "computed-torque",
        description:
            "computed torque on the nominal model, driving the rigid arm on ideal joint torques",
        plant: PlantKind::TorqueArm,
        transform: ErrorTransform::Identity,
        variant: None,
        run: crate::computed_torque::run_scenario,
    },
];

/// The names of [`LAWS`], in order.
pub const NAMES: [&str; LAWS.len()] = {
    let mut names = [""; LAWS.len()];
    let mut i = 0;
    while i < LAWS.len() {
        names[i] = LAWS[i].name;
        i += 1;
    }
    names
};

/// The law named `name`.
///
/// ```
/// use hydro_sim::laws;
/// assert_eq!(laws::get("computed-torque").unwrap().plant.input_unit(), "N·m");
/// assert!(laws::get("pid").is_none());
/// ```
pub fn get(name: &str) -> Option<&'static Entry> {
    LAWS.iter().find(|l| l.name == name)
}

/// The message for a name that is no law: `unknown controller `NAME`:
/// expected one of ppf-rise-nn, rise-nn, rise, computed-torque`.
pub fn unknown(name: &str) -> String {
    format!(
        "unknown controller `{name}`: expected one of {}",
        NAMES.join(", ")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_paper_laws_are_entries_with_their_variants_switches() {
        for v in Variant::ALL {
            let e = get(v.name()).unwrap();
            assert_eq!(e.variant, Some(v));
            assert_eq!(e.transform, v.switches().0, "{}", e.name);
            assert_eq!(e.plant, PlantKind::HydraulicArm);
        }
        let paper: Vec<_> = LAWS.iter().filter_map(|e| e.variant).collect();
        assert_eq!(paper, Variant::ALL);
    }

    #[test]
    fn names_are_unique_and_described() {
        for (i, e) in LAWS.iter().enumerate() {
            assert_eq!(NAMES[i], e.name);
            assert!(LAWS[..i].iter().all(|o| o.name != e.name), "{}", e.name);
            assert!(!e.description.is_empty());
        }
        assert!(unknown("pid").ends_with("ppf-rise-nn, rise-nn, rise, computed-torque"));
    }

    #[test]
    fn each_law_runs_its_plant_through_the_registry() {
        let mut s = Scenario::paper();
        s.sim.duration_s = 0.01;
        for e in LAWS {
            let run = e.simulate(&s, Method::Rk4, None).unwrap();
            assert_eq!(run.output.final_state.len(), e.state_len(2), "{}", e.name);
            assert_eq!(run.output.recording.len(), 11, "{}", e.name);
            let doc = run.metrics_json(&s);
            assert!(doc["controllers"][e.name]["joints"].is_array());
            let plant = if e.plant == PlantKind::TorqueArm {
                "torque-arm"
            } else {
                "physical"
            };
            assert_eq!(doc["plant"], plant, "{}", e.name);
        }
    }

    #[test]
    fn a_paper_entry_runs_exactly_the_paper_controller() {
        let mut s = Scenario::paper();
        s.sim.duration_s = 0.05;
        let a = get("rise-nn")
            .unwrap()
            .simulate(&s, Method::Rk4, None)
            .unwrap();
        let b = run_scenario(&s, Variant::RiseNn, Method::Rk4, None).unwrap();
        assert_eq!(a.output.recording, b.output.recording);
        assert_eq!(a.output.final_state, b.output.final_state);
    }
}
