//! The controller interface shared by every control law [A1.1], and a PD
//! baseline as its second implementation.
//!
//! The controller is an immutable value built from a validated
//! configuration; its mutable state is a separate value owned by the caller,
//! which makes reset, bumpless gain changes and batch runs trivial. Each
//! update returns the command and the law's own telemetry
//! ([`Controller::Telemetry`]); what a generic loop needs from any law's
//! telemetry (saturation, a latched safe stop, a replaced command) is the
//! [`Telemetry`] trait.

// The PD law indexes its gain and limit vectors by joint 0..N: in range by
// construction.
#![allow(clippy::indexing_slicing)]

use crate::error::{check, ConfigError};
use crate::real::{clamp, Real};
use crate::signals::{Command, Diagnostics, Flags, JointFlags, Measurement, Reference, StepFlags};
use crate::supervisor::LatchReason;
use nalgebra::SVector;

/// What a generic loop reads from any law's telemetry.
pub trait Telemetry<const N: usize>: Clone + core::fmt::Debug {
    /// Whether joint `i`'s command was clipped at its limit (`false` for a
    /// joint out of range).
    fn saturated(&self, i: usize) -> bool;
    /// The safe stop the law latched, if any (it stays until reset).
    /// Default: none (a law without a supervisor).
    fn latched(&self) -> Option<LatchReason> {
        None
    }
    /// Whether the command was replaced by the law's safe command because
    /// an input or intermediate was unusable.
    fn is_safe_command(&self) -> bool;
}

impl<T: Real, const N: usize> Telemetry<N> for Diagnostics<T, N> {
    fn saturated(&self, i: usize) -> bool {
        self.flags.saturated(i)
    }
    fn latched(&self) -> Option<LatchReason> {
        self.flags.latched
    }
    fn is_safe_command(&self) -> bool {
        self.flags.is_safe_command()
    }
}

/// A discrete-time joint controller.
pub trait Controller<T: Real, const N: usize> {
    /// The controller's mutable state (integrals, adaptive weights, latched values).
    type State: Clone;
    /// What one update reports besides the command: the law's own signals
    /// and flags ([`Diagnostics`] for the PPF-RISE-NN law and its baselines).
    type Telemetry: Telemetry<N>;

    /// A fresh state, as at t = 0.
    fn init_state(&self) -> Self::State;

    /// One control step at time `t` (s since the controller started) over
    /// the sample period `dt` (s) that its own states then advance by.
    ///
    /// Never panics, never allocates, and always returns a finite command
    /// within the valve limit; faults are reported in the diagnostics.
    fn update(
        &self,
        state: &mut Self::State,
        m: &Measurement<T, N>,
        r: &Reference<T, N>,
        t: T,
        dt: T,
    ) -> Command<T, N, Self::Telemetry>;

    /// [`update`](Self::update) with a measured joint acceleration q̈
    /// (rad/s²), for laws that use one (an accelerometer; in simulation, the
    /// plant's true q̈). The default ignores it and calls `update`.
    fn update_with_acceleration(
        &self,
        state: &mut Self::State,
        m: &Measurement<T, N>,
        r: &Reference<T, N>,
        t: T,
        dt: T,
        ddq: &SVector<T, N>,
    ) -> Command<T, N, Self::Telemetry> {
        let _ = ddq;
        self.update(state, m, r, t, dt)
    }
}

/// A joint-space PD law on the valve, u = −kp e − kd ė (saturated): the
/// simplest baseline, and the second implementation of [`Controller`].
///
/// ```
/// use hydro_core::{na::Vector1, Controller, Measurement, PdController, Reference};
/// let pd = PdController::new(Vector1::new(20.0), Vector1::new(1.0), Vector1::new(10.0))?;
/// let m = Measurement { q: Vector1::new(0.1), dq: Vector1::zeros(),
///                       p1: Vector1::zeros(), p2: Vector1::zeros() };
/// let cmd = pd.update(&mut (), &m, &Reference::constant(Vector1::zeros()), 0.0, 1e-3);
/// assert_eq!(cmd.u[0], -2.0);
/// # Ok::<(), hydro_core::ConfigError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PdController<T: Real, const N: usize> {
    kp: SVector<T, N>,
    kd: SVector<T, N>,
    limit: SVector<T, N>,
}

impl<T: Real, const N: usize> PdController<T, N> {
    /// A PD law with gains `kp` (V/rad), `kd` (V·s/rad) and valve limit (V).
    ///
    /// # Errors
    /// `NonFinite`/`Negative` for the gains, `NonPositive("valve_limit_v")`.
    pub fn new(
        kp: SVector<T, N>,
        kd: SVector<T, N>,
        limit: SVector<T, N>,
    ) -> Result<Self, ConfigError> {
        check::all_non_negative(&kp, "pd.kp")?;
        check::all_non_negative(&kd, "pd.kd")?;
        check::all_positive(&limit, "valve_limit_v")?;
        Ok(Self { kp, kd, limit })
    }
}

/// The telemetry of [`PdController`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PdTelemetry<T: Real, const N: usize> {
    /// Tracking error e = q − q_d (rad).
    pub e: SVector<T, N>,
    /// The command before saturation (V).
    pub u_unsat: SVector<T, N>,
    /// `NONFINITE_INPUT`, `NONFINITE_INTERNAL` and `SATURATED` as for the
    /// PPF-RISE-NN law; nothing else is ever set.
    pub flags: Flags<N>,
}

impl<T: Real, const N: usize> Default for PdTelemetry<T, N> {
    fn default() -> Self {
        Self {
            e: SVector::zeros(),
            u_unsat: SVector::zeros(),
            flags: Flags::default(),
        }
    }
}

impl<T: Real, const N: usize> Telemetry<N> for PdTelemetry<T, N> {
    fn saturated(&self, i: usize) -> bool {
        self.flags.saturated(i)
    }
    fn is_safe_command(&self) -> bool {
        self.flags.is_safe_command()
    }
}

impl<T: Real, const N: usize> Controller<T, N> for PdController<T, N> {
    type State = ();
    type Telemetry = PdTelemetry<T, N>;

    fn init_state(&self) {}

    fn update(
        &self,
        _state: &mut (),
        m: &Measurement<T, N>,
        r: &Reference<T, N>,
        _t: T,
        _dt: T,
    ) -> Command<T, N, PdTelemetry<T, N>> {
        let mut telemetry = PdTelemetry::default();
        if !(m.is_finite() && r.is_finite()) {
            telemetry.flags.step |= StepFlags::NONFINITE_INPUT;
            return Command {
                u: SVector::zeros(),
                telemetry,
            };
        }
        let e = m.q - r.q;
        let u_unsat = -self.kp.component_mul(&e) - self.kd.component_mul(&(m.dq - r.dq));
        let mut u = SVector::zeros();
        for i in 0..N {
            let lim = self.limit[i];
            u[i] = clamp(u_unsat[i], -lim, lim);
            telemetry.flags.joint[i].set(
                JointFlags::SATURATED,
                u_unsat[i].abs() > lim || !u_unsat[i].is_finite(),
            );
        }
        if !u_unsat.iter().all(|x| x.is_finite()) {
            telemetry.flags.step |= StepFlags::NONFINITE_INTERNAL;
            u = SVector::zeros();
        }
        telemetry.e = e;
        telemetry.u_unsat = u_unsat;
        Command { u, telemetry }
    }
}
