//! The invariants of `update` under arbitrary inputs, written once for
//! `tests/proptest_update.rs` and `fuzz/fuzz_targets/update.rs`, which both
//! include this file with `#[path]` (so the two cannot drift apart again, as
//! they had: issue 14). Only `hydro_core` is used, a dependency of both.
//!
//! After every call of `update` ([`check_sample`]): no panic, u finite and
//! within ±valve_limit_v, the controller state finite, and, for a non-finite input
//! or `dt` outside [0, MAX_DT_S] before any latch, the fault policy of
//! `hydro_core::backstepping`: the flag set, u = 0 V and no state of the
//! law advanced (integrals, weights, z2(0), z3(0), the acceleration
//! observer). [`check_update_invariants`] adds the recovery (a sane sample
//! after the arbitrary one is again finite and bounded) and the reset (a
//! reset state is the initial one and gives the fresh controller's command
//! bit for bit).

use hydro_core::na::Vector2;
use hydro_core::real::{c, Real};
use hydro_core::{
    paper, BacksteppingController, Controller, ControllerState, Measurement, PlanarArm, Reference,
    StepFlags,
};

/// The paper's 2-DOF controller.
pub type Ctrl<T> = BacksteppingController<T, PlanarArm<T, 2>, 2, { paper::NODES }>;
/// Its state.
pub type State<T> = ControllerState<T, 2, { paper::NODES }>;

/// The number of values one arbitrary sample takes: q, q̇, P1, P2, x1d,
/// ẋ1d, ẍ1d, x⃛1d (2 each), t, dt.
pub const VALUES: usize = 18;

/// The paper's controller for `variant`.
pub fn controller<T: Real>(variant: hydro_core::Variant) -> Ctrl<T> {
    paper::controller_config::<T>()
        .with_variant(variant)
        .build(paper::nominal_arm())
        .unwrap()
}

/// A sane sample of the paper's run (near its start).
pub fn sane<T: Real>() -> (Measurement<T, 2>, Reference<T, 2>) {
    let v = |a: f64, b: f64| Vector2::new(c::<T>(a), c::<T>(b));
    (
        Measurement {
            q: v(1.0471975511965976, 0.1),
            dq: v(0.0, 0.0),
            p1: v(3.2e6, 3.5e6),
            p2: v(2e6, 3e6),
        },
        Reference {
            q: v(1.0, 0.2),
            dq: v(0.48, 0.4),
            ddq: v(0.0, 0.0),
            dddq: v(-0.576, -1.6),
        },
    )
}

/// The sample of [`VALUES`] values: (measurement, reference, t, dt).
pub fn sample<T: Real>(x: &[T]) -> (Measurement<T, 2>, Reference<T, 2>, T, T) {
    let v = |k: usize| Vector2::new(x[k], x[k + 1]);
    (
        Measurement {
            q: v(0),
            dq: v(2),
            p1: v(4),
            p2: v(6),
        },
        Reference {
            q: v(8),
            dq: v(10),
            ddq: v(12),
            dddq: v(14),
        },
        x[16],
        x[17],
    )
}

/// Whether every number of the state is finite (exit ages start at the
/// scalar's largest value and grow by dt: never NaN). Not
/// `ControllerState::invalid_field`, which promises validity for finite
/// inputs only: an input-fault latch on a NaN measurement holds the NaN
/// position (`q_hold`).
pub fn state_finite<T: Real>(s: &State<T>) -> bool {
    let sup = &s.supervisor;
    s.rise1
        .iter()
        .chain(s.rise2.iter())
        .chain(s.w_hat.iter())
        .chain(s.z2_0.iter())
        .chain(s.z3_0.iter())
        .chain(s.acceleration.v_hat.iter())
        .chain(s.acceleration.d_hat.iter())
        .chain(sup.outside_s.iter())
        .chain(sup.window_s.iter())
        .chain(sup.window_use.iter())
        .chain(sup.outside_share.iter())
        .chain(sup.saturated_share.iter())
        .chain([sup.fault_s, sup.last_dt].iter())
        .all(|x| x.is_finite())
        && sup
            .exits
            .iter()
            .flatten()
            .all(|a| a.partial_cmp(a).is_some())
}

/// One `update` with the invariants of every call checked; the command.
///
/// # Errors
/// The invariant that failed, with the command and the state.
pub fn check_sample<T: Real + core::fmt::Debug>(
    ctrl: &Ctrl<T>,
    s: &mut State<T>,
    m: &Measurement<T, 2>,
    r: &Reference<T, 2>,
    t: T,
    dt: T,
) -> Result<Vector2<T>, String> {
    let before = *s;
    let cmd = ctrl.update(s, m, r, t, dt);
    let limit = ctrl.config().valve_limit_v;
    if !cmd
        .u
        .iter()
        .zip(limit.iter())
        .all(|(u, l)| u.is_finite() && u.abs() <= *l)
    {
        return Err(format!("u = {:?} outside ±{limit:?}", cmd.u));
    }
    if !state_finite(s) {
        return Err(format!("state not finite: {s:?}"));
    }
    let nonfinite = !(m.is_finite() && r.is_finite() && t.is_finite());
    let bad_dt =
        !(dt.is_finite() && dt >= T::zero() && dt <= c(hydro_core::backstepping::MAX_DT_S));
    if nonfinite
        && !cmd
            .telemetry
            .flags
            .step
            .contains(StepFlags::NONFINITE_INPUT)
    {
        return Err("non-finite input not flagged".to_string());
    }
    if bad_dt && !cmd.telemetry.flags.step.contains(StepFlags::BAD_DT) {
        return Err(format!("dt = {dt:?} not flagged"));
    }
    if (nonfinite || bad_dt) && before.supervisor.latch.is_none() {
        if cmd.u.iter().any(|u| *u != T::zero()) {
            return Err(format!("u = {:?} for a refused sample", cmd.u));
        }
        let law = |s: &State<T>| {
            (
                s.rise1,
                s.rise2,
                s.w_hat,
                s.z2_0,
                s.z3_0,
                s.latched,
                s.acceleration,
            )
        };
        if law(s) != law(&before) {
            return Err(format!(
                "a refused sample advanced the law: {before:?} -> {s:?}"
            ));
        }
    }
    Ok(cmd.u)
}

/// The arbitrary sample `x` ([`VALUES`] values) on state `s` (fresh or one
/// that ran), then a sane sample at `t_after` (recovery), then a reset.
///
/// # Errors
/// The invariant that failed.
pub fn check_update_invariants<T: Real + core::fmt::Debug>(
    ctrl: &Ctrl<T>,
    s: &mut State<T>,
    x: &[T],
    t_after: T,
) -> Result<(), String> {
    let (m, r, t, dt) = sample(x);
    check_sample(ctrl, s, &m, &r, t, dt)?;
    let (m0, r0) = sane::<T>();
    check_sample(ctrl, s, &m0, &r0, t_after, c(1e-4))?;
    let mut reset = *s;
    reset.reset();
    if reset != ctrl.init_state() {
        return Err(format!("reset state {reset:?} is not the initial state"));
    }
    let mut fresh = ctrl.init_state();
    let want = ctrl.update(&mut fresh, &m0, &r0, T::zero(), c(1e-4)).u;
    let got = check_sample(ctrl, &mut reset, &m0, &r0, T::zero(), c(1e-4))?;
    // Same operations on the same values: equal (and neither is NaN).
    if got != want || reset != fresh {
        return Err(format!("after a reset: u = {got:?}, fresh {want:?}"));
    }
    Ok(())
}
