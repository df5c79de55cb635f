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
    /// within the valve limit; faults are reported in the telemetry.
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

/// Clips a law's raw command to its limits, the last step of every law
/// without a saturation path of its own (PD, computed torque, a Python
/// callable law; PPF-RISE-NN saturates inside its own update):
///
/// ```text
/// every u_raw,i finite:  u_i = clamp(u_raw,i, −limit_i, limit_i),
///                        SATURATED on joint i iff |u_raw,i| > limit_i
/// some u_raw,i not:      u = 0 (the safe command), NONFINITE_INTERNAL,
///                        SATURATED on no joint
/// ```
///
/// A command with one non-finite component is unusable as a whole (it
/// came from an overflow or a NaN in the law), so every joint gets the safe
/// command, and no joint reports saturation: nothing was clipped.
/// `SATURATED` is set or cleared on every joint and `NONFINITE_INTERNAL`
/// only added; the other flags are left as they are. `limit` must be
/// positive (the laws validate it); the function never panics.
///
/// ```
/// use hydro_core::{clip_command, na::Vector2, Flags, JointFlags, StepFlags};
/// let limit = Vector2::new(5.0, 5.0);
/// let mut f = Flags::<2>::default();
/// let u = clip_command(&Vector2::new(7.0, -1.0), &limit, &mut f);
/// assert_eq!(u, Vector2::new(5.0, -1.0));
/// assert!(f.saturated(0) && !f.saturated(1));
/// let u = clip_command(&Vector2::new(f64::INFINITY, -1.0), &limit, &mut f);
/// assert_eq!(u, Vector2::zeros());
/// assert!(f.step.contains(StepFlags::NONFINITE_INTERNAL));
/// assert!(!f.any_joint(JointFlags::SATURATED));
/// ```
pub fn clip_command<T: Real, const N: usize>(
    u_raw: &SVector<T, N>,
    limit: &SVector<T, N>,
    flags: &mut Flags<N>,
) -> SVector<T, N> {
    let finite = u_raw.iter().all(|x| x.is_finite());
    let mut u: SVector<T, N> = SVector::zeros();
    for ((ui, f), (raw, lim)) in u
        .iter_mut()
        .zip(flags.joint.iter_mut())
        .zip(u_raw.iter().zip(limit.iter()))
    {
        if finite {
            *ui = clamp(*raw, -*lim, *lim);
        }
        f.set(JointFlags::SATURATED, finite && raw.abs() > *lim);
    }
    if !finite {
        flags.step |= StepFlags::NONFINITE_INTERNAL;
    }
    u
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
    /// `NONFINITE_INPUT`, `NONFINITE_INTERNAL` (with no joint `SATURATED`:
    /// the command is the safe one) and `SATURATED` as for the PPF-RISE-NN
    /// law; nothing else is ever set.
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
        let u = clip_command(&u_unsat, &self.limit, &mut telemetry.flags);
        telemetry.e = e;
        telemetry.u_unsat = u_unsat;
        Command { u, telemetry }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    fn pd() -> PdController<f64, 2> {
        PdController::new(
            Vector2::new(10.0, 1e308),
            Vector2::new(1.0, 1.0),
            Vector2::new(5.0, 5.0),
        )
        .unwrap()
    }

    fn sample(q: [f64; 2]) -> (Measurement<f64, 2>, Reference<f64, 2>) {
        let z = Vector2::zeros();
        let m = Measurement {
            q: Vector2::from(q),
            dq: z,
            p1: z,
            p2: z,
        };
        let r = Reference {
            q: z,
            dq: z,
            ddq: z,
            dddq: z,
        };
        (m, r)
    }

    #[test]
    fn pd_law_clips_and_flags_each_joint() {
        let ctrl = pd();
        let (m, r) = sample([0.1, 0.0]);
        let cmd = ctrl.update(&mut (), &m, &r, 0.0, 1e-3);
        assert_eq!(cmd.u, Vector2::new(-1.0, 0.0));
        assert!(cmd.telemetry.flags.is_nominal());
        let (m, r) = sample([1.0, 0.0]);
        let cmd = ctrl.update(&mut (), &m, &r, 0.0, 1e-3);
        assert_eq!(cmd.u, Vector2::new(-5.0, 0.0));
        assert!(cmd.telemetry.saturated(0) && !cmd.telemetry.saturated(1));
        assert_eq!(cmd.telemetry.u_unsat[0], -10.0);
    }

    #[test]
    fn pd_overflow_gives_the_safe_command_without_saturation() {
        // kp = 1e308 on joint 1: u_unsat overflows to -inf.
        let ctrl = pd();
        let (m, r) = sample([1.0, 10.0]);
        let cmd = ctrl.update(&mut (), &m, &r, 0.0, 1e-3);
        assert_eq!(cmd.u, Vector2::zeros());
        let f = &cmd.telemetry.flags;
        assert!(f.step.contains(StepFlags::NONFINITE_INTERNAL) && cmd.telemetry.is_safe_command());
        assert!(!f.any_joint(JointFlags::SATURATED), "{f:?}");
        let (mut m, r) = sample([0.0, 0.0]);
        m.dq[0] = f64::NAN;
        let cmd = ctrl.update(&mut (), &m, &r, 0.0, 1e-3);
        assert_eq!(cmd.u, Vector2::zeros());
        assert!(cmd
            .telemetry
            .flags
            .step
            .contains(StepFlags::NONFINITE_INPUT));
    }

    #[test]
    fn clip_command_clamps_flags_and_falls_back_on_a_non_finite_command() {
        let limit = Vector2::new(5.0, 2.0);
        // A stale SATURATED and an unrelated step flag: the first is
        // recomputed on every joint, the second kept.
        let mut f = Flags::<2>::default();
        f.joint[1] |= JointFlags::SATURATED;
        f.step |= StepFlags::NONFINITE_INPUT;
        let u = clip_command(&Vector2::new(-6.0, 2.0), &limit, &mut f);
        assert_eq!(u, Vector2::new(-5.0, 2.0));
        assert!(f.saturated(0) && !f.saturated(1), "{f:?}");
        assert!(!f.step.contains(StepFlags::NONFINITE_INTERNAL));
        assert!(f.step.contains(StepFlags::NONFINITE_INPUT));
        for bad in [f64::INFINITY, f64::NEG_INFINITY, f64::NAN] {
            let mut f = Flags::<2>::default();
            let u = clip_command(&Vector2::new(9.0, bad), &limit, &mut f);
            assert_eq!(u, Vector2::zeros(), "{bad}");
            assert!(f.step.contains(StepFlags::NONFINITE_INTERNAL), "{bad}");
            assert!(!f.any_joint(JointFlags::SATURATED), "{bad}: {f:?}");
        }
        // f32 as on the firmware.
        let mut f = Flags::<1>::default();
        let u = clip_command(
            &nalgebra::Vector1::new(3.5f32),
            &nalgebra::Vector1::new(1.0f32),
            &mut f,
        );
        assert_eq!((u[0], f.saturated(0)), (1.0, true));
    }
}
