//! Computed-torque control of a rigid arm on joint torques: the second
//! control law the closed loop runs (with [`crate::torque_arm::TorqueArm`]).
//!
//! ```text
//! e = q − qd,  ė = q̇ − q̇d,  v = q̈d − Kd ė − Kp e
//! τ = M̂(q) v + Ĉ(q, q̇) q̇ + Ĝ(q) + T̂f(q̇)        (the nominal inverse dynamics)
//! u = clamp(τ, −τ_max, τ_max)                    (hydro_core::clip_command)
//! ```
//!
//! A non-finite τ gives the zero torque with `NONFINITE_INTERNAL` and no
//! joint `SATURATED` ([`hydro_core::clip_command`]).
//!
//! On an exact model and without saturation the error obeys
//! ë + Kd ė + Kp e = 0 between samples (up to the zero-order hold), which
//! is exponentially stable for Kp, Kd > 0.
//!
//! # From a scenario
//! [`run_scenario`] (the `computed-torque` entry of [`crate::laws::LAWS`]:
//! `hydro run --controller computed-torque`, Python's
//! `simulate(s, "computed-torque")`) runs the law with [`GAINS`] on the
//! scenario's nominal model, driving [`TorqueArm`] (the scenario's true arm
//! and its disturbance torque τ1, without the hydraulics) from the
//! scenario's q(0), q̇(0) along its reference, through the loop of every
//! run ([`crate::run::simulate`]); the metrics are measured against the
//! scenario's PPF envelope.

use crate::run::{simulate, Law, LawSignals, Method, Progress, RunOutput};
use crate::scenario::{Scenario, ScenarioError, Setup};
use crate::stepping::{Parts, Stepping};
use crate::study::StudyError;
use crate::torque_arm::{JointState, TorqueArm};
use hydro_core::na::SVector;
use hydro_core::{
    clip_command, ArmDynamics, Command, ConfigError, Controller, Flags, Measurement, PlanarArm,
    Reference, StepFlags, Telemetry,
};
use std::time::Instant;

/// The telemetry of [`ComputedTorque`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ComputedTorqueTelemetry<const N: usize> {
    /// Tracking error e = q − qd (rad).
    pub e: SVector<f64, N>,
    /// Its rate ė = q̇ − q̇d (rad/s).
    pub de: SVector<f64, N>,
    /// The torque before saturation, τ (N·m).
    pub tau_unsat: SVector<f64, N>,
    /// `NONFINITE_INPUT`, `NONFINITE_INTERNAL` and `SATURATED`; nothing
    /// else is ever set.
    pub flags: Flags<N>,
}

impl<const N: usize> Default for ComputedTorqueTelemetry<N> {
    fn default() -> Self {
        Self {
            e: SVector::zeros(),
            de: SVector::zeros(),
            tau_unsat: SVector::zeros(),
            flags: Flags::default(),
        }
    }
}

impl<const N: usize> Telemetry<N> for ComputedTorqueTelemetry<N> {
    fn saturated(&self, i: usize) -> bool {
        self.flags.saturated(i)
    }
    fn is_safe_command(&self) -> bool {
        self.flags.is_safe_command()
    }
}

/// z1 = e and z2 = ė (no error transform); the rest by default.
impl<const N: usize> LawSignals<N> for ComputedTorqueTelemetry<N> {
    fn z1(&self) -> SVector<f64, N> {
        self.e
    }
    fn z2(&self) -> SVector<f64, N> {
        self.de
    }
}

/// The computed-torque law on a nominal model `B`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ComputedTorque<B, const N: usize> {
    model: B,
    kp: SVector<f64, N>,
    kd: SVector<f64, N>,
    limit: SVector<f64, N>,
}

impl<B: ArmDynamics<f64, N>, const N: usize> ComputedTorque<B, N> {
    /// The law with gains `kp` (1/s²), `kd` (1/s) and torque limit (N·m).
    ///
    /// # Errors
    /// `NonFinite`/`Negative` for the gains (`computed_torque.kp`,
    /// `computed_torque.kd`), `NonPositive("computed_torque.limit")`.
    pub fn new(
        model: B,
        kp: SVector<f64, N>,
        kd: SVector<f64, N>,
        limit: SVector<f64, N>,
    ) -> Result<Self, ConfigError> {
        let check = |v: &SVector<f64, N>, field: &'static str, positive: bool| {
            for x in v.iter() {
                if !x.is_finite() {
                    return Err(ConfigError::NonFinite(field));
                }
                if positive && *x <= 0.0 {
                    return Err(ConfigError::NonPositive(field));
                }
                if *x < 0.0 {
                    return Err(ConfigError::Negative(field));
                }
            }
            Ok(())
        };
        check(&kp, "computed_torque.kp", false)?;
        check(&kd, "computed_torque.kd", false)?;
        check(&limit, "computed_torque.limit", true)?;
        Ok(Self {
            model,
            kp,
            kd,
            limit,
        })
    }
}

impl<B: ArmDynamics<f64, N>, const N: usize> Controller<f64, N> for ComputedTorque<B, N> {
    type State = ();
    type Telemetry = ComputedTorqueTelemetry<N>;

    fn init_state(&self) {}

    /// The law above; a non-finite measurement or reference gives a zero
    /// torque with `nonfinite_input`, a non-finite τ a zero torque with
    /// `nonfinite_internal` and no joint saturated. The telemetry carries e, ė and the
    /// unsaturated τ.
    fn update(
        &self,
        _state: &mut (),
        m: &Measurement<f64, N>,
        r: &Reference<f64, N>,
        _t: f64,
        _dt: f64,
    ) -> Command<f64, N, ComputedTorqueTelemetry<N>> {
        let mut telemetry = ComputedTorqueTelemetry::default();
        if !(m.is_finite() && r.is_finite()) {
            telemetry.flags.step |= StepFlags::NONFINITE_INPUT;
            return Command {
                u: SVector::zeros(),
                telemetry,
            };
        }
        let e = m.q - r.q;
        let de = m.dq - r.dq;
        let v = r.ddq - self.kd.component_mul(&de) - self.kp.component_mul(&e);
        let tau = self.model.inverse_dynamics(&m.q, &m.dq, &v);
        let u = clip_command(&tau, &self.limit, &mut telemetry.flags);
        telemetry.e = e;
        telemetry.de = de;
        telemetry.tau_unsat = tau;
        Command { u, telemetry }
    }
}

impl<B: ArmDynamics<f64, N>, const N: usize> Law<N> for ComputedTorque<B, N> {
    fn has_network(&self) -> bool {
        false
    }
}

/// The gains of [`run_scenario`], the same on every joint: Kp = 10⁴ 1/s²,
/// Kd = 200 1/s (ë + 200 ė + 10⁴ e = 0: a double pole at −100 rad/s,
/// ω T_s = 0.01 at the shipped T_s), and the torque limit 10⁵ N·m. On a
/// nominal model of 60 % the law leaves about (0.4 (G + Tf) + τ1)/(0.6 M
/// Kp) as tracking error: stiff gains keep that to a few mrad on the
/// shipped arms (τ1 aside: the law has no disturbance rejection).
pub const GAINS: (f64, f64, f64) = (1e4, 200.0, 1e5);

/// Runs computed torque with [`GAINS`] on `scenario` (see the module
/// docs); returns the run and the wall time of the simulation alone (s).
/// `progress` as for [`crate::run::simulate`].
///
/// # Errors
/// [`StudyError::Scenario`] for an invalid scenario,
/// [`StudyError::Simulation`] (with the partial run) if the run fails.
pub fn run_scenario(
    scenario: &Scenario,
    method: Method,
    progress: Progress<'_>,
) -> Result<(RunOutput, f64), StudyError> {
    crate::with_joints!(scenario.joints(), N => run_n::<N>(scenario, method, progress))?
}

/// Computed torque's closed-loop parts on a scenario's setup: the torque
/// arm of its true arm and τ1, the law on its nominal model with
/// [`GAINS`], the scenario's trajectory, envelope (for the metrics), q(0),
/// q̇(0) and sampling. The batch run ([`run_scenario`]) and the stepper
/// ([`start`]) are made from it.
pub fn parts<const N: usize>(
    setup: &Setup<N>,
) -> Parts<TorqueArm<PlanarArm<f64, N>, N>, ComputedTorque<PlanarArm<f64, N>, N>, N> {
    let (_, envelope) = setup.controller_and_envelope(hydro_core::Variant::Rise);
    let (kp, kd, limit) = GAINS;
    // Constant, valid gains: `new` cannot fail (a test checks it).
    let law = ComputedTorque::new(
        setup.nominal,
        SVector::repeat(kp),
        SVector::repeat(kd),
        SVector::repeat(limit),
    )
    .unwrap_or_else(|e| unreachable!("computed torque's gains: {e}"));
    Parts {
        plant: TorqueArm {
            arm: setup.plant.arm,
            tau1: setup.plant.disturbance.tau1,
        },
        nominal: setup.nominal,
        trajectory: setup.trajectory,
        envelope,
        x0: JointState {
            q: setup.x0.q,
            dq: setup.x0.dq,
        },
        sim: setup.sim,
        supply_acceleration: false,
        controller: law,
        command_limit: SVector::repeat(limit),
    }
}

fn run_n<const N: usize>(
    scenario: &Scenario,
    method: Method,
    progress: Progress<'_>,
) -> Result<(RunOutput, f64), StudyError> {
    let parts = parts::<N>(&scenario.build::<N>()?);
    let l = parts.closed_loop(method);
    let start = Instant::now();
    let out = simulate(&l, &parts.controller, progress).map_err(StudyError::Simulation)?;
    Ok((out, start.elapsed().as_secs_f64()))
}

/// Computed torque on `scenario`, one sample at a time (see
/// [`crate::stepping::start`] for `q0` and `duration_s`).
///
/// # Errors
/// As [`crate::stepping::start`].
pub fn start(
    scenario: &Scenario,
    q0: Option<&[f64]>,
    duration_s: Option<f64>,
) -> Result<Box<dyn Stepping>, ScenarioError> {
    crate::with_joints!(scenario.joints(), N => {
        crate::stepping::start(scenario, q0, duration_s, parts::<N>)?
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use hydro_core::na::Vector2;
    use hydro_core::{paper, JointFlags};

    fn sample(q: [f64; 2]) -> (Measurement<f64, 2>, Reference<f64, 2>) {
        let z = Vector2::zeros();
        let m = Measurement {
            q: Vector2::from(q),
            dq: z,
            p1: z,
            p2: z,
        };
        (m, Reference::constant(z))
    }

    #[test]
    fn the_scenario_gains_are_valid() {
        let (kp, kd, limit) = GAINS;
        let v = |x| Vector2::repeat(x);
        assert!(ComputedTorque::new(paper::nominal_arm::<f64>(), v(kp), v(kd), v(limit)).is_ok());
    }

    #[test]
    fn an_infinite_torque_gives_zero_torque_and_no_saturation() {
        // Kp = 1e308 on joint 1: Kp e overflows, so v and τ = M̂ v + … are
        // ±∞ on both joints.
        let law = ComputedTorque::new(
            paper::nominal_arm::<f64>(),
            Vector2::new(1e308, 0.0),
            Vector2::zeros(),
            Vector2::repeat(100.0),
        )
        .unwrap();
        let (m, r) = sample([10.0, 0.0]);
        let cmd = law.update(&mut (), &m, &r, 0.0, 1e-3);
        assert!(cmd.telemetry.tau_unsat.iter().any(|t| t.is_infinite()));
        assert_eq!(cmd.u, Vector2::zeros());
        let f = cmd.telemetry.flags;
        assert!(f.step.contains(StepFlags::NONFINITE_INTERNAL) && f.is_safe_command());
        assert!(!f.any_joint(JointFlags::SATURATED), "{f:?}");
    }

    #[test]
    fn a_finite_torque_is_clipped_per_joint() {
        let law = ComputedTorque::new(
            paper::nominal_arm::<f64>(),
            Vector2::repeat(1e4),
            Vector2::repeat(200.0),
            Vector2::new(1.0, 1e9),
        )
        .unwrap();
        let (m, r) = sample([0.1, 0.1]);
        let cmd = law.update(&mut (), &m, &r, 0.0, 1e-3);
        let tau = cmd.telemetry.tau_unsat;
        assert!(tau[0].abs() > 1.0 && tau[1].abs() < 1e9, "{tau:?}");
        assert_eq!(cmd.u, Vector2::new(tau[0].signum(), tau[1]));
        assert!(cmd.telemetry.saturated(0) && !cmd.telemetry.saturated(1));
        assert!(!cmd.telemetry.flags.is_safe_command());
    }
}
