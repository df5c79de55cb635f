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

use crate::hydraulic_arm::HydraulicArm;
use crate::plant::PlantKind;
use crate::run::{Method, Progress, RunOutput};
use crate::scenario::{Scenario, ScenarioError, Setup, NODES};
use crate::stepping::{Parts, Stepping};
use crate::study::{controller_json, run_scenario, StudyError};
use hydro_core::{
    AccelerationEstimator, BacksteppingController, ErrorTransform, PlanarArm, Variant,
};
use serde_json::json;

/// How an [`Entry`] runs on a scenario: the run and the wall time of the
/// simulation alone (s). `progress` as for [`crate::run::simulate`].
pub type Runner = fn(&Scenario, Method, Progress<'_>) -> Result<(RunOutput, f64), StudyError>;

/// How an [`Entry`] starts on a scenario one sample at a time: its
/// [`Stepping`] run, with the initial joint angles `q0` and the length
/// `duration_s` instead of the scenario's (see [`crate::stepping::start`]).
pub type Starter =
    fn(&Scenario, Option<&[f64]>, Option<f64>) -> Result<Box<dyn Stepping>, ScenarioError>;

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
    /// How it runs one sample at a time (`hydro.Simulator`, the Gym
    /// environment); stepped to its end it is [`run`](Self::run)'s run bit
    /// for bit.
    pub start: Starter,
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
            PlantKind::HydraulicArm => scenario.plant_model().name(),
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
            "scenario": scenario.name(),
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

/// A paper controller's closed-loop parts on a scenario's setup (the loop of
/// [`Setup::closed_loop`] with the controller `variant`).
pub fn paper_parts<const N: usize>(
    setup: &Setup<N>,
    variant: Variant,
) -> Parts<
    HydraulicArm<PlanarArm<f64, N>, N>,
    BacksteppingController<f64, PlanarArm<f64, N>, N, NODES>,
    N,
> {
    let (controller, envelope) = setup.controller_and_envelope(variant);
    Parts {
        plant: setup.plant,
        nominal: setup.nominal,
        trajectory: setup.trajectory,
        envelope,
        x0: setup.x0,
        sim: setup.sim,
        supply_acceleration: setup.controller.acceleration == AccelerationEstimator::Measured,
        controller,
        command_limit: setup.controller.valve_limit_v,
    }
}

fn paper_start(
    s: &Scenario,
    variant: Variant,
    q0: Option<&[f64]>,
    d: Option<f64>,
) -> Result<Box<dyn Stepping>, ScenarioError> {
    crate::with_joints!(s.joints(), N => {
        crate::stepping::start(s, q0, d, |setup: &Setup<N>| paper_parts(setup, variant))?
    })
}

fn ppf_rise_nn_start(
    s: &Scenario,
    q0: Option<&[f64]>,
    d: Option<f64>,
) -> Result<Box<dyn Stepping>, ScenarioError> {
    paper_start(s, Variant::PpfRiseNn, q0, d)
}

fn rise_nn_start(
    s: &Scenario,
    q0: Option<&[f64]>,
    d: Option<f64>,
) -> Result<Box<dyn Stepping>, ScenarioError> {
    paper_start(s, Variant::RiseNn, q0, d)
}

fn rise_start(
    s: &Scenario,
    q0: Option<&[f64]>,
    d: Option<f64>,
) -> Result<Box<dyn Stepping>, ScenarioError> {
    paper_start(s, Variant::Rise, q0, d)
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
        start: ppf_rise_nn_start,
    },
    Entry {
        name: "rise-nn",
        description:
            "the paper's baseline without the prescribed performance: RISE and the RBF network",
        plant: PlantKind::HydraulicArm,
        transform: ErrorTransform::Identity,
        variant: Some(Variant::RiseNn),
        run: rise_nn,
        start: rise_nn_start,
    },
    Entry {
        name: "rise",
        description: "the paper's baseline without the network: RISE alone",
        plant: PlantKind::HydraulicArm,
        transform: ErrorTransform::Identity,
        variant: Some(Variant::Rise),
        run: rise,
        start: rise_start,
    },
    Entry {
        name: "computed-torque",
        description:
            "computed torque on the nominal model, driving the rigid arm on ideal joint torques",
        plant: PlantKind::TorqueArm,
        transform: ErrorTransform::Identity,
        variant: None,
        run: crate::computed_torque::run_scenario,
        start: crate::computed_torque::start,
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
        s.sim_mut().duration_s = 0.01;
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
    fn each_law_stepped_to_its_end_is_its_batch_run_bit_for_bit() {
        let mut s = Scenario::heavy();
        s.sim_mut().duration_s = 0.02;
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        for e in LAWS {
            let batch = e.simulate(&s, Method::Rk4, None).unwrap().output;
            let mut run = (e.start)(&s, None, None).unwrap();
            assert_eq!(run.joints(), 2);
            assert_eq!(run.state().unwrap().len(), e.state_len(2), "{}", e.name);
            while run.step(None, false, 3).unwrap() {}
            let stepped = run.finish().unwrap();
            for sig in crate::record::TABLE {
                let (a, b) = (
                    stepped.recording.signal(sig.name),
                    batch.recording.signal(sig.name),
                );
                assert_eq!(a.map(bits), b.map(bits), "{} {}", e.name, sig.name);
            }
            assert_eq!(
                bits(&stepped.final_state),
                bits(&batch.final_state),
                "{}",
                e.name
            );
            assert_eq!(stepped.metrics, batch.metrics, "{}", e.name);
            assert!(matches!(
                run.clock(),
                Err(crate::stepping::StepError::Finished)
            ));
        }
    }

    #[test]
    fn a_start_checks_q0_and_the_duration() {
        let s = Scenario::paper();
        for e in LAWS {
            let err = (e.start)(&s, Some(&[1.0]), None).err().unwrap();
            assert_eq!(err.field, "q0", "{}", e.name);
            let err = (e.start)(&s, None, Some(-1.0)).err().unwrap();
            assert_eq!(err.field, "sim.duration_s", "{}", e.name);
            let mut run = (e.start)(&s, Some(&[1.1, 0.3]), Some(0.01)).unwrap();
            assert_eq!(&run.state().unwrap()[..2], &[1.1, 0.3], "{}", e.name);
            assert_eq!(run.clock().unwrap().last_index, 100, "{}", e.name);
            let bad = run.step(Some(&[f64::NAN, 0.0]), false, 1);
            assert!(matches!(bad, Err(crate::stepping::StepError::Command(_))));
        }
    }

    #[test]
    fn a_paper_entry_runs_exactly_the_paper_controller() {
        let mut s = Scenario::paper();
        s.sim_mut().duration_s = 0.05;
        let a = get("rise-nn")
            .unwrap()
            .simulate(&s, Method::Rk4, None)
            .unwrap();
        let b = run_scenario(&s, Variant::RiseNn, Method::Rk4, None).unwrap();
        assert_eq!(a.output.recording, b.output.recording);
        assert_eq!(a.output.final_state, b.output.final_state);
    }
}
