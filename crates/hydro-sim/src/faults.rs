//! The fault table: PPF-RISE-NN on a scenario meets each fault of a
//! standard list ([`standard_faults`]: sensor readings of NaN, ±inf, a
//! subnormal or a huge value, a pressure bias, a sensor step, torque pulses
//! within and beyond the actuators' authority, a stuck valve) at several
//! fault times, and each run says whether and when it recovered.
//!
//! A run **recovered** when the supervisor did not latch, the true error is
//! back inside the envelope (17) for good (its last sample outside is the
//! recovery time after the fault's end, 0 if it never left), and the
//! largest |e| of the run's last second is within twice the fault-free
//! run's. The run lasts until `after_s` past the fault's start.
//! `hydro faults` prints the table.

use crate::metrics::LimitTimes;
use crate::robustness::{Channel, Fault, Faults, TimedFault};
use crate::run::{simulate_with, Hooks, LatchInfo, Method};
use crate::scenario::{Scenario, ScenarioError, Setup, NODES};
use hydro_core::na::SVector;
use hydro_core::{Command, ControllerState, Diagnostics, JointFlags, Measurement, Variant};
use serde::Serialize;

/// One fault of the table: what it is and how long it acts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FaultCase {
    /// A short description.
    pub name: &'static str,
    /// The fault.
    pub fault: Fault,
    /// How long it acts (s).
    pub width_s: f64,
}

/// The standard list (for a scenario with at least two joints): the faults
/// of the README's table.
pub fn standard_faults() -> Vec<FaultCase> {
    use Channel::{Dq, P1, P2, Q};
    let value = |channel, joint, value| Fault::SensorValue {
        channel,
        joint,
        value,
    };
    vec![
        FaultCase {
            name: "P1 of joint 1 reads NaN (10 ms)",
            fault: value(P1, 0, f64::NAN),
            width_s: 0.01,
        },
        FaultCase {
            name: "q2 reads +inf (5 ms)",
            fault: value(Q, 1, f64::INFINITY),
            width_s: 0.005,
        },
        FaultCase {
            name: "q̇1 reads -inf (5 ms)",
            fault: value(Dq, 0, f64::NEG_INFINITY),
            width_s: 0.005,
        },
        FaultCase {
            name: "q1 reads 5e-324 rad (2 ms)",
            fault: value(Q, 0, 5e-324),
            width_s: 0.002,
        },
        FaultCase {
            name: "q2 reads 0.05 rad high (0.1 s)",
            fault: Fault::SensorOffset {
                channel: Q,
                joint: 1,
                offset: 0.05,
            },
            width_s: 0.1,
        },
        FaultCase {
            name: "P2 of joint 2 reads 1e300 Pa (5 ms)",
            fault: value(P2, 1, 1e300),
            width_s: 0.005,
        },
        FaultCase {
            name: "P1 of joint 1 reads +12 MPa (20 ms)",
            fault: Fault::SensorOffset {
                channel: P1,
                joint: 0,
                offset: 12e6,
            },
            width_s: 0.02,
        },
        FaultCase {
            name: "-300 N·m on joint 1 (50 ms)",
            fault: Fault::TorquePulse {
                joint: 0,
                torque_nm: -300.0,
            },
            width_s: 0.05,
        },
        FaultCase {
            name: "valve of joint 1 stuck at 0 V (0.2 s)",
            fault: Fault::ValveStuck { joint: 0, u_v: 0.0 },
            width_s: 0.2,
        },
        FaultCase {
            name: "600 N·m on joint 2 (0.2 s), beyond its authority",
            fault: Fault::TorquePulse {
                joint: 1,
                torque_nm: 600.0,
            },
            width_s: 0.2,
        },
    ]
}

/// What one faulted run did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FaultOutcome {
    /// Fault start (s).
    pub start_s: f64,
    /// Fault end (s).
    pub end_s: f64,
    /// The flags raised while the fault acted: the lower-case names of
    /// `StepFlags` and `JointFlags` (any joint) and `latched`, in that
    /// order of declaration.
    pub flags_during: Vec<String>,
    /// Exits of the true error from the envelope after the fault's start,
    /// all joints.
    pub exits: u64,
    /// The supervisor's latch, if it latched.
    pub latch: Option<LatchInfo>,
    /// The last recorded sample outside the envelope after the start (s).
    pub last_outside_s: Option<f64>,
    /// max|e| over the run's last second, per joint (rad).
    pub final_max_abs_e: Vec<f64>,
    /// max|u| of the run (V).
    pub max_abs_u: f64,
    /// Recovered (see the module docs).
    pub recovered: bool,
    /// Time from the fault's end to the last sample outside (s; 0 if the
    /// error never left).
    pub recovery_s: Option<f64>,
    /// Why the run stopped early, if it did.
    pub failure: Option<String>,
    /// The physical limits the run reached (worst over the joints).
    pub limits: LimitTimes,
}

/// One fault over all fault times.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FaultRow {
    /// The fault.
    pub case: FaultCase,
    /// One outcome per fault time.
    pub runs: Vec<FaultOutcome>,
    /// Every run recovered.
    pub recovered_all: bool,
    /// The longest recovery over the runs that recovered (s).
    pub worst_recovery_s: Option<f64>,
    /// Runs latched safe.
    pub latched: usize,
}

/// The fault table of a scenario.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FaultReport {
    /// Scenario name.
    pub scenario: String,
    /// The plant model (`physical` or `ideal`).
    pub plant: &'static str,
    /// The fault times (s).
    pub starts_s: Vec<f64>,
    /// The fault-free run's max|e| over its last second, per joint, per
    /// fault time (rad).
    pub fault_free_final_max_abs_e: Vec<Vec<f64>>,
    /// One row per fault.
    pub rows: Vec<FaultRow>,
}

/// ORs the flags seen while the fault acts.
struct Watch<const N: usize> {
    faults: Faults,
    start: f64,
    end: f64,
    during: Vec<&'static str>,
}

impl<const N: usize> Hooks<ControllerState<f64, N, NODES>, N> for Watch<N> {
    fn sense(&mut self, _k: u64, t: f64, y: &mut Measurement<f64, N>) {
        self.faults.sense(t, y);
    }
    fn actuate(&mut self, _k: u64, t: f64, u: &mut SVector<f64, N>) {
        self.faults.actuate(t, u);
    }
    fn has_torque(&self) -> bool {
        self.faults.has_torque()
    }
    fn torque(&self, t: f64) -> SVector<f64, N> {
        self.faults.torque(t)
    }
    fn observe(
        &mut self,
        _k: u64,
        t: f64,
        _x: &crate::hydraulic_arm::ArmState<N>,
        cmd: &Command<f64, N, Diagnostics<f64, N>>,
        _s: &ControllerState<f64, N, NODES>,
    ) {
        if t < self.start || t >= self.end {
            return;
        }
        let f = &cmd.telemetry.flags;
        // Every flag raised, by name, in declaration order (step flags, then
        // joint flags on any joint), then the latch; each name once.
        let joints = f.joint.iter().fold(JointFlags::empty(), |a, j| a | *j);
        let names = f.step.iter_names().map(|(n, _)| n);
        let names = names.chain(joints.iter_names().map(|(n, _)| n));
        let latched = f.latched.is_some().then_some("LATCHED");
        for name in names.chain(latched) {
            if !self.during.contains(&name) {
                self.during.push(name);
            }
        }
    }
}

/// Runs `setup` (PPF-RISE-NN) with `fault` acting from `start_s` for
/// `width_s`, until `start_s + after_s`, recording at 1 kHz.
fn run_one<const N: usize>(
    setup: &Setup<N>,
    fault: Option<(Fault, f64)>,
    start_s: f64,
    after_s: f64,
    fault_free: Option<&[f64]>,
) -> FaultOutcome {
    let mut s = *setup;
    s.sim.duration_s = start_s + after_s;
    s.sim.record_every = ((1e-3 / s.sim.ts_s).round() as u32).max(1);
    let (ctrl, envelope) = s.controller_and_envelope(Variant::PpfRiseNn);
    let l = s.closed_loop(&envelope, Method::Rk4);
    let (fault, width) = fault.map_or((None, 0.0), |(f, w)| (Some(f), w));
    let end_s = start_s + width;
    let mut hooks = Watch::<N> {
        faults: Faults {
            faults: fault
                .map(|fault| TimedFault {
                    fault,
                    start_s,
                    end_s,
                })
                .into_iter()
                .collect(),
        },
        start: start_s,
        end: end_s,
        during: Vec::new(),
    };
    let (out, failure) = match simulate_with(&l, &ctrl, &mut hooks, None) {
        Ok(out) => (out, None),
        Err(f) => (f.partial, Some(f.error.to_string())),
    };
    let rec = &out.recording;
    let end_of_run = s.sim.duration_s;
    let mut last_outside_s = None;
    let mut exits = 0;
    let mut was_out = [false; N];
    let mut final_max = vec![0.0f64; N];
    for k in 0..rec.len() {
        let t = rec["t"][k];
        for (j, was) in was_out.iter_mut().enumerate() {
            let e = rec["e"][N * k + j];
            let out = e <= rec["env_lo"][N * k + j] || e >= rec["env_hi"][N * k + j];
            if t >= start_s {
                if out {
                    last_outside_s = Some(t);
                    exits += u64::from(!*was);
                }
                *was = out;
            }
            if t >= end_of_run - 1.0 {
                final_max[j] = final_max[j].max(e.abs());
            }
        }
    }
    let max_abs_u = out.metrics.iter().map(|m| m.max_abs_u).fold(0.0, f64::max);
    let tracking_back = fault_free.is_none_or(|ff| {
        final_max
            .iter()
            .zip(ff)
            .all(|(have, normal)| *have <= 2.0 * normal)
    });
    let inside_for_good = last_outside_s.is_none_or(|t| t < end_of_run - 1.0);
    let recovered = failure.is_none() && out.latch.is_none() && tracking_back && inside_for_good;
    FaultOutcome {
        start_s,
        end_s,
        flags_during: hooks
            .during
            .iter()
            .map(|s| s.to_ascii_lowercase())
            .collect(),
        exits,
        latch: out.latch.clone(),
        last_outside_s,
        final_max_abs_e: final_max,
        max_abs_u,
        recovered,
        recovery_s: recovered.then(|| last_outside_s.map_or(0.0, |t| (t - end_s).max(0.0))),
        failure,
        limits: LimitTimes::worst(&out.metrics),
    }
}

/// The fault table of a validated setup: every case of `cases` at every
/// start of `starts_s`, each run lasting `after_s` past its start.
pub fn fault_table_setup<const N: usize>(
    name: &str,
    setup: &Setup<N>,
    cases: &[FaultCase],
    starts_s: &[f64],
    after_s: f64,
    threads: usize,
) -> FaultReport {
    let fault_free: Vec<Vec<f64>> = starts_s
        .iter()
        .map(|&t0| run_one(setup, None, t0, after_s, None).final_max_abs_e)
        .collect();
    let jobs: Vec<(usize, usize)> = (0..cases.len())
        .flat_map(|c| (0..starts_s.len()).map(move |k| (c, k)))
        .collect();
    let threads = threads.clamp(1, crate::limits::MAX_THREADS);
    let results: Vec<(usize, usize, FaultOutcome)> = crate::batch::map(threads, jobs.len(), |j| {
        let (c, k) = jobs[j];
        let (case, t0) = (&cases[c], starts_s[k]);
        let o = run_one(
            setup,
            Some((case.fault, case.width_s)),
            t0,
            after_s,
            Some(&fault_free[k]),
        );
        (c, k, o)
    });
    let rows = cases
        .iter()
        .enumerate()
        .map(|(c, case)| {
            let runs: Vec<FaultOutcome> = results
                .iter()
                .filter(|(cc, _, _)| *cc == c)
                .map(|(_, _, o)| o.clone())
                .collect();
            FaultRow {
                case: *case,
                recovered_all: runs.iter().all(|o| o.recovered),
                worst_recovery_s: runs.iter().filter_map(|o| o.recovery_s).reduce(f64::max),
                latched: runs.iter().filter(|o| o.latch.is_some()).count(),
                runs,
            }
        })
        .collect();
    FaultReport {
        plant: setup.plant.physics.model.name(),
        scenario: name.to_string(),
        starts_s: starts_s.to_vec(),
        fault_free_final_max_abs_e: fault_free,
        rows,
    }
}

/// The standard fault table of a scenario with `times` fault times evenly
/// spread over [4 s, 13.7 s] (4 s alone for `times` = 1), each run lasting
/// 5 s past its fault's start.
///
/// # Errors
/// The scenario's validation error; a scenario of one joint (the standard
/// list uses two); `times` = 0.
pub fn fault_table(
    scenario: &Scenario,
    times: usize,
    threads: usize,
) -> Result<FaultReport, ScenarioError> {
    let bad = |field: &str, reason: &str| ScenarioError {
        file: None,
        field: field.into(),
        reason: reason.into(),
    };
    crate::limits::count("faults.times", times, crate::limits::MAX_FAULT_TIMES)?;
    crate::limits::workers("faults.threads", threads, times)?;
    let starts: Vec<f64> = (0..times)
        .map(|k| {
            if times == 1 {
                4.0
            } else {
                4.0 + 9.7 * k as f64 / (times - 1) as f64
            }
        })
        .collect();
    let cases = standard_faults();
    if scenario.joints() == 1 {
        return Err(bad(
            "arm.link_length_m",
            "the standard faults need two joints",
        ));
    }
    crate::with_joints!(scenario.joints(), N => {
        fault_table_setup(scenario.name(), &scenario.build::<N>()?, &cases, &starts, 5.0, threads)
    })
}

impl FaultReport {
    /// The table as text: one line per fault, then the worst run's details.
    pub fn to_text(&self) -> String {
        let mut s = format!(
            "fault table of `{}` ({} plant): {} fault time(s) from {:.1} s to {:.1} s, each run 5 s past its fault\n",
            self.scenario,
            self.plant,
            self.starts_s.len(),
            self.starts_s.first().copied().unwrap_or(0.0),
            self.starts_s.last().copied().unwrap_or(0.0)
        );
        s += &format!(
            "{:<52} {:>9} {:>12} {:>8} {:>8} {:>9}  {}\n",
            "fault",
            "recovered",
            "worst rec.",
            "latched",
            "exits",
            "at 4 s",
            "physical limits (runs; worst)"
        );
        for r in &self.rows {
            let first = r.runs.first();
            let at = r.runs.iter().filter(|o| o.limits.any()).count();
            let worst = r
                .runs
                .iter()
                .fold(LimitTimes::default(), |a, o| a.max(o.limits));
            s += &format!(
                "{:<52} {:>5}/{:<3} {:>12} {:>8} {:>8} {:>9}  {}\n",
                r.case.name,
                r.runs.iter().filter(|o| o.recovered).count(),
                r.runs.len(),
                r.worst_recovery_s
                    .map_or_else(|| "-".to_string(), |t| format!("{t:.3} s")),
                r.latched,
                r.runs.iter().map(|o| o.exits).max().unwrap_or(0),
                first
                    .and_then(|o| o.recovery_s)
                    .map_or_else(|| "no".to_string(), |t| format!("{t:.3} s")),
                if at == 0 {
                    "-".to_string()
                } else {
                    format!("{at}; {}", worst.short())
                },
            );
        }
        for r in self.rows.iter().filter(|r| !r.recovered_all) {
            for o in r.runs.iter().filter(|o| !o.recovered) {
                s += &format!(
                    "  not recovered: {} at {:.2} s: latch {:?}, last outside {:?} s, final max|e| {:?}, failure {:?}\n",
                    r.case.name, o.start_s, o.latch, o.last_outside_s, o.final_max_abs_e, o.failure
                );
            }
        }
        s
    }
}
