//! Closed-loop fault injection (issue 6, part 2): on the paper scenario,
//! PPF-RISE-NN meets a fault between t = 4 s and t = 4 s + width: a sensor
//! reading NaN, ±inf, a huge or a subnormal value, a pressure reading
//! outside [P_r, P_s], a torque pulse beyond the actuator's authority
//! (pressures at P_s/P_r: φ1 floored), a torque pulse that pushes the error
//! out of the envelope, a stuck valve and a sensor step. For each:
//! - every command is finite and within ±10 V, and the plant stays finite;
//! - a flag says what happened while the fault is active;
//! - for every fault but one, the flags are nominal again, the true error is
//!   back inside the envelope and tracking is back to the fault-free level
//!   within a stated recovery time after the fault ends.
//!
//! With the restart policy of hydro-core (`PpfConfig::restart`, on by
//! default: see `hydro_core::backstepping`'s fault policy), the faults that
//! push the *true* error out of the envelope late in the run (±0.01 rad at
//! t = 4 s) are recovered from too: a 20 ms pressure reading 12 MPa high, a
//! 5 ms reading of 1e300 Pa, a −300 N·m pulse of 50 ms and a 0.2 s stuck
//! valve. Each exit restarts the joint's performance function at
//! μ_i = |e|/(λ_r δ), finite ρ, so the law keeps acting, and μ_i decays back
//! onto μ(t). Measured recovery (true error back inside the nominal
//! envelope for good, after the fault ends), fault at t = 4 s: 0.19 s, 0.18 s,
//! 0.32 s, 0.40 s; over 14 fault times from 4 to 13.7 s at most 0.60 s,
//! 0.45 s, 0.43 s, 0.85 s. The tests allow 1.5 s.
//!
//! The 0.1 s sensor step is now acted on: the exit restarts the envelope
//! around the wrong reading, the law drives the *measured* error back, and
//! the true error leaves the envelope until 0.10 s after the step ends
//! (with the clamp alone the feedback was lost for the step and the true
//! error stayed inside).
//!
//! NOTE (measured, not asserted): a 600 N·m pulse of 0.2 s beyond joint 2's
//! authority is not recovered from within the run. During the pulse the
//! joint is pushed 0.8 rad away and the first RISE integral of joint 2 winds
//! up to about 9e4 (±3e3 without the fault) against its network weights,
//! several at their bound: the two integrate the same z2, so their
//! difference is invisible in the error and (33) has nothing that unwinds
//! it. The error comes back inside within about 0.6 s but then leaves again
//! every few seconds (each exit restarted, command bounded, plant finite);
//! over 14 fault times the error was last outside 3.4 s after the pulse at
//! the earliest, and still outside 6 s after it in 2 of 14.
//! With the policy off (clamp only) the stuck valve is recovered from only
//! seconds later, see
//! `without_the_restart_policy_a_stuck_valve_is_not_recovered`.

#![allow(clippy::needless_range_loop)] // joint loops index several per-joint arrays at once

use hydro::core::na::SVector;
use hydro::core::Variant;
use hydro::core::{Command, ControllerState, Flags};
use hydro::sim::hydraulic_arm::ArmState;
use hydro::sim::robustness::{Channel, Fault, Faults, TimedFault};
use hydro::sim::run::{simulate, simulate_with, Hooks, Method};
use hydro::sim::scenario::{Scenario, NODES};

const START: f64 = 4.0;
const END_OF_RUN: f64 = 9.0;
/// Recovery time allowed after the faults that push the true error out of
/// the envelope (measured at most 0.85 s over 14 fault times, see the module
/// docs).
const RESTART_RECOVERY_S: f64 = 1.5;

struct Logged {
    faults: Faults,
    log: Vec<(f64, SVector<f64, 2>, Flags<2>)>,
}

impl Hooks<ControllerState<f64, 2, NODES>, 2> for Logged {
    fn sense(&mut self, _k: u64, t: f64, y: &mut hydro::core::Measurement<f64, 2>) {
        self.faults.sense(t, y);
    }
    fn actuate(&mut self, _k: u64, t: f64, u: &mut SVector<f64, 2>) {
        self.faults.actuate(t, u);
    }
    fn has_torque(&self) -> bool {
        self.faults.has_torque()
    }
    fn torque(&self, t: f64) -> SVector<f64, 2> {
        self.faults.torque(t)
    }
    fn observe(
        &mut self,
        _k: u64,
        t: f64,
        _x: &ArmState<2>,
        cmd: &Command<f64, 2>,
        _s: &ControllerState<f64, 2, NODES>,
    ) {
        self.log.push((t, cmd.u, cmd.diagnostics.flags));
    }
}

struct Outcome {
    /// The flags seen while the fault was active, OR-ed.
    during: Flags<2>,
    /// Restarts of a performance function, both joints, whole run.
    restarts: usize,
    /// Last time the flags were not nominal (s).
    last_abnormal_s: f64,
    /// Last time the true error was outside the envelope (s), if ever after the start.
    last_outside_s: Option<f64>,
    /// Largest |u| of the whole run (V).
    max_abs_u: f64,
    /// Late max|e| over the last second, per joint (rad).
    final_max_e: [f64; 2],
}

fn or(a: &mut Flags<2>, b: &Flags<2>) {
    for i in 0..2 {
        a.envelope_violated[i] |= b.envelope_violated[i];
        a.envelope_restarted[i] |= b.envelope_restarted[i];
        a.saturated[i] |= b.saturated[i];
        a.pressure_out_of_range[i] |= b.pressure_out_of_range[i];
        a.phi1_floored[i] |= b.phi1_floored[i];
        a.overflow_held[i] |= b.overflow_held[i];
    }
    a.nonfinite_input |= b.nonfinite_input;
    a.nonfinite_internal |= b.nonfinite_internal;
    a.model_singular |= b.model_singular;
    a.remark1_violated |= b.remark1_violated;
}

fn run(name: &str, fault: Fault, width_s: f64) -> Outcome {
    run_with(name, fault, width_s, true)
}

/// `run` with the restart policy on or off (`ppf.restart` of the scenario).
fn run_with(name: &str, fault: Fault, width_s: f64, restart: bool) -> Outcome {
    let mut s = Scenario::paper();
    s.sim.duration_s = END_OF_RUN;
    s.sim.record_every = 10;
    s.ppf.restart = restart;
    let setup = s.build::<2>().unwrap();
    let (ctrl, envelope) = setup.controller_and_envelope(Variant::PpfRiseNn);
    let l = setup.closed_loop(&envelope, Variant::PpfRiseNn, Method::Rk4);
    let mut hooks = Logged {
        faults: Faults {
            faults: vec![TimedFault {
                fault,
                start_s: START,
                end_s: START + width_s,
            }],
        },
        log: Vec::with_capacity(setup.sim.intervals() as usize + 1),
    };
    let out = simulate_with(&l, &ctrl, &mut hooks, None)
        .unwrap_or_else(|f| panic!("{name}: the plant diverged: {}", f.error));
    let rec = &out.recording;
    let mut during = Flags::<2>::default();
    let mut last_abnormal_s: f64 = 0.0;
    let mut max_abs_u: f64 = 0.0;
    let mut restarts = 0;
    for (t, u, f) in &hooks.log {
        restarts += f.envelope_restarted.iter().filter(|&&r| r).count();
        assert!(
            u.iter().all(|x| x.is_finite() && x.abs() <= 10.0),
            "{name}: u = {u} at t = {t}"
        );
        max_abs_u = max_abs_u.max(u.abs().max());
        if *t >= START && *t < START + width_s {
            or(&mut during, f);
        }
        if *t >= START && !f.is_nominal() {
            last_abnormal_s = *t;
        }
    }
    let mut last_outside_s = None;
    let mut final_max_e = [0.0f64; 2];
    for k in 0..rec.len() {
        let t = rec.t[k];
        for j in 0..2 {
            let e = rec.e[2 * k + j];
            if t >= START && (e <= rec.env_lo[2 * k + j] || e >= rec.env_hi[2 * k + j]) {
                last_outside_s = Some(t);
            }
            if t >= END_OF_RUN - 1.0 {
                final_max_e[j] = final_max_e[j].max(e.abs());
            }
        }
    }
    println!(
        "{name}: during {during:?}\n  last abnormal flags at {last_abnormal_s:.4} s, last outside the envelope at {last_outside_s:?} s, {restarts} restarts, max|u| {max_abs_u:.3} V, final max|e| {:.3e} {:.3e}", final_max_e[0], final_max_e[1]
    );
    Outcome {
        during,
        restarts,
        last_abnormal_s,
        last_outside_s,
        max_abs_u,
        final_max_e,
    }
}

/// The reference run without a fault: what "normal tracking" is.
fn normal() -> [f64; 2] {
    use std::sync::OnceLock;
    static N: OnceLock<[f64; 2]> = OnceLock::new();
    *N.get_or_init(|| {
        run(
            "no fault",
            Fault::SensorOffset {
                channel: Channel::Q,
                joint: 0,
                offset: 0.0,
            },
            0.1,
        )
        .final_max_e
    })
}

/// Recovery: flags nominal and the error inside the envelope within
/// `recovery_s` after the fault, and the final tracking within a factor 2 of
/// the fault-free run's.
fn assert_recovers(name: &str, o: &Outcome, width_s: f64, recovery_s: f64) {
    let end = START + width_s;
    println!(
        "{name}: recovered {:.3} s after the fault ended (flags {:.3} s), {} restarts",
        o.last_outside_s.map_or(0.0, |t| (t - end).max(0.0)),
        (o.last_abnormal_s - end).max(0.0),
        o.restarts
    );
    assert!(
        o.last_abnormal_s < end + recovery_s,
        "{name}: flags still abnormal at {} s (fault ended at {end} s)",
        o.last_abnormal_s
    );
    if let Some(t) = o.last_outside_s {
        assert!(
            t < end + recovery_s,
            "{name}: error outside the envelope at {t} s (fault ended at {end} s)"
        );
    }
    let n = normal();
    for j in 0..2 {
        assert!(
            o.final_max_e[j] <= 2.0 * n[j],
            "{name}: joint {}: final max|e| {:.3e} vs {:.3e} without the fault",
            j + 1,
            o.final_max_e[j],
            n[j]
        );
    }
    assert!(o.max_abs_u <= 10.0);
}

/// For the fault after which the error keeps leaving the envelope (see the
/// module docs): the plant stayed finite (`run` panics otherwise) and the
/// command bounded; print how it ended.
fn report_recovery(name: &str, o: &Outcome, width_s: f64) {
    assert!(o.max_abs_u <= 10.0);
    let n = normal();
    println!(
        "{name}: fault ended at {:.3} s; flags last abnormal at {:.3} s; last outside the envelope at {:?} s; {} restarts; final max|e| {:.3e} / {:.3e} rad (fault-free {:.3e} / {:.3e})",
        START + width_s,
        o.last_abnormal_s,
        o.last_outside_s,
        o.restarts,
        o.final_max_e[0],
        o.final_max_e[1],
        n[0],
        n[1]
    );
}

#[test]
fn nan_pressure_sample() {
    let fault = Fault::SensorValue {
        channel: Channel::P1,
        joint: 0,
        value: f64::NAN,
    };
    let o = run("NaN on P1 of joint 1 for 10 ms", fault, 0.01);
    assert!(o.during.nonfinite_input);
    assert_recovers("NaN", &o, 0.01, 1.0);
}

#[test]
fn infinite_angle_and_rate() {
    for (name, channel, joint, value) in [
        ("+inf on q2", Channel::Q, 1, f64::INFINITY),
        ("-inf on dq1", Channel::Dq, 0, f64::NEG_INFINITY),
    ] {
        let o = run(
            name,
            Fault::SensorValue {
                channel,
                joint,
                value,
            },
            0.005,
        );
        assert!(o.during.nonfinite_input, "{name}");
        assert_recovers(name, &o, 0.005, 1.0);
    }
}

#[test]
fn huge_pressure_reading() {
    let fault = Fault::SensorValue {
        channel: Channel::P2,
        joint: 1,
        value: 1e300,
    };
    let o = run("P2 of joint 2 reads 1e300 Pa for 5 ms", fault, 0.005);
    assert!(o.during.pressure_out_of_range[1] || o.during.nonfinite_internal);
    assert!(o.during.saturated[1] || o.during.nonfinite_internal);
    // The saturated 5 ms push the true error out of the envelope: restarted.
    assert!(o.restarts > 0, "the true error left the envelope");
    assert_recovers("huge", &o, 0.005, RESTART_RECOVERY_S);
}

#[test]
fn subnormal_angle_reading() {
    let fault = Fault::SensorValue {
        channel: Channel::Q,
        joint: 0,
        value: 5e-324,
    };
    // q1 reads ~0 rad against x1d ≈ 1 rad: far outside the envelope.
    let o = run("q1 reads 5e-324 rad for 2 ms", fault, 0.002);
    assert!(o.during.envelope_violated[0]);
    assert_recovers("subnormal", &o, 0.002, 1.5);
}

#[test]
fn pressure_reading_above_supply() {
    let fault = Fault::SensorOffset {
        channel: Channel::P1,
        joint: 0,
        offset: 12e6,
    };
    let o = run("P1 of joint 1 reads +12 MPa high for 20 ms", fault, 0.02);
    assert!(o.during.pressure_out_of_range[0]);
    assert!(o.restarts > 0, "the true error left the envelope");
    assert_recovers("pressure bias", &o, 0.02, RESTART_RECOVERY_S);
}

#[test]
fn torque_pulse_beyond_the_actuators_authority() {
    // D·P_s = 350 N·m on joint 2: a 600 N·m pulse drives a chamber to P_s
    // or P_r, φ1 loses its authority, the command saturates.
    let fault = Fault::TorquePulse {
        joint: 1,
        torque_nm: 600.0,
    };
    let o = run("600 N·m on joint 2 for 0.2 s", fault, 0.2);
    assert!(o.during.envelope_violated[1]);
    assert!(o.during.saturated[1]);
    assert!(o.during.phi1_floored[1], "no floored φ1 flagged");
    assert!(o.during.envelope_restarted[1]);
    // Not recovered from (see the module docs): reported only.
    report_recovery("authority", &o, 0.2);
}

#[test]
fn torque_pulse_pushes_the_error_out_of_the_envelope() {
    let fault = Fault::TorquePulse {
        joint: 0,
        torque_nm: -300.0,
    };
    let o = run("-300 N·m on joint 1 for 50 ms", fault, 0.05);
    assert!(o.during.envelope_violated[0] && o.during.envelope_restarted[0]);
    assert_recovers("pulse", &o, 0.05, RESTART_RECOVERY_S);
}

#[test]
fn stuck_valve() {
    let fault = Fault::ValveStuck { joint: 0, u_v: 0.0 };
    let o = run("valve of joint 1 stuck at 0 V for 0.2 s", fault, 0.2);
    assert!(o.during.envelope_violated[0] && o.during.envelope_restarted[0]);
    assert_recovers("stuck valve", &o, 0.2, RESTART_RECOVERY_S);
}

/// The switch works, and the check below could fail: with the policy off
/// (the clamp of SPEC.md 2.6 alone) the same stuck valve leaves the error
/// outside the envelope for seconds, where the restart recovers within
/// 0.4 s (measured with the observer estimator: last outside at 8.19 s, 4 s
/// after the fault; with the nominal estimator it stayed outside to the end
/// of the run, 0.014 rad on joint 1 over the last second against 0.010).
#[test]
fn without_the_restart_policy_a_stuck_valve_is_not_recovered() {
    let fault = Fault::ValveStuck { joint: 0, u_v: 0.0 };
    let o = run_with("stuck valve, clamp only", fault, 0.2, false);
    assert_eq!(o.restarts, 0);
    let last = o.last_outside_s.expect("the error left the envelope");
    assert!(last > START + 0.2 + 3.0, "last outside at {last} s");
}

/// A run that never leaves the envelope is the same, bit for bit, with the
/// restart policy on and off: the 20 s paper and heavy scenarios, every
/// recorded signal (q, u, e, ρ, z1–z3, …) and every metric.
#[test]
fn restart_policy_changes_nothing_inside_the_envelope() {
    for scenario in [Scenario::paper(), Scenario::heavy()] {
        let runs: Vec<_> = [true, false]
            .into_iter()
            .map(|restart| {
                let mut s = scenario.clone();
                s.ppf.restart = restart;
                s.sim.record_every = 1;
                let setup = s.build::<2>().unwrap();
                let (ctrl, envelope) = setup.controller_and_envelope(Variant::PpfRiseNn);
                let l = setup.closed_loop(&envelope, Variant::PpfRiseNn, Method::Rk4);
                simulate(&l, &ctrl, None).expect("shipped scenario runs")
            })
            .collect();
        let (on, off) = (&runs[0], &runs[1]);
        let name = &scenario.name;
        assert!(
            on.metrics.iter().all(|m| m.envelope_violations == 0),
            "{name}: the run left the envelope, the comparison means nothing"
        );
        assert_eq!(on.recording.len(), off.recording.len());
        let same_bits = |a: &[f64], b: &[f64]| {
            a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
        };
        assert!(
            same_bits(&on.recording.q, &off.recording.q),
            "{name}: q differs"
        );
        assert!(
            same_bits(&on.recording.u, &off.recording.u),
            "{name}: u differs"
        );
        assert_eq!(
            on.recording, off.recording,
            "{name}: a recorded signal differs"
        );
        assert_eq!(on.metrics, off.metrics, "{name}: metrics differ");
        assert!(
            same_bits(&on.final_state, &off.final_state),
            "{name}: final state differs"
        );
    }
}

#[test]
fn sensor_step() {
    let fault = Fault::SensorOffset {
        channel: Channel::Q,
        joint: 1,
        offset: 0.05,
    };
    let o = run("q2 reads 0.05 rad high for 0.1 s", fault, 0.1);
    assert!(o.during.envelope_violated[1]);
    assert_recovers("sensor step", &o, 0.1, 1.0);
}
