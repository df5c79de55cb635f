//! Adversarial cases: plants and sensors under which the envelope is lost
//! for good (the reliability review's list), each run with the scenario's
//! controller to its end. What counts is how each loss of the envelope
//! ends: back inside, or latched safe by the supervisor, and how long the
//! error stayed outside before either.
//!
//! | case | what changes |
//! |---|---|
//! | `bulk-modulus x0.3`, `x0.1` | the true plant's βe |
//! | `supply 3 MPa`, `2 MPa` | the true plant's supply pressure P_s (from the start; the initial chamber pressures are the static balance at the reduced supply) |
//! | `valve gain x1.6` | every joint's true valve gain |
//! | `delay 5 ms`, `10 ms` | every measurement reaches the controller that late |
//! | `payload x2`, `x3` | the true payload |
//!
//! For each run: the episodes outside the envelope (17) of the true error;
//! for each, the time until it ended (inside again) or the supervisor
//! latched, whichever came first; the longest of these, and whether a
//! joint left its range while not latched. `hydro adversarial` prints the
//! table.

use crate::hydraulic_arm::{ArmState, HydraulicArm};
use crate::metrics::LimitTimes;
use crate::run::{simulate_with, Hooks, LatchInfo, Loop, Method};
use crate::scenario::{Scenario, ScenarioError, Setup, NODES};
use hydro_core::na::SVector;
use hydro_core::{
    Command, ControllerState, Diagnostics, JointFlags, Measurement, PlanarArm, Variant,
};
use serde::Serialize;

/// One adversarial case.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum Case {
    /// βe of the true plant times this factor.
    BulkModulus(f64),
    /// P_s of the true plant (Pa).
    Supply(f64),
    /// Every valve gain of the true plant times this factor.
    ValveGain(f64),
    /// Every measurement delayed by this many seconds.
    Delay(f64),
    /// The true payload times this factor.
    Payload(f64),
}

impl Case {
    /// The review's list.
    pub const ALL: [Case; 9] = [
        Case::BulkModulus(0.3),
        Case::BulkModulus(0.1),
        Case::Supply(3e6),
        Case::Supply(2e6),
        Case::ValveGain(1.6),
        Case::Delay(0.005),
        Case::Delay(0.01),
        Case::Payload(2.0),
        Case::Payload(3.0),
    ];

    /// A short name.
    pub fn name(&self) -> String {
        match *self {
            Case::BulkModulus(f) => format!("bulk modulus x{f}"),
            Case::Supply(p) => format!("supply {} MPa", p / 1e6),
            Case::ValveGain(f) => format!("valve gain x{f}"),
            Case::Delay(d) => format!("delay {} ms", d * 1e3),
            Case::Payload(f) => format!("payload x{f}"),
        }
    }
}

/// What one case did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CaseOutcome {
    /// The case.
    pub case: String,
    /// Episodes outside the envelope.
    pub episodes: usize,
    /// The longest time outside before the episode ended or the supervisor
    /// latched (s); 0 if the envelope was kept.
    pub longest_unresolved_s: f64,
    /// The supervisor's latch, if it latched.
    pub latch: Option<LatchInfo>,
    /// A joint left the arm's range while not latched.
    pub out_of_range_unlatched: bool,
    /// After the latch, max |q − q(latch)| per joint (rad): how well the
    /// safe mode holds.
    pub drift_after_latch_rad: Option<Vec<f64>>,
    /// Ended inside the envelope (not latched).
    pub ended_inside: bool,
    /// Share of the run with a saturated valve, any joint.
    pub saturated_share: f64,
    /// Late max|e| per joint (rad).
    pub late_max_abs_e: Vec<f64>,
    /// Why the run stopped early, if it did.
    pub failure: Option<String>,
    /// The physical limits the run reached (worst over the joints).
    pub limits: LimitTimes,
}

/// The adversarial table of a scenario.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AdversarialReport {
    /// Scenario name.
    pub scenario: String,
    /// The plant model (`physical` or `ideal`).
    pub plant: &'static str,
    /// One row per case.
    pub cases: Vec<CaseOutcome>,
}

/// Measurement delay and episode bookkeeping.
struct Watch<const N: usize> {
    delay: usize,
    buffer: Vec<Measurement<f64, N>>,
    head: usize,
    filled: usize,
    trajectory: crate::reference::Sinusoid<N>,
    envelope: hydro_core::PrescribedPerformance<f64, N>,
    q_min: SVector<f64, N>,
    q_max: SVector<f64, N>,
    outside_since: Option<f64>,
    episodes: usize,
    longest: f64,
    latched_at: Option<f64>,
    q_latch: SVector<f64, N>,
    drift: SVector<f64, N>,
    out_of_range_unlatched: bool,
    saturated: u64,
    samples: u64,
    last_inside: bool,
}

impl<const N: usize> Hooks<ControllerState<f64, N, NODES>, N> for Watch<N> {
    fn sense(&mut self, _k: u64, _t: f64, y: &mut Measurement<f64, N>) {
        if self.delay == 0 {
            return;
        }
        // A ring of the last `delay` samples: the controller sees the oldest.
        let len = self.buffer.len();
        let now = *y;
        if self.filled == len {
            *y = self.buffer[self.head];
        } else {
            // Until the ring is full, the first sample is held.
            *y = self.buffer.first().copied().unwrap_or(now);
            self.filled += 1;
        }
        self.buffer[self.head] = now;
        self.head = (self.head + 1) % len;
    }

    fn observe(
        &mut self,
        _k: u64,
        t: f64,
        x: &ArmState<N>,
        cmd: &Command<f64, N, Diagnostics<f64, N>>,
        _s: &ControllerState<f64, N, NODES>,
    ) {
        self.samples += 1;
        let f = &cmd.telemetry.flags;
        self.saturated += u64::from(f.any_joint(JointFlags::SATURATED));
        if f.latched.is_some() && self.latched_at.is_none() {
            self.latched_at = Some(t);
            self.q_latch = x.q;
            if let Some(t0) = self.outside_since.take() {
                self.longest = self.longest.max(t - t0);
            }
        }
        let latched = self.latched_at.is_some();
        if latched {
            self.drift = self
                .drift
                .zip_map(&(x.q - self.q_latch), |d, v| d.max(v.abs()));
        }
        let e = x.q - self.trajectory.value(t);
        let (lo, hi) = self.envelope.bounds(t);
        let inside = (0..N).all(|i| e[i] > lo[i] && e[i] < hi[i]);
        if !latched {
            if !inside && self.outside_since.is_none() {
                self.outside_since = Some(t);
                self.episodes += 1;
            }
            if inside {
                if let Some(t0) = self.outside_since.take() {
                    self.longest = self.longest.max(t - t0);
                }
            }
            if (0..N).any(|i| !(x.q[i] >= self.q_min[i] && x.q[i] <= self.q_max[i])) {
                self.out_of_range_unlatched = true;
            }
        }
        self.last_inside = inside;
    }
}

/// Runs one case on a validated setup.
pub fn run_case<const N: usize>(setup: &Setup<N>, case: Case) -> CaseOutcome {
    let mut plant: HydraulicArm<PlanarArm<f64, N>, N> = setup.plant;
    let mut delay = 0usize;
    match case {
        Case::BulkModulus(f) => plant.hydraulics.supply.bulk_modulus_pa *= f,
        Case::Supply(p) => plant.hydraulics.supply.supply_pressure_pa = p,
        Case::ValveGain(f) => plant
            .hydraulics
            .joints
            .iter_mut()
            .for_each(|j| j.valve_gain *= f),
        Case::Delay(d) => delay = (d / setup.sim.ts_s).round() as usize,
        Case::Payload(f) => {
            let mut c = *plant.arm.config();
            c.payload_kg *= f;
            plant.arm = PlanarArm::new_unchecked(c);
        }
    }
    // The true plant starts at its own static balance; at a reduced supply
    // the chamber-2 pressures are scaled into its range.
    let ps = plant.hydraulics.supply.supply_pressure_pa;
    let p2 = setup
        .x0
        .p2
        .map(|p| p * (ps / setup.plant.hydraulics.supply.supply_pressure_pa).min(1.0));
    let x0 = ArmState {
        p1: plant.static_pressures(&setup.x0.q, &p2, 0.0),
        p2,
        ..setup.x0
    };
    let (ctrl, envelope) = setup.controller_and_envelope(Variant::PpfRiseNn);
    let l = Loop {
        plant: &plant,
        x0,
        ..setup.closed_loop(&envelope, Method::Rk4)
    };
    let sup = &setup.controller.supervisor;
    let mut w = Watch::<N> {
        delay,
        buffer: vec![
            Measurement {
                q: SVector::zeros(),
                dq: SVector::zeros(),
                p1: SVector::zeros(),
                p2: SVector::zeros(),
            };
            delay.max(1)
        ],
        head: 0,
        filled: 0,
        trajectory: setup.trajectory,
        envelope,
        q_min: sup.q_min_rad,
        q_max: sup.q_max_rad,
        outside_since: None,
        episodes: 0,
        longest: 0.0,
        latched_at: None,
        q_latch: SVector::zeros(),
        drift: SVector::zeros(),
        out_of_range_unlatched: false,
        saturated: 0,
        samples: 0,
        last_inside: true,
    };
    let (out, failure) = match simulate_with(&l, &ctrl, &mut w, None) {
        Ok(o) => (o, None),
        Err(f) => (f.partial, Some(f.error.to_string())),
    };
    if let Some(t0) = w.outside_since {
        w.longest = w.longest.max(setup.sim.duration_s - t0);
    }
    CaseOutcome {
        case: case.name(),
        episodes: w.episodes,
        longest_unresolved_s: w.longest,
        latch: out.latch.clone(),
        out_of_range_unlatched: w.out_of_range_unlatched,
        drift_after_latch_rad: w.latched_at.map(|_| w.drift.iter().copied().collect()),
        ended_inside: out.latch.is_none() && w.last_inside && failure.is_none(),
        saturated_share: w.saturated as f64 / w.samples.max(1) as f64,
        late_max_abs_e: out.metrics.iter().map(|m| m.max_abs_e_late).collect(),
        failure,
        limits: LimitTimes::worst(&out.metrics),
    }
}

/// Every case of [`Case::ALL`] on a scenario, in parallel.
///
/// # Errors
/// The scenario's validation error.
pub fn adversarial(
    scenario: &Scenario,
    threads: usize,
) -> Result<AdversarialReport, ScenarioError> {
    crate::limits::workers("adversarial.threads", threads, 1)?;
    crate::with_joints!(scenario.joints(), N => {
        run_all(scenario.name(), &scenario.build::<N>()?, threads)
    })
}

fn run_all<const N: usize>(name: &str, setup: &Setup<N>, threads: usize) -> AdversarialReport {
    AdversarialReport {
        scenario: name.to_string(),
        plant: setup.plant.physics.model.name(),
        cases: crate::batch::map(threads, Case::ALL.len(), |k| run_case(setup, Case::ALL[k])),
    }
}

impl AdversarialReport {
    /// The table as text.
    pub fn to_text(&self) -> String {
        let mut s = format!(
            "adversarial cases on `{}` ({} plant)\n",
            self.scenario, self.plant
        );
        s += &format!(
            "{:<20} {:>8} {:>14} {:>28} {:>10} {:>8} {:>22} {:>22}  {}\n",
            "case",
            "episodes",
            "longest out",
            "latch",
            "sat.",
            "inside",
            "late max|e| [rad]",
            "drift after latch",
            "physical limits"
        );
        for c in &self.cases {
            let latch = c.latch.as_ref().map_or_else(
                || "-".to_string(),
                |l| format!("{} (joint {})", l.reason, l.joint),
            );
            s += &format!(
                "{:<20} {:>8} {:>12.3} s {:>28} {:>9.1}% {:>8} {:>22} {:>22}  {}{}{}\n",
                c.case,
                c.episodes,
                c.longest_unresolved_s,
                latch,
                100.0 * c.saturated_share,
                c.ended_inside,
                c.late_max_abs_e
                    .iter()
                    .map(|x| format!("{x:.2e}"))
                    .collect::<Vec<_>>()
                    .join(" "),
                c.drift_after_latch_rad.as_ref().map_or_else(
                    || "-".to_string(),
                    |d| d
                        .iter()
                        .map(|x| format!("{x:.2e}"))
                        .collect::<Vec<_>>()
                        .join(" ")
                ),
                c.limits.short(),
                if c.out_of_range_unlatched {
                    "  OUT OF RANGE"
                } else {
                    ""
                },
                c.failure
                    .as_deref()
                    .map(|f| format!("  ({f})"))
                    .unwrap_or_default()
            );
        }
        s
    }
}
