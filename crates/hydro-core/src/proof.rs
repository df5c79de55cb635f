//! Not a proof yet: one monomorphic `update` (f32, two joints, the paper's
//! node capacity, the planar arm as nominal model), [`update_paper_f32`],
//! on which the `prove-no-panic` feature puts `#[no_panic]`. This module
//! contains that wrapper and its type alias, nothing else; only the
//! `prove_no_panic` example calls it (it is [`Controller::update`] on
//! [`PaperController32`], nothing added).
//!
//! With the feature on, `#[no_panic]` makes the linker fail if the optimised
//! body of this function can still reach a panic; build it with
//! `cargo build -p hydro-rise-core --release --features prove-no-panic --example prove_no_panic`.
//! That build does not link today (below), so nothing here is proven.
//! Without the feature the function exists too (same code, no check).
//!
//! # Where the proof stands
//! The linker cannot prove it yet (rustc 1.95, release profile, x86_64):
//! the example fails with `ERROR[no-panic]: detected panic in function
//! update_paper_f32`. The optimised body no longer contains any call to a
//! panic function: the last one, a `panic_bounds_check` in the per-joint
//! loop that advances the integrals and weights, went when that loop was
//! rewritten with `zip` iterators, and the bounds checks of the separable
//! RBF evaluation went with indices whose type bounds them (`Level`, an
//! enum of the AXIS_MAX positions of a table row; both checked in the
//! emitted assembly: no
//! `panic*` call in `update_paper_f32`, `advance_weights`, nalgebra's
//! `column_sum` or the `from_fn` constructor it calls). What is left is that
//! these calls, not inlined into the function, are not marked `nounwind`
//! by LLVM, so the no-panic guard's drop stays reachable on paper. Other
//! sources of panics were checked absent: no `unwrap`/`expect` (denied by
//! the crate lints), no integer arithmetic on inputs, `Cholesky` failure
//! handled (`StepFlags::MODEL_SINGULAR`), division by zero and overflow in f32
//! give inf/NaN (no panic) and are caught by the non-finite checks.

use crate::backstepping::{BacksteppingController, ControllerState};
use crate::control::Controller;
use crate::paper::NODES;
use crate::signals::{Command, Diagnostics, Measurement, Reference};
use crate::PlanarArm;

/// The paper's controller in f32 (what a Cortex-M4F runs).
pub type PaperController32 = BacksteppingController<f32, PlanarArm<f32, 2>, 2, NODES>;

/// `update` of [`PaperController32`], not generic, so that `#[no_panic]`
/// can be put on it.
///
/// ```
/// use hydro_core::{paper, proof::update_paper_f32, na::Vector2, Controller, Measurement, Reference};
/// let ctrl = paper::controller_config::<f32>().build(paper::nominal_arm())?;
/// let mut s = ctrl.init_state();
/// let m = Measurement { q: Vector2::new(1.0, 0.2), dq: Vector2::zeros(),
///                       p1: Vector2::new(5e6, 5e6), p2: Vector2::new(4e6, 5e6) };
/// let cmd = update_paper_f32(&ctrl, &mut s, &m, &Reference::constant(Vector2::new(1.0, 0.2)), 0.0, 1e-4);
/// assert!(cmd.u.iter().all(|u| u.abs() <= 10.0));
/// # Ok::<(), hydro_core::ConfigError>(())
/// ```
///
/// # Panics
/// None is known to be reachable (see the module docs for what was
/// checked), but the `#[no_panic]` build does not link yet: unproven.
#[cfg_attr(feature = "prove-no-panic", no_panic::no_panic)]
#[inline(never)]
pub fn update_paper_f32(
    ctrl: &PaperController32,
    s: &mut ControllerState<f32, 2, NODES>,
    m: &Measurement<f32, 2>,
    r: &Reference<f32, 2>,
    t: f32,
    dt: f32,
) -> Command<f32, 2, Diagnostics<f32, 2>> {
    ctrl.update(s, m, r, t, dt)
}
