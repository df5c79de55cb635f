//! The supervisor: a latched safe stop when the envelope cannot be regained
//! (not in the paper).
//!
//! At every step the supervisor watches what the law did, per joint, and
//! latches when one of its criteria fires; from then on the controller
//! returns the [`SafeMode`] command instead of the law's, none of the law's
//! states advance, and [`Flags::latched`](crate::Flags::latched) names the
//! reason, until the state is reset ([`ControllerState::reset`](crate::ControllerState::reset)).
//!
//! "use" is |λ_i|/δ_i (|e_i| over the envelope's half-width on its side):
//! outside the envelope (17) means use ≥ 1, *well outside* use > 1 + h_x.
//! The identity-transform variants (RISE-NN, RISE) have no envelope in
//! their law: for them only the error limit, the joint range and input
//! faults apply.
//!
//! | criterion | fires when | field |
//! |---|---|---|
//! | [`LatchReason::ErrorLimit`] | \|e_i\| > e_max,i | `max_error_rad` |
//! | [`LatchReason::JointRange`] | q_i leaves [q_min,i, q_max,i] | `q_min_rad`, `q_max_rad` |
//! | [`LatchReason::Stuck`] | outside without a break for two consecutive windows of T_s/2 at the end of each of which the error is well outside and its use did not fall by 10 % (`PROGRESS`) within it | `max_stuck_s` |
//! | [`LatchReason::Outside`] | outside without a break for longer than T_o, progress or not | `max_outside_s` |
//! | [`LatchReason::RepeatedExits`] | the n_x-th exit within W_x (n_x ≤ [`EXIT_CAPACITY`]); an exit is a rise of the use above 1 + h_x after it was below 1, so grazing the edge does not count | `max_exits`, `exit_window_s`, `exit_margin` |
//! | [`LatchReason::OutsideShare`] | the share of time well outside (a first-order average of the indicator over W_o) exceeds s_o: an error that swings far out and back | `max_outside_share`, `outside_window_s` |
//! | [`LatchReason::Saturation`] | the share of time the valve is saturated while the error is outside (first order over W_s) exceeds s_max | `max_saturated_share`, `saturation_window_s` |
//! | [`LatchReason::InputFault`] | every step has had the safe command (non-finite or implausible input, non-finite intermediate) for longer than T_f | `max_fault_s` |
//!
//! The safe modes: [`SafeMode::CloseValve`] (the default; u = 0: a
//! closed-centre valve locks the actuator up to its leakage and the oil's
//! compliance, with no feedback that could destabilise) and
//! [`SafeMode::HoldPosition`],
//! u = sat(−k_p (q − q_hold) − k_d q̇) with q_hold the measured position at
//! the latch: a valve-level position loop that needs no model (the flow
//! the valve passes moves the actuator, so the loop's gain is k_p times the
//! valve's flow gain). It holds tighter than the closed valve on most
//! plants, but it is a feedback loop: with very soft oil or a delayed
//! measurement it can oscillate (measured in `docs/edge-safety.md`).
//!
//! A run that never meets a criterion is not touched: the supervisor only
//! observes. Why these criteria and defaults, and what they measured:
//! `docs/edge-safety.md`.

// Indices here are joints 0..N into the fixed-size vectors and per-joint
// arrays of the configuration and the state: in range by construction.
#![allow(clippy::indexing_slicing)]

use crate::error::{check, ConfigError};
use crate::real::{c, clamp, max, min, Real};
use crate::signals::JointFlags;
use nalgebra::SVector;

/// Why the supervisor latched (the joint is 0-based).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum LatchReason {
    /// |e| exceeded `max_error_rad`.
    ErrorLimit {
        /// The joint.
        joint: usize,
    },
    /// q left [`q_min_rad`, `q_max_rad`].
    JointRange {
        /// The joint.
        joint: usize,
    },
    /// The error stayed outside the envelope without coming back for
    /// `max_stuck_s`.
    Stuck {
        /// The joint.
        joint: usize,
    },
    /// The error stayed outside the envelope for longer than `max_outside_s`.
    Outside {
        /// The joint.
        joint: usize,
    },
    /// The error left the envelope `max_exits` times within about `exit_window_s`.
    RepeatedExits {
        /// The joint.
        joint: usize,
    },
    /// The error was well outside the envelope (use above 1 + h_x) for more
    /// than `max_outside_share` of `outside_window_s`.
    OutsideShare {
        /// The joint.
        joint: usize,
    },
    /// The valve was saturated while the error was outside for more than
    /// `max_saturated_share` of `saturation_window_s`.
    Saturation {
        /// The joint.
        joint: usize,
    },
    /// Every step for longer than `max_fault_s` got the safe command
    /// (non-finite or implausible input, non-finite intermediate); the
    /// joint is 0.
    InputFault {
        /// The joint (0: the fault is not a joint's).
        joint: usize,
    },
}

impl LatchReason {
    /// A short name: `error-limit`, `joint-range`, `stuck`, `outside`,
    /// `repeated-exits`, `outside-share`, `saturation`, `input-fault`.
    ///
    /// ```
    /// use hydro_core::supervisor::LatchReason;
    /// let r = LatchReason::Saturation { joint: 1 };
    /// assert_eq!((r.name(), r.joint()), ("saturation", 1));
    /// ```
    pub fn name(&self) -> &'static str {
        match self {
            LatchReason::ErrorLimit { .. } => "error-limit",
            LatchReason::JointRange { .. } => "joint-range",
            LatchReason::Stuck { .. } => "stuck",
            LatchReason::Outside { .. } => "outside",
            LatchReason::RepeatedExits { .. } => "repeated-exits",
            LatchReason::OutsideShare { .. } => "outside-share",
            LatchReason::Saturation { .. } => "saturation",
            LatchReason::InputFault { .. } => "input-fault",
        }
    }

    /// The joint whose signal fired the criterion (0-based).
    pub fn joint(&self) -> usize {
        match *self {
            LatchReason::ErrorLimit { joint }
            | LatchReason::JointRange { joint }
            | LatchReason::Stuck { joint }
            | LatchReason::Outside { joint }
            | LatchReason::RepeatedExits { joint }
            | LatchReason::OutsideShare { joint }
            | LatchReason::Saturation { joint }
            | LatchReason::InputFault { joint } => joint,
        }
    }
}

/// What the controller commands once latched.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(rename_all = "kebab-case", deny_unknown_fields)
)]
pub enum SafeMode<T: Real, const N: usize> {
    /// u = 0 V on every joint.
    CloseValve,
    /// u = sat(−k_p (q − q_hold) − k_d q̇) per joint, within ±`limit_v`.
    HoldPosition {
        /// k_p (V/rad), non-negative.
        kp_v_per_rad: SVector<T, N>,
        /// k_d (V·s/rad), non-negative.
        kd_v_s_per_rad: SVector<T, N>,
        /// The safe command's limit (V), positive (and at most the valve's).
        limit_v: SVector<T, N>,
    },
}

impl<T: Real, const N: usize> SafeMode<T, N> {
    /// The hold with conservative gains for an envelope and a valve limit:
    /// k_p = half the valve limit per initial envelope half-width
    /// max(δ, δ̄) μ0, k_d = [`HOLD_DAMPING_S`] k_p, within half the valve
    /// limit.
    ///
    /// ```
    /// use hydro_core::{na::Vector2, supervisor::SafeMode, PpfConfig};
    /// let h = SafeMode::<f64, 2>::hold_for_envelope(&PpfConfig::paper(), &Vector2::repeat(10.0));
    /// let SafeMode::HoldPosition { kp_v_per_rad, .. } = h else { panic!() };
    /// assert!((kp_v_per_rad[0] - 31.25).abs() < 1e-12); // 0.5 · 10 V / (0.2 · 0.8 rad)
    /// ```
    pub fn hold_for_envelope(ppf: &crate::PpfConfig<T, N>, valve_limit_v: &SVector<T, N>) -> Self {
        let width = SVector::from_fn(|i, _| ppf.delta_low[i].max(ppf.delta_up[i]) * ppf.mu0);
        let half: T = c(0.5);
        let kp = valve_limit_v.component_div(&width) * half;
        SafeMode::HoldPosition {
            kp_v_per_rad: kp,
            kd_v_s_per_rad: kp * c::<T>(HOLD_DAMPING_S),
            limit_v: valve_limit_v * half,
        }
    }
}

/// The supervisor's criteria and safe mode (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct SupervisorConfig<T: Real, const N: usize> {
    /// Whether the supervisor acts at all.
    #[cfg_attr(feature = "serde", serde(default = "defaults::enabled"))]
    pub enabled: bool,
    /// e_max per joint (rad), positive (may be infinite: off).
    #[cfg_attr(feature = "serde", serde(default = "defaults::unbounded"))]
    pub max_error_rad: SVector<T, N>,
    /// The joint range (rad): q_min < q_max, either may be infinite.
    pub q_min_rad: SVector<T, N>,
    /// Upper end of the joint range (rad).
    pub q_max_rad: SVector<T, N>,
    /// h_x ≥ 0: an exit counts, and a step is "well outside", once the use
    /// exceeds 1 + h_x.
    #[cfg_attr(feature = "serde", serde(default = "defaults::exit_margin"))]
    pub exit_margin: T,
    /// T_s (s), positive (infinite: off).
    #[cfg_attr(feature = "serde", serde(default = "defaults::max_stuck_s"))]
    pub max_stuck_s: T,
    /// T_o (s), positive (infinite: off).
    #[cfg_attr(feature = "serde", serde(default = "defaults::max_outside_s"))]
    pub max_outside_s: T,
    /// n_x in 1..=[`EXIT_CAPACITY`].
    #[cfg_attr(feature = "serde", serde(default = "defaults::max_exits"))]
    pub max_exits: usize,
    /// W_x (s), positive.
    #[cfg_attr(feature = "serde", serde(default = "defaults::exit_window_s"))]
    pub exit_window_s: T,
    /// s_o in (0, 1] (1: off).
    #[cfg_attr(feature = "serde", serde(default = "defaults::max_outside_share"))]
    pub max_outside_share: T,
    /// W_o (s), positive.
    #[cfg_attr(feature = "serde", serde(default = "defaults::outside_window_s"))]
    pub outside_window_s: T,
    /// s_max in (0, 1] (1: off).
    #[cfg_attr(feature = "serde", serde(default = "defaults::max_saturated_share"))]
    pub max_saturated_share: T,
    /// W_s (s), positive.
    #[cfg_attr(feature = "serde", serde(default = "defaults::saturation_window_s"))]
    pub saturation_window_s: T,
    /// T_f (s), positive (infinite: off).
    #[cfg_attr(feature = "serde", serde(default = "defaults::max_fault_s"))]
    pub max_fault_s: T,
    /// The command once latched.
    #[cfg_attr(feature = "serde", serde(default = "defaults::safe_mode"))]
    pub safe_mode: SafeMode<T, N>,
}

/// The defaults of the fields a scenario file may leave out (the values of
/// [`SupervisorConfig::default`]); the joint range has none.
#[cfg(feature = "serde")]
mod defaults {
    use super::*;
    pub(super) fn enabled() -> bool {
        true
    }
    pub(super) fn unbounded<T: Real, const N: usize>() -> SVector<T, N> {
        SVector::repeat(T::one() / T::zero())
    }
    pub(super) fn exit_margin<T: Real>() -> T {
        c(EXIT_MARGIN)
    }
    pub(super) fn max_stuck_s<T: Real>() -> T {
        c(MAX_STUCK_S)
    }
    pub(super) fn max_outside_s<T: Real>() -> T {
        c(MAX_OUTSIDE_S)
    }
    pub(super) fn max_exits() -> usize {
        MAX_EXITS
    }
    pub(super) fn exit_window_s<T: Real>() -> T {
        c(EXIT_WINDOW_S)
    }
    pub(super) fn max_outside_share<T: Real>() -> T {
        c(MAX_OUTSIDE_SHARE)
    }
    pub(super) fn outside_window_s<T: Real>() -> T {
        c(OUTSIDE_WINDOW_S)
    }
    pub(super) fn max_saturated_share<T: Real>() -> T {
        c(MAX_SATURATED_SHARE)
    }
    pub(super) fn saturation_window_s<T: Real>() -> T {
        c(SATURATION_WINDOW_S)
    }
    pub(super) fn max_fault_s<T: Real>() -> T {
        c(MAX_FAULT_S)
    }
    pub(super) fn safe_mode<T: Real, const N: usize>() -> SafeMode<T, N> {
        SafeMode::CloseValve
    }
}

/// Default h_x.
pub const EXIT_MARGIN: f64 = 0.5;
/// Default T_s (s).
pub const MAX_STUCK_S: f64 = 0.5;
/// The decrease of the use per half of T_s that counts as progress.
pub const PROGRESS: f64 = 0.1;
/// Default T_o (s).
pub const MAX_OUTSIDE_S: f64 = 3.0;
/// Default n_x.
pub const MAX_EXITS: usize = 8;
/// The most exits a window can count (the state keeps their times).
pub const EXIT_CAPACITY: usize = 8;
/// Default W_x (s).
pub const EXIT_WINDOW_S: f64 = 2.0;
/// Default s_o.
pub const MAX_OUTSIDE_SHARE: f64 = 0.5;
/// Default W_o (s).
pub const OUTSIDE_WINDOW_S: f64 = 4.0;
/// Default s_max.
pub const MAX_SATURATED_SHARE: f64 = 0.5;
/// Default W_s (s).
pub const SATURATION_WINDOW_S: f64 = 1.0;
/// Default T_f (s).
pub const MAX_FAULT_S: f64 = 0.2;
/// Default k_d/k_p of the hold (s): damping for the hydraulic mode, which a
/// position loop through the valve alone can destabilise when the oil is
/// soft.
pub const HOLD_DAMPING_S: f64 = 0.1;

impl<T: Real, const N: usize> Default for SupervisorConfig<T, N> {
    /// On, no error limit and no joint range (both infinite), h_x = 0.5,
    /// T_s = 0.5 s stuck outside, T_o = 3 s outside, 8 exits in 2 s, half of
    /// a 4 s window well outside, half of a 1 s window saturated while
    /// outside, 0.2 s of safe commands; safe mode: close the valve.
    ///
    /// ```
    /// use hydro_core::supervisor::{SafeMode, SupervisorConfig};
    /// let s = SupervisorConfig::<f64, 2>::default();
    /// assert!(s.max_error_rad[0].is_infinite() && s.validate().is_ok());
    /// assert_eq!(s.safe_mode, SafeMode::CloseValve);
    /// ```
    fn default() -> Self {
        Self {
            enabled: true,
            max_error_rad: SVector::repeat(T::one() / T::zero()),
            q_min_rad: SVector::repeat(T::min_value().unwrap_or(-T::one() / T::zero())),
            q_max_rad: SVector::repeat(T::max_value().unwrap_or(T::one() / T::zero())),
            exit_margin: c(EXIT_MARGIN),
            max_stuck_s: c(MAX_STUCK_S),
            max_outside_s: c(MAX_OUTSIDE_S),
            max_exits: MAX_EXITS,
            exit_window_s: c(EXIT_WINDOW_S),
            max_outside_share: c(MAX_OUTSIDE_SHARE),
            outside_window_s: c(OUTSIDE_WINDOW_S),
            max_saturated_share: c(MAX_SATURATED_SHARE),
            saturation_window_s: c(SATURATION_WINDOW_S),
            max_fault_s: c(MAX_FAULT_S),
            safe_mode: SafeMode::CloseValve,
        }
    }
}

impl<T: Real, const N: usize> SupervisorConfig<T, N> {
    /// Checks every field (also when disabled, so that enabling it cannot
    /// make a valid configuration invalid).
    ///
    /// # Errors
    /// `NonPositive("supervisor.max_error_rad")`, `InvertedRange("supervisor.q_min_rad")`,
    /// `OutOfRange("supervisor.max_saturated_share")`, … naming the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let not_nan_positive = |x: T, f: &'static str| {
            if is_nan(x) {
                Err(ConfigError::NonFinite(f))
            } else if x > T::zero() {
                Ok(())
            } else {
                Err(ConfigError::NonPositive(f))
            }
        };
        for &x in self.max_error_rad.iter() {
            not_nan_positive(x, "supervisor.max_error_rad")?;
        }
        for (&lo, &hi) in self.q_min_rad.iter().zip(self.q_max_rad.iter()) {
            if is_nan(lo) || is_nan(hi) {
                return Err(ConfigError::NonFinite("supervisor.q_min_rad"));
            }
            if lo >= hi {
                return Err(ConfigError::InvertedRange("supervisor.q_min_rad"));
            }
        }
        check::non_negative(self.exit_margin, "supervisor.exit_margin")?;
        not_nan_positive(self.max_stuck_s, "supervisor.max_stuck_s")?;
        not_nan_positive(self.max_outside_s, "supervisor.max_outside_s")?;
        if !(1..=EXIT_CAPACITY).contains(&self.max_exits) {
            return Err(ConfigError::OutOfRange("supervisor.max_exits"));
        }
        check::positive(self.exit_window_s, "supervisor.exit_window_s")?;
        for (share, window, fs, fw) in [
            (
                self.max_outside_share,
                self.outside_window_s,
                "supervisor.max_outside_share",
                "supervisor.outside_window_s",
            ),
            (
                self.max_saturated_share,
                self.saturation_window_s,
                "supervisor.max_saturated_share",
                "supervisor.saturation_window_s",
            ),
        ] {
            check::positive(share, fs)?;
            if share > T::one() {
                return Err(ConfigError::OutOfRange(fs));
            }
            check::positive(window, fw)?;
        }
        not_nan_positive(self.max_fault_s, "supervisor.max_fault_s")?;
        if let SafeMode::HoldPosition {
            kp_v_per_rad,
            kd_v_s_per_rad,
            limit_v,
        } = &self.safe_mode
        {
            check::all_non_negative(
                kp_v_per_rad,
                "supervisor.safe_mode.hold-position.kp_v_per_rad",
            )?;
            check::all_non_negative(
                kd_v_s_per_rad,
                "supervisor.safe_mode.hold-position.kd_v_s_per_rad",
            )?;
            check::all_positive(limit_v, "supervisor.safe_mode.hold-position.limit_v")?;
        }
        Ok(())
    }
}

/// The latch: why, when and where.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct Latch<T: Real, const N: usize> {
    /// The criterion that fired.
    pub reason: LatchReason,
    /// The time of the latching step (s).
    pub t: T,
    /// The measured position at the latch (the hold target, rad).
    pub q_hold: SVector<T, N>,
}

/// The supervisor's state (part of the controller's state).
///
/// ```
/// let s = hydro_core::supervisor::SupervisorState::<f64, 2>::default();
/// assert!(s.latch.is_none());
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct SupervisorState<T: Real, const N: usize> {
    /// `Some` once latched (cleared only by a reset).
    pub latch: Option<Latch<T, N>>,
    /// Time each joint's error has been outside the envelope without a break (s).
    pub outside_s: SVector<T, N>,
    /// Time into the current progress window (half of T_s) while outside (s).
    pub window_s: SVector<T, N>,
    /// The use at the start of the current progress window.
    pub window_use: SVector<T, N>,
    /// Consecutive progress windows without progress.
    #[cfg_attr(feature = "serde", serde(with = "serde_big_array::BigArray"))]
    pub stalled: [u8; N],
    /// Whether the next rise of the use above 1 + h_x counts as an exit (the
    /// use has been below 1 since the last one).
    #[cfg_attr(feature = "serde", serde(with = "serde_big_array::BigArray"))]
    pub armed: [bool; N],
    /// Per joint, the ages of the last exits (s; a ring; an empty slot holds
    /// the largest finite `T`, or +∞ for a type without one).
    #[cfg_attr(feature = "serde", serde(with = "serde_big_array::BigArray"))]
    pub exits: [[T; EXIT_CAPACITY]; N],
    /// Per joint, the ring's next slot.
    #[cfg_attr(feature = "serde", serde(with = "serde_big_array::BigArray"))]
    pub next_exit: [usize; N],
    /// The share of time well outside per joint (first-order average over W_o).
    pub outside_share: SVector<T, N>,
    /// The share of time saturated while outside per joint (first order over W_s).
    pub saturated_share: SVector<T, N>,
    /// Time every step has had the safe command without a break (s).
    pub fault_s: T,
    /// The last finite, positive sample period (s), for timing faulty steps.
    pub last_dt: T,
}

impl<T: Real, const N: usize> Default for SupervisorState<T, N> {
    fn default() -> Self {
        Self {
            latch: None,
            outside_s: SVector::zeros(),
            window_s: SVector::zeros(),
            window_use: SVector::zeros(),
            stalled: [0; N],
            armed: [true; N],
            exits: [[T::max_value().unwrap_or(T::one() / T::zero()); EXIT_CAPACITY]; N],
            next_exit: [0; N],
            outside_share: SVector::zeros(),
            saturated_share: SVector::zeros(),
            fault_s: T::zero(),
            last_dt: T::zero(),
        }
    }
}

/// What one step of the law showed the supervisor, per joint.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Observation<'a, T: Real, const N: usize> {
    pub e: &'a SVector<T, N>,
    pub q: &'a SVector<T, N>,
    pub usage: &'a SVector<T, N>,
    /// `ENVELOPE_VIOLATED` (outside) and `SATURATED` are read.
    pub joints: &'a [JointFlags; N],
}

impl<T: Real, const N: usize> SupervisorConfig<T, N> {
    /// Updates the criteria with one step over `dt` and returns the reason
    /// if one fires (the caller latches). The first joint and the first
    /// criterion in the order of the module docs win.
    pub(crate) fn observe(
        &self,
        s: &mut SupervisorState<T, N>,
        o: &Observation<'_, T, N>,
        t: T,
        dt: T,
    ) -> Option<LatchReason> {
        let mut fired = None;
        let mut fire = |r: LatchReason| {
            fired.get_or_insert(r);
        };
        let _ = t;
        s.fault_s = T::zero();
        if dt > T::zero() {
            s.last_dt = dt;
        }
        let gain = |w: T| min(dt / w, T::one());
        let (outside_gain, saturation_gain) =
            (gain(self.outside_window_s), gain(self.saturation_window_s));
        let half: T = c(0.5);
        let window = self.max_stuck_s * half;
        let keep: T = c(1.0 - PROGRESS);
        let well = T::one() + self.exit_margin;
        for i in 0..N {
            let joint = i;
            if o.e[i].abs() > self.max_error_rad[i] {
                fire(LatchReason::ErrorLimit { joint });
            }
            if !(o.q[i] >= self.q_min_rad[i] && o.q[i] <= self.q_max_rad[i]) {
                fire(LatchReason::JointRange { joint });
            }
            let use_ = o.usage[i];
            // Exits: a rise above 1 + h_x after the use was below 1 (grazing
            // the edge is not an exit); the ring keeps their ages.
            for age in s.exits[i].iter_mut() {
                *age += dt;
            }
            if !o.joints[i].contains(JointFlags::ENVELOPE_VIOLATED) {
                s.armed[i] = true;
            } else if s.armed[i] && use_ > well {
                s.armed[i] = false;
                let slot = s.next_exit[i] % EXIT_CAPACITY;
                if let Some(x) = s.exits[i].get_mut(slot) {
                    *x = T::zero();
                }
                s.next_exit[i] = (slot + 1) % EXIT_CAPACITY;
                let recent = s.exits[i]
                    .iter()
                    .filter(|&&age| age <= self.exit_window_s)
                    .count();
                if recent >= self.max_exits {
                    fire(LatchReason::RepeatedExits { joint });
                }
            }
            if o.joints[i].contains(JointFlags::ENVELOPE_VIOLATED) {
                if s.outside_s[i] <= T::zero() {
                    s.window_s[i] = T::zero();
                    s.window_use[i] = use_;
                    s.stalled[i] = 0;
                }
                // The first outside step counts dt too, so T_o is the time
                // from the exit, not from the step after it.
                s.outside_s[i] += max(dt, T::default_epsilon());
                // Progress, window by window (half of T_s each): the use must
                // fall by PROGRESS within each, or no longer be well outside
                // (near the edge T_o takes over); two windows in a row
                // without are T_s stuck.
                s.window_s[i] += dt;
                if s.window_s[i] >= window {
                    if use_ < keep * s.window_use[i] || use_ <= well {
                        s.stalled[i] = 0;
                    } else {
                        s.stalled[i] = s.stalled[i].saturating_add(1);
                    }
                    s.window_s[i] = T::zero();
                    s.window_use[i] = use_;
                    if s.stalled[i] >= 2 {
                        fire(LatchReason::Stuck { joint });
                    }
                }
            } else {
                s.outside_s[i] = T::zero();
                s.stalled[i] = 0;
            }
            if s.outside_s[i] > self.max_outside_s {
                fire(LatchReason::Outside { joint });
            }
            let indicator = |b: bool| if b { T::one() } else { T::zero() };
            let share = s.outside_share[i];
            s.outside_share[i] = share + (indicator(use_ > well) - share) * outside_gain;
            if s.outside_share[i] > self.max_outside_share {
                fire(LatchReason::OutsideShare { joint });
            }
            let sat = indicator(
                o.joints[i].contains(JointFlags::SATURATED)
                    && o.joints[i].contains(JointFlags::ENVELOPE_VIOLATED),
            );
            let share = s.saturated_share[i];
            s.saturated_share[i] = share + (sat - share) * saturation_gain;
            if s.saturated_share[i] > self.max_saturated_share {
                fire(LatchReason::Saturation { joint });
            }
        }
        fired
    }

    /// Counts a step that got the safe command (non-finite or implausible
    /// input, non-finite intermediate) over `dt` (the last good period if
    /// `dt` is not usable); returns the reason once they have lasted longer
    /// than T_f without a break.
    pub(crate) fn observe_fault(
        &self,
        s: &mut SupervisorState<T, N>,
        dt: T,
    ) -> Option<LatchReason> {
        let step = if dt.is_finite() && dt > T::zero() {
            dt
        } else {
            s.last_dt
        };
        s.fault_s += max(step, T::default_epsilon());
        (s.fault_s > self.max_fault_s).then_some(LatchReason::InputFault { joint: 0 })
    }

    /// The safe command at the measured (q, q̇) for a latch (finite inputs).
    pub(crate) fn safe_command(
        &self,
        latch: &Latch<T, N>,
        q: &SVector<T, N>,
        dq: &SVector<T, N>,
    ) -> SVector<T, N> {
        match &self.safe_mode {
            SafeMode::CloseValve => SVector::zeros(),
            SafeMode::HoldPosition {
                kp_v_per_rad,
                kd_v_s_per_rad,
                limit_v,
            } => SVector::from_fn(|i, _| {
                let u = -kp_v_per_rad[i] * (q[i] - latch.q_hold[i]) - kd_v_s_per_rad[i] * dq[i];
                let lim = limit_v[i];
                // A non-finite law (a NaN hold position after an input fault,
                // absurd gains) closes the valve rather than clamping NaN to
                // a limit.
                if u.is_finite() {
                    clamp(u, -lim, lim)
                } else {
                    T::zero()
                }
            }),
        }
    }
}

/// NaN is the only value neither ≥ 0 nor < 0.
fn is_nan<T: Real>(x: T) -> bool {
    !(x >= T::zero() || x < T::zero())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector1;

    fn cfg() -> SupervisorConfig<f64, 1> {
        SupervisorConfig::<f64, 1> {
            safe_mode: SafeMode::hold_for_envelope(&crate::PpfConfig::paper(), &Vector1::new(10.0)),
            q_min_rad: Vector1::new(-1.0),
            q_max_rad: Vector1::new(2.0),
            max_error_rad: Vector1::new(0.2),
            ..Default::default()
        }
    }

    /// One 1 ms step at time k ms with envelope use `use_` (outside from 1).
    fn step(
        c: &SupervisorConfig<f64, 1>,
        s: &mut SupervisorState<f64, 1>,
        k: usize,
        (e, q): (f64, f64),
        use_: f64,
        saturated: bool,
    ) -> Option<LatchReason> {
        let (e, q) = (Vector1::new(e), Vector1::new(q));
        let usage = Vector1::new(use_);
        c.observe(
            s,
            &Observation {
                e: &e,
                q: &q,
                usage: &usage,
                joints: &[{
                    let mut j = JointFlags::empty();
                    j.set(JointFlags::ENVELOPE_VIOLATED, use_ >= 1.0);
                    j.set(JointFlags::SATURATED, saturated);
                    j
                }],
            },
            k as f64 * 1e-3,
            1e-3,
        )
    }

    /// The config with every criterion but the named ones off.
    fn only(edit: impl FnOnce(&mut SupervisorConfig<f64, 1>)) -> SupervisorConfig<f64, 1> {
        let mut c = cfg();
        c.max_error_rad = Vector1::new(f64::INFINITY);
        c.q_min_rad = Vector1::new(f64::NEG_INFINITY);
        c.q_max_rad = Vector1::new(f64::INFINITY);
        c.max_stuck_s = f64::INFINITY;
        c.max_outside_s = f64::INFINITY;
        c.max_exits = EXIT_CAPACITY;
        c.exit_window_s = 1e-9;
        c.max_outside_share = 1.0;
        c.max_saturated_share = 1.0;
        c.max_fault_s = f64::INFINITY;
        edit(&mut c);
        c
    }

    #[test]
    fn error_limit_and_joint_range_fire_at_once() {
        let c = cfg();
        let mut s = SupervisorState::default();
        assert_eq!(step(&c, &mut s, 0, (0.19, 1.0), 0.5, false), None);
        assert_eq!(
            step(&c, &mut s, 1, (0.21, 1.0), 0.5, false),
            Some(LatchReason::ErrorLimit { joint: 0 })
        );
        let mut s = SupervisorState::default();
        assert_eq!(
            step(&c, &mut s, 0, (0.0, 2.01), 0.5, false),
            Some(LatchReason::JointRange { joint: 0 })
        );
        assert_eq!(
            step(&c, &mut s, 1, (0.0, f64::NAN), 0.5, false),
            Some(LatchReason::JointRange { joint: 0 })
        );
    }

    #[test]
    fn stuck_fires_after_max_stuck_s_without_progress() {
        let c = only(|c| c.max_stuck_s = 0.5);
        let mut s = SupervisorState::default();
        // 0.4 s out, 1 ms in, 0.4 s out: no latch (no 0.5 s without a break).
        for k in 0..801 {
            let use_ = if k == 400 { 0.5 } else { 2.0 };
            assert_eq!(
                step(&c, &mut s, k, (0.0, 0.0), use_, false),
                None,
                "step {k}"
            );
        }
        // 0.5 s without a break at a flat use: two windows of 0.25 s without
        // progress, the second ends at the 500th step (to the rounding of
        // the sum of 250 steps of 1 ms) or the next.
        let mut s = SupervisorState::default();
        let mut fired_at = None;
        for k in 0..1000 {
            if let Some(r) = step(&c, &mut s, k, (0.0, 0.0), 2.0, false) {
                fired_at = Some((k, r));
                break;
            }
        }
        assert!(
            matches!(fired_at, Some((499..=501, LatchReason::Stuck { joint: 0 }))),
            "{fired_at:?}"
        );
        // A wobble that rises 5 % and falls back in each window is no
        // progress either: stuck at the same time.
        let mut s = SupervisorState::default();
        let mut fired_at = None;
        for k in 0..1000 {
            let use_ = 2.0 + 0.1 * (k as f64 * 0.05).sin();
            if let Some(r) = step(&c, &mut s, k, (0.0, 0.0), use_, false) {
                fired_at = Some(k);
                assert_eq!(r, LatchReason::Stuck { joint: 0 });
                break;
            }
        }
        assert!(matches!(fired_at, Some(499..=501)), "{fired_at:?}");
    }

    /// An error that comes back steadily (1 % per 10 ms) is not stuck,
    /// however long it takes; only the total time outside (T_o) ends it.
    #[test]
    fn progress_is_not_stuck_but_outside_has_a_limit() {
        let c = only(|c| {
            c.max_stuck_s = 0.5;
            c.max_outside_s = 3.0;
        });
        let mut s = SupervisorState::default();
        let mut fired = None;
        for k in 0..5000 {
            let use_ = 40.0 * 0.99f64.powf(k as f64 / 10.0) + 1.0;
            if let Some(r) = step(&c, &mut s, k, (0.0, 0.0), use_, false) {
                fired = Some((k, r));
                break;
            }
        }
        let (k, r) = fired.expect("fired");
        assert_eq!(r, LatchReason::Outside { joint: 0 });
        assert!((2999..=3001).contains(&k), "{k}");
    }

    #[test]
    fn repeated_exits_fire_at_the_eighth_in_two_seconds() {
        let c = only(|c| {
            c.max_exits = 8;
            c.exit_window_s = 2.0;
        });
        let mut s = SupervisorState::default();
        let mut exits = 0;
        let mut fired = None;
        // Short exits (1 ms at use 2) every 0.25 s: the eighth (at 1.75 s) fires.
        for k in 0..3000 {
            let out = k % 250 == 0;
            exits += usize::from(out);
            let use_ = if out { 2.0 } else { 0.5 };
            if let Some(r) = step(&c, &mut s, k, (0.0, 0.0), use_, false) {
                fired = Some((r, exits, k));
                break;
            }
        }
        assert_eq!(
            fired,
            Some((LatchReason::RepeatedExits { joint: 0 }, 8, 1750))
        );
        // Exits 0.3 s apart never have eight within 2 s; grazing the edge
        // (use 1.3 < 1 + h_x) every 10 ms is no exit at all; nor is a swing
        // from use 2 to 1.2 and back (it never went back inside).
        for (period, peak, low) in [(300, 2.0, 0.5), (10, 1.3, 0.5), (10, 2.0, 1.2)] {
            let mut s = SupervisorState::default();
            for k in 0..20_000 {
                let use_ = if k % period == 0 { peak } else { low };
                assert_eq!(
                    step(&c, &mut s, k, (0.0, 0.0), use_, false),
                    None,
                    "{period} {peak} {low}"
                );
            }
        }
    }

    /// An error that swings far out and back (0.4 s at use 3, 0.1 s inside):
    /// never 0.5 s outside without a break, 4 exits per 2 s, but well
    /// outside 80 % of the time: the share passes 0.5 after about
    /// −W_o ln(1 − 0.5/0.8) ≈ 3.9 s.
    #[test]
    fn outside_share_catches_a_large_oscillation() {
        let c = cfg();
        let mut s = SupervisorState::default();
        let mut fired = None;
        for k in 0..10_000 {
            let use_ = if k % 500 < 400 { 3.0 } else { 0.5 };
            if let Some(r) = step(&c, &mut s, k, (0.0, 1.0), use_, false) {
                fired = Some((k, r));
                break;
            }
        }
        let (k, r) = fired.expect("fired");
        assert_eq!(r, LatchReason::OutsideShare { joint: 0 });
        assert!((3500..=4500).contains(&k), "{k}");
    }

    #[test]
    fn saturation_fires_above_half_of_the_window_while_outside() {
        let c = only(|c| c.max_saturated_share = 0.5);
        // Saturated throughout but inside, or outside and saturated 40 % of
        // the time in bursts: never.
        for (use_, duty) in [(0.9, 100), (1.2, 40)] {
            let mut s = SupervisorState::default();
            for k in 0..20_000 {
                assert_eq!(step(&c, &mut s, k, (0.0, 0.0), use_, k % 100 < duty), None);
            }
        }
        // Outside and saturated throughout: after about ln 2 · W_s = 0.69 s.
        let mut s = SupervisorState::default();
        let mut at = None;
        for k in 0..5000 {
            if step(&c, &mut s, k, (0.0, 0.0), 1.2, true)
                == Some(LatchReason::Saturation { joint: 0 })
            {
                at = Some(k);
                break;
            }
        }
        let at = at.expect("fired");
        assert!((690..=695).contains(&at), "{at}");
    }

    /// Faulty steps (the safe command) latch once they last longer than T_f
    /// = 0.2 s without a break; a good step in between restarts the count;
    /// a non-finite dt counts as the last good period.
    #[test]
    fn input_faults_latch_after_max_fault_s() {
        let c = cfg();
        let mut s = SupervisorState::default();
        assert_eq!(step(&c, &mut s, 0, (0.0, 1.0), 0.5, false), None); // last_dt = 1 ms
        for k in 0..150 {
            assert_eq!(c.observe_fault(&mut s, 1e-3), None, "{k}");
        }
        assert_eq!(step(&c, &mut s, 1, (0.0, 1.0), 0.5, false), None);
        let mut fired = None;
        for k in 0..400 {
            if let Some(r) = c.observe_fault(&mut s, f64::NAN) {
                fired = Some((k, r));
                break;
            }
        }
        // The 200th faulty step completes 0.2 s (to the rounding of the sum).
        assert!(
            matches!(
                fired,
                Some((199 | 200, LatchReason::InputFault { joint: 0 }))
            ),
            "{fired:?}"
        );
    }

    #[test]
    fn hold_position_pulls_back_within_its_limit() {
        let c = cfg();
        let latch = Latch {
            reason: LatchReason::Outside { joint: 0 },
            t: 1.0,
            q_hold: Vector1::new(1.0),
        };
        let u = c.safe_command(&latch, &Vector1::new(1.01), &Vector1::zeros());
        // k_p = 0.5 · 10 / 0.16 = 31.25 V/rad
        assert!((u[0] + 0.3125).abs() < 1e-12, "{u}");
        let u = c.safe_command(&latch, &Vector1::new(3.0), &Vector1::zeros());
        assert_eq!(u[0], -5.0);
        let close = SupervisorConfig {
            safe_mode: SafeMode::CloseValve,
            ..c
        };
        assert_eq!(
            close.safe_command(&latch, &Vector1::new(3.0), &Vector1::zeros())[0],
            0.0
        );
    }

    #[test]
    fn validate_names_the_field() {
        let mut c = cfg();
        c.max_saturated_share = 1.5;
        assert_eq!(
            c.validate(),
            Err(ConfigError::OutOfRange("supervisor.max_saturated_share"))
        );
        let mut c = cfg();
        c.q_min_rad = Vector1::new(3.0);
        assert_eq!(
            c.validate(),
            Err(ConfigError::InvertedRange("supervisor.q_min_rad"))
        );
        let mut c = cfg();
        c.max_error_rad = Vector1::new(0.0);
        assert_eq!(
            c.validate(),
            Err(ConfigError::NonPositive("supervisor.max_error_rad"))
        );
        let mut c = cfg();
        c.max_exits = 0;
        assert_eq!(
            c.validate(),
            Err(ConfigError::OutOfRange("supervisor.max_exits"))
        );
        let mut c = cfg();
        c.max_outside_s = f64::INFINITY; // off
        assert!(c.validate().is_ok());
    }
}
