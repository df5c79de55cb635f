//! Controller-level tests: α̇2 against a finite difference of α2, both
//! scalars, the three variants, and the fault policy.

use crate::acceleration::{AccelerationEstimator, AccelerationState};
use crate::backstepping::{BacksteppingController, ControllerState};
use crate::real::Real;
use crate::{paper, Controller, JointFlags, Measurement, PlanarArm, Reference, StepFlags, Variant};
use nalgebra::{SMatrix, SVector, Vector2};

/// Small deterministic generator (xorshift64*): spread, not statistics.
pub(crate) struct Rng(u64);
impl Rng {
    pub(crate) fn new(seed: u64) -> Self {
        Self(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }
    /// Uniform in [lo, hi).
    pub(crate) fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let x = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
        lo + (hi - lo) * ((x >> 11) as f64 / (1u64 << 53) as f64)
    }
}

/// A sinusoidal reference a sin(ω t + φ) + b per joint, with exact derivatives.
#[derive(Clone, Copy)]
struct Sine {
    a: Vector2<f64>,
    w: Vector2<f64>,
    phase: Vector2<f64>,
    b: Vector2<f64>,
}
impl Sine {
    fn paper() -> Self {
        // (71): x1d = [0.4 sin(1.2 t) + 1, 0.2 sin(2 t) + 0.2]
        Self {
            a: Vector2::new(0.4, 0.2),
            w: Vector2::new(1.2, 2.0),
            phase: Vector2::zeros(),
            b: Vector2::new(1.0, 0.2),
        }
    }
    fn random(rng: &mut Rng) -> Self {
        Self {
            a: Vector2::new(rng.uniform(0.1, 0.5), rng.uniform(0.1, 0.3)),
            w: Vector2::new(rng.uniform(0.5, 3.0), rng.uniform(0.5, 3.0)),
            phase: Vector2::new(
                rng.uniform(0.0, core::f64::consts::TAU),
                rng.uniform(0.0, core::f64::consts::TAU),
            ),
            b: Vector2::new(rng.uniform(0.8, 1.2), rng.uniform(0.0, 0.4)),
        }
    }
    fn at(&self, t: f64) -> Reference<f64, 2> {
        let arg = |i: usize| self.w[i] * t + self.phase[i];
        Reference {
            q: Vector2::from_fn(|i, _| self.a[i] * arg(i).sin() + self.b[i]),
            dq: Vector2::from_fn(|i, _| self.a[i] * self.w[i] * arg(i).cos()),
            ddq: Vector2::from_fn(|i, _| -self.a[i] * self.w[i].powi(2) * arg(i).sin()),
            dddq: Vector2::from_fn(|i, _| -self.a[i] * self.w[i].powi(3) * arg(i).cos()),
        }
    }
}

type Ctrl<T> = BacksteppingController<T, PlanarArm<T, 2>, 2, { paper::NODES }>;

fn controller<T: Real>(v: Variant) -> Ctrl<T> {
    paper::controller_config::<T>()
        .with_variant(v)
        .build(paper::nominal_arm())
        .unwrap()
}

/// `variant()` over the four (transform, compensator) combinations: the
/// three paper variants round-trip through `with_variant`, and the PPF
/// without the network is none of them (it was reported as PPF-RISE-NN).
#[test]
fn variant_of_each_switch_combination() {
    use crate::{Compensator, ErrorTransform};
    for v in Variant::ALL {
        let cfg = paper::controller_config::<f64>().with_variant(v);
        assert_eq!(cfg.variant(), Some(v));
        assert_eq!((cfg.transform, cfg.compensator), v.switches());
    }
    let mut cfg = paper::controller_config::<f64>();
    for (transform, compensator, want) in [
        (
            ErrorTransform::Ppf,
            Compensator::Rbf,
            Some(Variant::PpfRiseNn),
        ),
        (ErrorTransform::Ppf, Compensator::None, None),
        (
            ErrorTransform::Identity,
            Compensator::Rbf,
            Some(Variant::RiseNn),
        ),
        (
            ErrorTransform::Identity,
            Compensator::None,
            Some(Variant::Rise),
        ),
    ] {
        (cfg.transform, cfg.compensator) = (transform, compensator);
        assert_eq!(cfg.variant(), want, "{transform:?} + {compensator:?}");
    }
}

/// `paper::rbf()` is SPEC.md 2.3's layout (27 and 19 nodes), in both
/// scalars, the same as the checked `RbfLayout::grid`; it once fell back to
/// a zero-node layout had `grid` failed, now it cannot fail.
#[test]
fn paper_network_has_its_nodes() {
    use crate::RbfLayout;
    use nalgebra::Vector3;
    fn check<T: Real>() {
        let cfg = paper::rbf::<T>();
        let v3 = |a: f64, b: f64, d: f64| {
            Vector3::<T>::new(crate::real::c(a), crate::real::c(b), crate::real::c(d))
        };
        let want = [
            RbfLayout::grid(v3(1.0, 0.0, 0.0), v3(0.4, 0.48, 0.576), false).unwrap(),
            RbfLayout::grid(v3(0.2, 0.0, 0.0), v3(0.2, 0.4, 0.8), true).unwrap(),
        ];
        assert_eq!(cfg.layout, want);
        assert_eq!((cfg.layout[0].count, cfg.layout[1].count), (27, 19));
        assert!(cfg.build().is_ok());
    }
    check::<f32>();
    check::<f64>();
}

/// Every acceleration estimator (the observer's bandwidths differ per joint).
fn estimators() -> [AccelerationEstimator<f64, 2>; 5] {
    [
        AccelerationEstimator::Nominal,
        AccelerationEstimator::Desired,
        AccelerationEstimator::NominalNetwork,
        AccelerationEstimator::Observer {
            bandwidth_rad_s: Vector2::new(300.0, 120.0),
        },
        AccelerationEstimator::Measured,
    ]
}

fn controller_with(v: Variant, acceleration: AccelerationEstimator<f64, 2>) -> Ctrl<f64> {
    let mut cfg = paper::controller_config::<f64>().with_variant(v);
    cfg.acceleration = acceleration;
    cfg.build(paper::nominal_arm()).unwrap()
}

/// A random mid-run situation: time, reference, measurement inside the
/// envelope (|λ| ≤ 0.7 δ), pressures inside (P_r, P_s), and a state with
/// integrals, weights and latched z2(0), z3(0).
fn random_case(
    rng: &mut Rng,
    ppf: bool,
) -> (f64, Sine, Measurement<f64, 2>, ControllerState<f64, 2, 27>) {
    let t = rng.uniform(0.05, 6.0);
    let sine = Sine::random(rng);
    let r = sine.at(t);
    let mu = (0.8 - 0.05) * (-2.0 * t).exp() + 0.05;
    let scale = if ppf { 0.2 * mu } else { 0.3 };
    let q = r.q + Vector2::new(rng.uniform(-0.7, 0.7), rng.uniform(-0.7, 0.7)) * scale;
    let dq = r.dq + Vector2::new(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0)) * (0.5 * scale);
    let p = |rng: &mut Rng| Vector2::new(rng.uniform(1e6, 9e6), rng.uniform(1e6, 9e6));
    let m = Measurement {
        q,
        dq,
        p1: p(rng),
        p2: p(rng),
    };
    // An estimator state mid-run: a primed observer predicting this instant
    // (d̂ = ℓ (q̇ − v̂) is then random), and a previous Δ̂d.
    let acceleration = AccelerationState {
        v_hat: dq + Vector2::new(rng.uniform(-1e-2, 1e-2), rng.uniform(-1e-2, 1e-2)),
        d_hat: Vector2::new(rng.uniform(-50.0, 50.0), rng.uniform(-20.0, 20.0)),
        t_next: t,
        primed: true,
    };
    let s = ControllerState {
        acceleration,
        rise1: Vector2::new(rng.uniform(-50.0, 50.0), rng.uniform(-20.0, 20.0)),
        rise2: Vector2::new(rng.uniform(-1e4, 1e4), rng.uniform(-1e3, 1e3)),
        w_hat: SMatrix::from_fn(|_, i| rng.uniform(-100.0, 100.0) / (i as f64 + 1.0)),
        z2_0: Vector2::new(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0)),
        z3_0: Vector2::new(rng.uniform(-100.0, 100.0), rng.uniform(-10.0, 10.0)),
        latched: true,
        ..Default::default()
    };
    (t, sine, m, s)
}

/// Relative error of α̇2 against a central difference of α2 along the
/// closed-loop direction: q(t0+s) = q + s q̇ + s²/2 q̈̂, the reference along
/// its own derivatives, the integral and the weights along their rates.
fn alpha2_dot_error(
    ctrl: &Ctrl<f64>,
    t: f64,
    sine: &Sine,
    m: &Measurement<f64, 2>,
    s: &ControllerState<f64, 2, 27>,
    perturb: f64,
) -> f64 {
    let ddq = ctrl
        .acceleration_estimate(s, m, &sine.at(t), t, 1e-4)
        .unwrap();
    let (centre, w_rate) = ctrl.step1(s, &m.q, &m.dq, &ddq, &sine.at(t), t);
    // The integral advances with its integrand (33).
    let rise1_rate = ctrl.rise1.integrand(&centre.z2);
    let alpha2_at = |h: f64| {
        let mut sh = *s;
        sh.rise1 += rise1_rate * h;
        sh.w_hat += w_rate * h;
        let q = m.q + m.dq * h + ddq * (h * h / 2.0);
        let dq = m.dq + ddq * h;
        ctrl.step1(&sh, &q, &dq, &ddq, &sine.at(t + h), t + h)
            .0
            .alpha2
    };
    let h = 1e-5;
    // Fourth-order central difference (the 5-point stencil): its truncation
    // error, O(h⁴), is far below the 1e-6 being tested.
    let fd = (alpha2_at(h) - alpha2_at(-h)) * (8.0 / (12.0 * h))
        - (alpha2_at(2.0 * h) - alpha2_at(-2.0 * h)) / (12.0 * h);
    let have = centre.alpha2_dot * (1.0 + perturb);
    (0..2)
        .map(|i| (have[i] - fd[i]).abs() / fd[i].abs().max(have[i].abs()).max(1.0))
        .fold(0.0, f64::max)
}

/// α̇2 is the exact derivative of α2 along the motion with q̈ = q̈̂, for every
/// variant and every acceleration estimator (SPEC.md 2.6).
#[test]
fn alpha2_dot_matches_finite_difference_of_alpha2() {
    let mut rng = Rng::new(1);
    for v in Variant::ALL {
        for est in estimators() {
            let ctrl = controller_with(v, est);
            let mut worst: f64 = 0.0;
            for _ in 0..150 {
                let (t, sine, m, s) = random_case(&mut rng, v == Variant::PpfRiseNn);
                let err = alpha2_dot_error(&ctrl, t, &sine, &m, &s, 0.0);
                assert!(
                    err < 1e-6,
                    "{} / {}: relative error {err:e} at t = {t}, m = {m:?}",
                    v.name(),
                    est.name()
                );
                worst = worst.max(err);
            }
            std::println!(
                "{} / {}: worst relative error of α̇2 = {worst:e}",
                v.name(),
                est.name()
            );
        }
    }
}

/// The estimators give what their definitions say at a mid-run state, and
/// α̇2 moves with the estimate by exactly `alpha2_dot_slope`.
#[test]
fn each_estimator_gives_its_acceleration() {
    let mut rng = Rng::new(9);
    let (t, sine, m, s) = random_case(&mut rng, true);
    let r = sine.at(t);
    let dt = 1e-4;
    let nominal = controller_with(Variant::PpfRiseNn, AccelerationEstimator::Nominal);
    let a0 = nominal.nominal_acceleration(&m).unwrap();
    let get = |est| {
        controller_with(Variant::PpfRiseNn, est)
            .acceleration_estimate(&s, &m, &r, t, dt)
            .unwrap()
    };
    assert_eq!(get(AccelerationEstimator::Nominal), a0);
    assert_eq!(get(AccelerationEstimator::Measured), a0);
    assert_eq!(get(AccelerationEstimator::Desired), r.ddq);
    // Nominal + the previous Δ̂d: M0 (q̈̂ − a0) = Δ̂d⁻.
    let m0 = crate::ArmDynamics::mass_matrix(nominal.model(), &m.q);
    let nn = get(AccelerationEstimator::NominalNetwork);
    let back = m0 * (nn - a0);
    assert!(
        (back - s.acceleration.d_hat).norm() < 1e-9,
        "{back} vs {}",
        s.acceleration.d_hat
    );
    // The observer: a0 + ℓ (q̇ − v̂).
    let bw = Vector2::new(300.0, 120.0);
    let obs = get(AccelerationEstimator::Observer {
        bandwidth_rad_s: bw,
    });
    let want = a0 + bw.component_mul(&(m.dq - s.acceleration.v_hat));
    assert!((obs - want).norm() < 1e-9 * want.norm(), "{obs} vs {want}");
    // A supplied acceleration replaces the estimate, and α̇2 moves by the slope.
    let ctrl = controller_with(Variant::PpfRiseNn, AccelerationEstimator::Nominal);
    let a = a0 + Vector2::new(3.0, -2.0);
    let c0 = ctrl.update(&mut s.clone(), &m, &r, t, dt).telemetry;
    let c1 = ctrl
        .update_with_acceleration(&mut s.clone(), &m, &r, t, dt, &a)
        .telemetry;
    assert_eq!(c1.ddq_hat, a);
    let moved = c0.alpha2_dot + c0.alpha2_dot_slope.component_mul(&(a - a0));
    assert!((c1.alpha2_dot - moved).norm() < 1e-9 * c1.alpha2_dot.norm());
    // The slope is −(ks + kr1)/J_a.
    let ja = ctrl.config().hydraulics.jacobian(&m.q);
    for i in 0..2 {
        let want = -101.0 / ja[i];
        assert!((c0.alpha2_dot_slope[i] - want).abs() < 1e-9 * want.abs());
    }
}

/// A `Measured` controller stepped without an acceleration says so.
#[test]
fn measured_without_an_acceleration_is_flagged() {
    let ctrl = controller_with(Variant::PpfRiseNn, AccelerationEstimator::Measured);
    let (m, r) = paper_measurement(0.0, 1.0);
    let mut s = ctrl.init_state();
    let cmd = ctrl.update(&mut s, &m, &r, 0.0, 1e-4);
    assert!(cmd
        .telemetry
        .flags
        .step
        .contains(StepFlags::ACCELERATION_MISSING));
    assert!(!cmd.telemetry.flags.is_nominal());
    let cmd = ctrl.update_with_acceleration(&mut s, &m, &r, 1e-4, 1e-4, &Vector2::zeros());
    assert!(!cmd
        .telemetry
        .flags
        .step
        .contains(StepFlags::ACCELERATION_MISSING));
    // A non-finite supplied acceleration is a non-finite input.
    let before = s;
    let nan = Vector2::new(f64::NAN, 0.0);
    let cmd = ctrl.update_with_acceleration(&mut s, &m, &r, 2e-4, 1e-4, &nan);
    assert!(
        cmd.telemetry
            .flags
            .step
            .contains(StepFlags::NONFINITE_INPUT)
            && cmd.u == Vector2::zeros()
    );
    assert_eq!(law(&s), law(&before));
}

/// A PPF case whose error lies beyond the relaxed barrier's threshold on one
/// or both joints: |λ| between 0.92 δ and 5 δ (inside and outside the
/// envelope), with rates of either sign.
fn random_edge_case(
    rng: &mut Rng,
) -> (f64, Sine, Measurement<f64, 2>, ControllerState<f64, 2, 27>) {
    let (t, sine, mut m, s) = random_case(rng, true);
    let r = sine.at(t);
    let mu = (0.8 - 0.05) * (-2.0 * t).exp() + 0.05;
    let which = (rng.uniform(0.0, 3.0)) as usize; // 0: joint 1, 1: joint 2, 2: both
    for i in 0..2 {
        if which != 2 && which != i {
            continue;
        }
        let sign = if rng.uniform(0.0, 1.0) < 0.5 {
            -1.0
        } else {
            1.0
        };
        m.q[i] = r.q[i] + sign * rng.uniform(0.92, 5.0) * 0.2 * mu;
    }
    (t, sine, m, s)
}

/// α̇2 stays the exact derivative of α2 beyond the relaxed barrier's
/// threshold, inside and outside the envelope (the continuation of (20) is
/// C²), for every estimator. A perturbation of 1e-5 is caught, so the check
/// can fail.
#[test]
fn alpha2_dot_matches_finite_difference_beyond_the_threshold() {
    let mut rng = Rng::new(4);
    for est in estimators() {
        let ctrl = controller_with(Variant::PpfRiseNn, est);
        let mut worst: f64 = 0.0;
        for _ in 0..150 {
            let (t, sine, m, s) = random_edge_case(&mut rng);
            let ddq = ctrl
                .acceleration_estimate(&s, &m, &sine.at(t), t, 1e-4)
                .unwrap();
            let (st1, _) = ctrl.step1(&s, &m.q, &m.dq, &ddq, &sine.at(t), t);
            assert!(
                st1.relaxed.iter().any(|&r| r),
                "the case must lie beyond the threshold"
            );
            let err = alpha2_dot_error(&ctrl, t, &sine, &m, &s, 0.0);
            // The stencil must not cross the threshold (the continuation is
            // C² there, but a 5-point stencil across it loses an order).
            assert!(
                err < 1e-6,
                "{}: relative error {err:e} at t = {t}, m {m:?}",
                est.name()
            );
            worst = worst.max(err);
            let err = alpha2_dot_error(&ctrl, t, &sine, &m, &s, 1e-5);
            assert!(err > 1e-6, "perturbed α̇2 passed with {err:e}");
        }
        std::println!(
            "beyond the threshold, {}: worst relative error of α̇2 = {worst:e}",
            est.name()
        );
    }
}

/// The test above can fail: a relative perturbation of 1e-5 of α̇2 is caught.
#[test]
fn alpha2_dot_test_detects_a_perturbation() {
    let mut rng = Rng::new(2);
    for v in Variant::ALL {
        let ctrl = controller::<f64>(v);
        for _ in 0..50 {
            let (t, sine, m, s) = random_case(&mut rng, v == Variant::PpfRiseNn);
            let err = alpha2_dot_error(&ctrl, t, &sine, &m, &s, 1e-5);
            assert!(err > 1e-6, "{}: perturbed α̇2 passed with {err:e}", v.name());
        }
    }
}

fn to32(m: &Measurement<f64, 2>) -> Measurement<f32, 2> {
    let c = |v: &Vector2<f64>| v.map(|x| x as f32);
    Measurement {
        q: c(&m.q),
        dq: c(&m.dq),
        p1: c(&m.p1),
        p2: c(&m.p2),
    }
}
fn ref32(r: &Reference<f64, 2>) -> Reference<f32, 2> {
    let c = |v: &Vector2<f64>| v.map(|x| x as f32);
    Reference {
        q: c(&r.q),
        dq: c(&r.dq),
        ddq: c(&r.ddq),
        dddq: c(&r.dddq),
    }
}

/// A first update (nothing latched yet) in f32 agrees with f64. The
/// comparison is at the first update because later ones subtract latched
/// values; the absolute tolerance is a fraction of the valve limit.
#[test]
fn f32_and_f64_agree() {
    let mut rng = Rng::new(3);
    for v in Variant::ALL {
        let (c64, c32) = (controller::<f64>(v), controller::<f32>(v));
        let mut worst: f64 = 0.0;
        for _ in 0..200 {
            let (t, sine, m, _) = random_case(&mut rng, v == Variant::PpfRiseNn);
            let r = sine.at(t);
            let u64 = c64
                .update(&mut c64.init_state(), &m, &r, t, 1e-4)
                .telemetry
                .u_unsat;
            let u32 = c32
                .update(&mut c32.init_state(), &to32(&m), &ref32(&r), t as f32, 1e-4)
                .telemetry
                .u_unsat;
            for i in 0..2 {
                let err = (f64::from(u32[i]) - u64[i]).abs() / u64[i].abs().max(0.1);
                worst = worst.max(err);
                assert!(err < 1e-3, "{}: u64 {} u32 {}", v.name(), u64[i], u32[i]);
            }
        }
        std::println!(
            "{}: worst f32/f64 relative difference of u = {worst:e}",
            v.name()
        );
    }
}

/// The state without the supervisor's fault timer, which counts every
/// safe-command step (crate::supervisor, `LatchReason::InputFault`): what
/// "no state advances on a bad sample" compares.
fn law<T: Real, const N: usize, const H: usize>(
    s: &ControllerState<T, N, H>,
) -> ControllerState<T, N, H> {
    let mut s = *s;
    s.supervisor.fault_s = T::zero();
    s.last_t = None;
    s
}

fn paper_measurement(t: f64, dq_scale: f64) -> (Measurement<f64, 2>, Reference<f64, 2>) {
    let r = Sine::paper().at(t);
    let m = Measurement {
        q: r.q + Vector2::new(0.01, -0.005),
        dq: r.dq * dq_scale,
        p1: Vector2::new(4e6, 6e6),
        p2: Vector2::new(2e6, 5e6),
    };
    (m, r)
}

#[test]
fn nonfinite_input_gives_safe_command_and_leaves_state() {
    let ctrl = controller::<f64>(Variant::PpfRiseNn);
    let mut s = ctrl.init_state();
    let (good, r) = paper_measurement(0.0, 1.0);
    // A NaN first sample must not latch z2(0), z3(0).
    let mut bad = good;
    bad.p1[0] = f64::NAN;
    let cmd = ctrl.update(&mut s, &bad, &r, 0.0, 1e-4);
    assert_eq!(cmd.u, Vector2::zeros());
    assert!(cmd
        .telemetry
        .flags
        .step
        .contains(StepFlags::NONFINITE_INPUT));
    assert!(!s.latched);
    // A good sample latches, and the state advances.
    let cmd = ctrl.update(&mut s, &good, &r, 0.0, 1e-4);
    assert!(
        cmd.telemetry.flags.is_nominal(),
        "{:?}",
        cmd.telemetry.flags
    );
    assert!(s.latched);
    let before = s;
    for (field, value) in [(0, f64::INFINITY), (1, f64::NEG_INFINITY), (2, f64::NAN)] {
        let mut bad = good;
        match field {
            0 => bad.q[1] = value,
            1 => bad.dq[0] = value,
            _ => bad.p2[1] = value,
        }
        let cmd = ctrl.update(&mut s, &bad, &r, 1e-4, 1e-4);
        assert_eq!(cmd.u, Vector2::zeros());
        assert!(
            cmd.telemetry
                .flags
                .step
                .contains(StepFlags::NONFINITE_INPUT)
                && cmd.telemetry.flags.is_safe_command()
        );
        assert_eq!(
            law(&s),
            law(&before),
            "state must not advance on a bad sample"
        );
        assert!(
            s.supervisor.fault_s > before.supervisor.fault_s,
            "the fault timer counts it"
        );
    }
    let cmd = ctrl.update(&mut s, &good, &r, f64::NAN, 1e-4);
    assert!(
        cmd.telemetry
            .flags
            .step
            .contains(StepFlags::NONFINITE_INPUT)
            && cmd.telemetry.flags.is_safe_command()
    );
    assert_eq!(law(&s), law(&before));
    let mut bad_ref = r;
    bad_ref.dddq[0] = f64::NAN;
    assert!(ctrl
        .update(&mut s, &good, &bad_ref, 0.1, 1e-4)
        .telemetry
        .flags
        .step
        .contains(StepFlags::NONFINITE_INPUT));
    // Sane again: back to normal.
    let cmd = ctrl.update(&mut s, &good, &r, 0.2, 1e-4);
    assert!(cmd.telemetry.flags.is_nominal());
    assert!(s != before);
    s.reset();
    assert!(!s.latched && s.rise1 == Vector2::zeros() && s.w_hat.abs().max() == 0.0);
}

/// SPEC.md 2.6's policies alone: the clamp, hold-while-saturated, no
/// supervisor (the first version's controller).
fn clamp_alone() -> Ctrl<f64> {
    let mut cfg = paper::controller_config::<f64>();
    cfg.ppf.edge = crate::EdgePolicy::Clamp;
    cfg.anti_windup = crate::AntiWindup::Hold;
    cfg.supervisor.enabled = false;
    cfg.build(paper::nominal_arm()).unwrap()
}

#[test]
fn nonfinite_weight_rate_gives_safe_command() {
    // Γ so large that Γ z2 overflows: the weight rate of (34) is not finite
    // although every input is finite. The check of α̇2 must catch it (there
    // is no separate scan of Ŵ̇): safe command, weights untouched.
    let mut cfg = paper::controller_config::<f64>();
    cfg.rbf.gamma = Vector2::repeat(1e308);
    let ctrl = cfg.build(paper::nominal_arm()).unwrap();
    let mut s = ctrl.init_state();
    let (mut m, r) = paper_measurement(0.0, 1.0);
    m.dq[0] += 2.0; // |z2| > 1, so Γ z2 = ±∞
    let cmd = ctrl.update(&mut s, &m, &r, 0.0, 1e-4);
    assert!(
        cmd.telemetry
            .flags
            .step
            .contains(StepFlags::NONFINITE_INTERNAL),
        "{:?}",
        cmd.telemetry.flags
    );
    assert_eq!(cmd.u, Vector2::zeros());
    assert_eq!(s.w_hat.abs().max(), 0.0);
    // A sane Γ on the same sample: a normal step.
    let ok = controller::<f64>(Variant::PpfRiseNn).update(&mut s, &m, &r, 0.0, 1e-4);
    assert!(!ok
        .telemetry
        .flags
        .step
        .contains(StepFlags::NONFINITE_INTERNAL));
}

#[test]
fn envelope_violation_is_clamped_flagged_and_holds_adaptation() {
    // The clamp of SPEC.md 2.6 alone.
    let ctrl = clamp_alone();
    let mut s = ctrl.init_state();
    let (m, r) = paper_measurement(0.0, 1.0);
    ctrl.update(&mut s, &m, &r, 0.0, 1e-4);
    let t = 5.0; // μ ≈ 0.05: the envelope is ±0.01 rad
    let (mut m, r) = paper_measurement(t, 1.0);
    m.q[0] = r.q[0] + 0.05;
    let before = s;
    let cmd = ctrl.update(&mut s, &m, &r, t, 1e-4);
    let f = cmd.telemetry.flags;
    assert_eq!(
        [
            f.has(0, JointFlags::ENVELOPE_VIOLATED),
            f.has(1, JointFlags::ENVELOPE_VIOLATED)
        ],
        [true, false]
    );
    assert!(
        cmd.u.iter().all(|u| u.is_finite() && u.abs() <= 10.0),
        "{}",
        cmd.u
    );
    assert_eq!(s.rise1[0], before.rise1[0], "joint 1's integral is held");
    assert_eq!(
        s.w_hat.column(0),
        before.w_hat.column(0),
        "joint 1's weights are held"
    );
    assert_eq!(
        [
            f.has(0, JointFlags::EDGE_RELAXED),
            f.has(1, JointFlags::EDGE_RELAXED)
        ],
        [false, false]
    );
    assert!(
        cmd.telemetry.rho[0] > 1e9,
        "clamped ρ: {}",
        cmd.telemetry.rho[0]
    );
    // The baselines have no envelope: the same error is ordinary for them.
    for v in [Variant::RiseNn, Variant::Rise] {
        let c = controller::<f64>(v);
        let cmd = c.update(&mut c.init_state(), &m, &r, t, 1e-4);
        assert!(!cmd.telemetry.flags.any_joint(JointFlags::ENVELOPE_VIOLATED));
        assert_eq!(cmd.telemetry.rho, Vector2::repeat(1.0));
        assert!((cmd.telemetry.z1 - (m.q - r.q)).abs().max() < 1e-15);
    }
}

/// With the relaxed barrier (the default) the same exit is no special step:
/// flagged (outside (17), beyond the threshold), ρ bounded, the law acts and
/// joint 1's integrals and weights advance.
#[test]
fn envelope_exit_under_the_relaxed_barrier_keeps_the_law_acting() {
    let ctrl = controller::<f64>(Variant::PpfRiseNn);
    let mut s = ctrl.init_state();
    let (m, r) = paper_measurement(0.0, 1.0);
    ctrl.update(&mut s, &m, &r, 0.0, 1e-4);
    let t = 5.0;
    let (mut m, r) = paper_measurement(t, 1.0);
    m.q[0] = r.q[0] + 0.05; // 5× the envelope's half-width
    let before = s;
    let cmd = ctrl.update(&mut s, &m, &r, t, 1e-4);
    let (d, f) = (cmd.telemetry, cmd.telemetry.flags);
    assert_eq!(
        [
            f.has(0, JointFlags::ENVELOPE_VIOLATED),
            f.has(1, JointFlags::ENVELOPE_VIOLATED)
        ],
        [true, false]
    );
    assert_eq!(
        [
            f.has(0, JointFlags::EDGE_RELAXED),
            f.has(1, JointFlags::EDGE_RELAXED)
        ],
        [true, false]
    );
    assert!(!f.is_nominal() && f.latched.is_none());
    // ρ ≤ (1/k_lo + 1/k_up)/μ, k = 0.1 · 0.2: about 2000 at μ ≈ μ∞.
    assert!(
        d.rho[0] < 2.0 / (d.mu * 0.02) && d.rho[0] > 0.0,
        "ρ {}",
        d.rho[0]
    );
    assert!(cmd.u.iter().all(|u| u.is_finite() && u.abs() <= 10.0));
    assert_ne!(s.rise1[0], before.rise1[0], "joint 1's integral advances");
    assert_ne!(s.w_hat.column(0), before.w_hat.column(0));
    // The position feedback of (33) does not vanish: α2 differs from the
    // α2 at e = 0 by more than at the clamp.
    let clamp = clamp_alone();
    let mut sc = clamp.init_state();
    clamp.update(
        &mut sc,
        &paper_measurement(0.0, 1.0).0,
        &paper_measurement(0.0, 1.0).1,
        0.0,
        1e-4,
    );
    let at_clamp = clamp.update(&mut sc, &m, &r, t, 1e-4).telemetry;
    assert!(at_clamp.rho[0] > 1e9, "{}", at_clamp.rho[0]);
}

/// A step that ends with the safe command commits nothing, the
/// supervisor's counters included.
#[test]
fn safe_command_commits_nothing() {
    let ctrl = controller::<f64>(Variant::PpfRiseNn);
    let mut s = ctrl.init_state();
    let (m, r) = paper_measurement(0.0, 1.0);
    ctrl.update(&mut s, &m, &r, 0.0, 1e-4);
    let before = s;
    let (mut m, r) = paper_measurement(5.0, 1.0);
    m.q[0] = r.q[0] + 0.05;
    m.dq[0] = 1e300; // finite, but α̇2 overflows
    let cmd = ctrl.update(&mut s, &m, &r, 5.0, 1e-4);
    let f = cmd.telemetry.flags;
    assert!(
        f.step.contains(StepFlags::NONFINITE_INTERNAL) && f.is_safe_command(),
        "{f:?}"
    );
    assert_eq!(law(&s), law(&before));
}

#[test]
fn remark1_violation_is_flagged_at_first_update() {
    let ctrl = controller::<f64>(Variant::PpfRiseNn);
    let r = Sine::paper().at(0.0);
    let q0 = r.q + Vector2::new(0.2, 0.0); // envelope at t = 0 is ±0.16
    assert!(ctrl.check_remark1(&q0, &r.q).is_err());
    assert!(ctrl.check_remark1(&r.q, &r.q).is_ok());
    let m = Measurement {
        q: q0,
        dq: Vector2::zeros(),
        p1: Vector2::repeat(5e6),
        p2: Vector2::repeat(5e6),
    };
    let cmd = ctrl.update(&mut ctrl.init_state(), &m, &r, 0.0, 1e-4);
    assert!(cmd
        .telemetry
        .flags
        .step
        .contains(StepFlags::REMARK1_VIOLATED));
    assert!(cmd.u.iter().all(|u| u.is_finite()));
}

#[test]
fn saturation_clips_and_flags() {
    let ctrl = controller::<f64>(Variant::Rise);
    let mut s = ctrl.init_state();
    let (m, r) = paper_measurement(1.0, 1.0);
    ctrl.update(&mut s, &m, &r, 1.0, 1e-4);
    // A large rate error drives the command far beyond 10 V.
    let mut m2 = m;
    m2.dq[1] += 50.0;
    let before = s;
    let cmd = ctrl.update(&mut s, &m2, &r, 1.0 + 1e-4, 1e-4);
    assert!(
        cmd.telemetry.u_unsat[1].abs() > 10.0,
        "{}",
        cmd.telemetry.u_unsat
    );
    assert_eq!(cmd.u[1].abs(), 10.0);
    assert!(cmd.telemetry.flags.has(1, JointFlags::SATURATED));
    // Back-calculation (the default) moves the integral so as to lower the
    // excess: u_unsat φ1 contains −rise2, so rise2 moves with the excess.
    let excess = cmd.telemetry.u_unsat[1] - cmd.u[1];
    let moved = s.rise2[1] - before.rise2[1];
    assert!(
        moved != 0.0 && moved.signum() == excess.signum(),
        "moved {moved}, excess {excess}"
    );
    assert_eq!(s.w_hat, before.w_hat, "the weights are held");
    // With Hold, the integral is frozen.
    let mut cfg = paper::controller_config::<f64>().with_variant(Variant::Rise);
    cfg.anti_windup = crate::AntiWindup::Hold;
    let hold = cfg.build(paper::nominal_arm()).unwrap();
    let mut s = hold.init_state();
    hold.update(&mut s, &m, &r, 1.0, 1e-4);
    let before = s;
    let cmd = hold.update(&mut s, &m2, &r, 1.0 + 1e-4, 1e-4);
    assert!(cmd.telemetry.flags.has(1, JointFlags::SATURATED));
    assert_eq!(s.rise2[1], before.rise2[1], "Hold freezes the integral");
}

/// A wound-up second RISE integral unwinds under back-calculation: with the
/// arm at rest on a constant reference late in the run (e = 0, so z2 = 0
/// and the first integrand is 0; μ constant) and the second stage's own
/// gains negligible, the only thing that moves u is the anti-windup. A wound integral that saturates
/// the valve comes back to the limit within a few T_aw; Hold keeps it
/// saturated for good.
#[test]
fn a_wound_up_integral_unwinds() {
    let run = |aw: crate::AntiWindup<f64>| {
        let mut cfg = paper::controller_config::<f64>();
        cfg.anti_windup = aw;
        cfg.supervisor.enabled = false;
        cfg.gains.kr2 = Vector2::repeat(1e-12);
        cfg.gains.beta2 = Vector2::repeat(1e-12);
        let ctrl = cfg.build(paper::nominal_arm()).unwrap();
        let mut s = ctrl.init_state();
        let r = Reference::constant(Vector2::new(1.0, 0.2));
        let m = Measurement {
            q: r.q,
            dq: Vector2::zeros(),
            p1: Vector2::new(4e6, 5e6),
            p2: Vector2::new(2e6, 4e6),
        };
        // Late in the run (μ ≈ μ∞, ρ constant), so nothing else moves.
        ctrl.update(&mut s, &m, &r, 10.0, 1e-4);
        // Wind the integral: −rise2/φ1 alone is then far beyond 10 V.
        s.rise2[1] -= 1e7;
        // Samples with a saturation excess u_unsat − u above 1 V.
        let mut wound = 0;
        let mut first = 0.0;
        for k in 1..=20_000 {
            let cmd = ctrl.update(&mut s, &m, &r, 10.0 + k as f64 * 1e-4, 1e-4);
            let excess = cmd.telemetry.u_unsat[1] - cmd.u[1];
            if k == 1 {
                first = excess;
            }
            wound += usize::from(excess > 1.0);
        }
        (first, wound)
    };
    let (first, wound_bc) = run(crate::AntiWindup::BackCalculation { time_s: 0.05 });
    let (_, wound_hold) = run(crate::AntiWindup::Hold);
    assert!(
        first > 100.0,
        "the wound integral saturates the valve: excess {first} V"
    );
    // The excess decays with T_aw = 50 ms (back-calculation brings the
    // command to the limit, not below: nothing else acts here), linearly at
    // 10 × 10 V / T_aw while above the cap of 10 × the limit, then
    // exponentially: below 1 V after about (first − 100)/2000 + ln(100) T_aw.
    let expected = ((first - 100.0) / 2000.0 + 100f64.ln() * 0.05) / 1e-4;
    std::println!(
        "back-calculation: excess above 1 V for {wound_bc} samples (expected about {expected:.0})"
    );
    assert!(
        (wound_bc as f64) < 1.2 * expected,
        "excess above 1 V for {wound_bc} samples"
    );
    assert_eq!(wound_hold, 20_000, "Hold never unwinds");
}

#[test]
fn extreme_but_finite_inputs_stay_finite() {
    let mut rng = Rng::new(9);
    for v in Variant::ALL {
        let ctrl = controller::<f64>(v);
        for k in 0..400 {
            let mag = 10f64.powi((k % 40) * 8 - 160);
            let x =
                |rng: &mut Rng| Vector2::new(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0)) * mag;
            let m = Measurement {
                q: x(&mut rng),
                dq: x(&mut rng),
                p1: x(&mut rng),
                p2: x(&mut rng),
            };
            let r = Reference {
                q: x(&mut rng),
                dq: x(&mut rng),
                ddq: x(&mut rng),
                dddq: x(&mut rng),
            };
            let mut s = ctrl.init_state();
            for _ in 0..3 {
                let cmd = ctrl.update(&mut s, &m, &r, rng.uniform(0.0, 100.0), 1e-4);
                assert!(
                    cmd.u.iter().all(|u| u.is_finite() && u.abs() <= 10.0),
                    "{}: {m:?} -> {}",
                    v.name(),
                    cmd.u
                );
                assert!(s
                    .rise1
                    .iter()
                    .chain(s.rise2.iter())
                    .chain(s.w_hat.iter())
                    .all(|x| x.is_finite()));
            }
        }
    }
}

#[test]
fn first_update_has_zero_rise_offsets() {
    // At the first update z2 = z2(0) and z3 = z3(0), so the RISE terms reduce to −integral = 0.
    let ctrl = controller::<f64>(Variant::PpfRiseNn);
    let (m, r) = paper_measurement(0.0, 1.0);
    let cmd = ctrl.update(&mut ctrl.init_state(), &m, &r, 0.0, 1e-4);
    assert_eq!(cmd.telemetry.u_rise, Vector2::zeros());
    let d = cmd.telemetry;
    let sum = d.u_a + d.u_s + d.u_rise;
    assert!((sum - d.u_unsat).abs().max() < 1e-12);
}

#[test]
fn weights_stay_within_bounds() {
    let mut cfg = paper::controller_config::<f64>();
    cfg.rbf.w_max = Vector2::new(1.0, 1.0);
    cfg.rbf.w_min = Vector2::new(-1.0, -1.0);
    let ctrl = cfg.build(paper::nominal_arm()).unwrap();
    let mut s = ctrl.init_state();
    let sine = Sine::paper();
    for k in 0..2000 {
        let t = k as f64 * 1e-3;
        let r = sine.at(t);
        let m = Measurement {
            q: r.q + Vector2::new(0.05, 0.05),
            dq: r.dq,
            p1: Vector2::repeat(5e6),
            p2: Vector2::repeat(5e6),
        };
        ctrl.update(&mut s, &m, &r, t, 1e-3);
    }
    assert!(
        s.w_hat.iter().all(|w| w.abs() <= 1.0),
        "{}",
        s.w_hat.abs().max()
    );
    assert!(s.w_hat.abs().max() > 0.5, "weights did adapt");
}

#[test]
fn generic_over_joint_count() {
    // A 3-joint controller on a 3-link arm with three rotary actuators builds and runs.
    use crate::{
        Actuator, Compensator, ControllerConfig, ErrorTransform, Friction, Gains, HydraulicJoint,
        Hydraulics, PlanarArmConfig, PpfConfig, RbfConfig, RbfLayout, Supply,
    };
    use nalgebra::Vector3;
    let v = |x: f64| SVector::<f64, 3>::repeat(x);
    let joint = HydraulicJoint {
        actuator: Actuator::Rotary,
        area_1: 3.5e-5,
        area_2: 3.5e-5,
        dead_volume_1_m3: 7e-5,
        dead_volume_2_m3: 7e-5,
        leakage: 1e-13,
        valve_gain: 4e-9,
    };
    let layout = RbfLayout::<f64, 19>::grid(
        Vector3::new(0.5, 0.0, 0.0),
        Vector3::new(0.3, 0.3, 0.3),
        true,
    )
    .unwrap();
    let cfg = ControllerConfig {
        gains: Gains {
            k1: v(5.0),
            k2: v(10.0),
            k3: v(20.0),
            ks: v(1.0),
            kr1: v(100.0),
            kr2: v(10.0),
            beta1: v(0.05),
            beta2: v(0.1),
        },
        transform: ErrorTransform::Ppf,
        compensator: Compensator::Rbf,
        ppf: PpfConfig::paper(),
        rbf: RbfConfig {
            layout: [layout; 3],
            gamma: v(10.0),
            w_min: v(-100.0),
            w_max: v(100.0),
            w_dot_max: v(1e6),
        },
        hydraulics: Hydraulics {
            supply: Supply {
                bulk_modulus_pa: 7e8,
                supply_pressure_pa: 1e7,
                return_pressure_pa: 0.0,
            },
            joints: [joint; 3],
        },
        valve_limit_v: v(10.0),
        acceleration: crate::AccelerationEstimator::default(),
        anti_windup: crate::AntiWindup::default(),
        supervisor: crate::SupervisorConfig::default(),
    };
    let arm = PlanarArmConfig {
        link_length_m: v(0.5),
        com_distance_m: v(0.25),
        mass_kg: v(3.0),
        inertia_kgm2: v(0.06),
        payload_kg: 1.0,
        gravity_mps2: 9.81,
        friction: Friction::zero(),
    }
    .build()
    .unwrap();
    let ctrl = cfg.build(arm).unwrap();
    let m = Measurement {
        q: v(0.5),
        dq: v(0.0),
        p1: v(5e6),
        p2: v(4e6),
    };
    let cmd = ctrl.update(
        &mut ctrl.init_state(),
        &m,
        &Reference::constant(v(0.5)),
        0.0,
        1e-4,
    );
    assert!(cmd.telemetry.flags.is_nominal());
    assert!(cmd.u.iter().all(|u| u.is_finite()));
}

/// Reference values written out from the equations, independent of the
/// implementation: what the `scalar_f64` half of [`for_each_scalar!`]
/// compares with (comparing f64 with the f64 implementation would be the
/// code against itself).
mod closed_form {
    use nalgebra::Vector2;

    /// z1 (20) and ρ (21) of the paper's envelope (μ0 = 0.8, μ∞ = 0.05,
    /// κ = 2, δ = δ̄ = 0.2, so no shift) away from the relaxed edge.
    pub fn ppf(e: &Vector2<f64>, t: f64) -> (Vector2<f64>, Vector2<f64>) {
        let mu = (0.8 - 0.05) * (-2.0 * t).exp() + 0.05;
        let d = 0.2;
        let l = e / mu;
        (
            l.map(|l| 0.5 * ((l + d) / (d - l)).ln()),
            l.map(|l| 0.5 * (1.0 / (l + d) + 1.0 / (d - l)) / mu),
        )
    }

    /// τ = M q̈ + C q̇ + G (65)–(70) plus the friction (2), for the nominal
    /// arm's parameters.
    pub fn inverse_dynamics(q: &Vector2<f64>, dq: &Vector2<f64>, a: &Vector2<f64>) -> Vector2<f64> {
        let p = *crate::paper::nominal_arm::<f64>().config();
        let (m, c, g) = crate::arm::planar::tests::closed_form(&p, *q, *dq);
        m * a + c * dq + g + friction(&p.friction, dq)
    }

    /// (2): α1 (tanh β1 v − tanh β2 v) + α2 tanh β3 v + α3 v.
    pub fn friction(f: &crate::Friction<f64, 2>, v: &Vector2<f64>) -> Vector2<f64> {
        Vector2::from_fn(|i, _| {
            let v = v[i];
            f.alpha1[i] * ((f.beta1[i] * v).tanh() - (f.beta2[i] * v).tanh())
                + f.alpha2[i] * (f.beta3[i] * v).tanh()
                + f.alpha3[i] * v
        })
    }

    /// (30): h_ij = exp(−‖χ_i − c_ij‖² / (2 b_ij²)) over the paper layout's
    /// active nodes, 0 elsewhere; χ_i = (q, q̇, q̈) of joint i.
    pub fn activation(
        q: &Vector2<f64>,
        dq: &Vector2<f64>,
        ddq: &Vector2<f64>,
        j: usize,
        i: usize,
    ) -> f64 {
        let l = &crate::paper::rbf::<f64>().layout[i];
        if j >= l.count {
            return 0.0;
        }
        let c = l.centres.column(j);
        let d2 = (q[i] - c[0]).powi(2) + (dq[i] - c[1]).powi(2) + (ddq[i] - c[2]).powi(2);
        (-d2 / (2.0 * l.widths[j].powi(2))).exp()
    }
}

/// The equation-level checks once per scalar: each part in `T` against the
/// same part in f64 (a real check for f32, the code against itself for
/// f64) and against the equations written out in [`closed_form`] (the
/// check the f64 instantiation is there for), with tolerances scaled by
/// `T`'s machine epsilon. The hydraulics' force coefficients have no
/// written-out reference here: for f64 they are covered by hydraulics.rs's
/// own tests only.
macro_rules! for_each_scalar {
    ($($name:ident: $t:ty),*) => {$(
        mod $name {
            use super::*;
            use crate::{ArmDynamics, Friction, PpfConfig};
            type T = $t;

            fn to_t(v: &Vector2<f64>) -> Vector2<T> {
                v.map(|x| x as T)
            }
            fn close(have: &Vector2<T>, want: &Vector2<f64>, rel: f64) -> bool {
                let eps = f64::from(T::EPSILON);
                (0..2).all(|i| (f64::from(have[i]) - want[i]).abs() <= rel * eps * want[i].abs().max(1.0))
            }

            #[test]
            fn ppf_transform() {
                let (p, p64) = (PpfConfig::<T, 2>::paper().build().unwrap(), PpfConfig::<f64, 2>::paper().build().unwrap());
                let mut rng = Rng::new(11);
                let mut written_out = 0;
                for _ in 0..200 {
                    let t = rng.uniform(0.0, 5.0);
                    let mu = p64.mu(t).0;
                    let e = Vector2::new(rng.uniform(-0.19, 0.19), rng.uniform(-0.19, 0.19)) * mu;
                    let de = Vector2::new(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0));
                    // The inputs as T sees them, so that the reference and T
                    // evaluate at the same point.
                    let (e_t, t_t) = (to_t(&e), t as T);
                    let have = p.transform(&e_t, &to_t(&de), &Vector2::zeros(), t_t);
                    let want = p64.transform(&e, &de, &Vector2::zeros(), t);
                    // z1 and ρ condition like 1/(δ − |λ|): allow 400 ε near the edge.
                    assert!(close(&have.z1, &want.z1, 400.0), "z1 {} vs {}", have.z1, want.z1);
                    assert!(close(&have.rho, &want.rho, 400.0), "ρ {} vs {}", have.rho, want.rho);
                    if !have.relaxed.iter().any(|&r| r) {
                        let (z1, rho) = closed_form::ppf(&e_t.map(f64::from), f64::from(t_t));
                        assert!(close(&have.z1, &z1, 400.0), "z1 {} vs (20) {}", have.z1, z1);
                        assert!(close(&have.rho, &rho, 400.0), "ρ {} vs (21) {}", have.rho, rho);
                        written_out += 1;
                    }
                }
                assert!(written_out > 100, "{written_out} samples off the relaxed edge");
            }

            #[test]
            fn arm_and_friction() {
                let (arm, arm64) = (paper::nominal_arm::<T>(), paper::nominal_arm::<f64>());
                let mut rng = Rng::new(12);
                for _ in 0..200 {
                    let q = Vector2::new(rng.uniform(-2.0, 2.0), rng.uniform(-2.0, 2.0));
                    let dq = Vector2::new(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0));
                    let a = Vector2::new(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0));
                    let (q_t, dq_t, a_t) = (to_t(&q), to_t(&dq), to_t(&a));
                    let have = arm.inverse_dynamics(&q_t, &dq_t, &a_t);
                    let want = arm64.inverse_dynamics(&q, &dq, &a);
                    assert!(close(&have, &want, 200.0), "τ {have} vs {want}");
                    let want = closed_form::inverse_dynamics(&q_t.map(f64::from), &dq_t.map(f64::from), &a_t.map(f64::from));
                    assert!(close(&have, &want, 200.0), "τ {have} vs (65)–(70) {want}");
                    let f: Friction<T, 2> = arm.config().friction;
                    assert!(close(&f.torque(&dq_t), &arm64.config().friction.torque(&dq), 200.0));
                    let want = closed_form::friction(&arm64.config().friction, &dq_t.map(f64::from));
                    assert!(close(&f.torque(&dq_t), &want, 200.0), "friction vs (2) {want}");
                }
            }

            #[test]
            fn network_and_hydraulics() {
                let (net, net64) = (paper::rbf::<T>().build().unwrap(), paper::rbf::<f64>().build().unwrap());
                let (h, h64) = (paper::hydraulics::<T>(), paper::hydraulics::<f64>());
                let mut rng = Rng::new(13);
                for _ in 0..200 {
                    let r = Sine::random(&mut rng).at(rng.uniform(0.0, 10.0));
                    let (q, dq, ddq) = (to_t(&r.q), to_t(&r.dq), to_t(&r.ddq));
                    let a = net.activations(&q, &dq, &ddq, &to_t(&r.dddq));
                    let a64 = net64.activations(&r.q, &r.dq, &r.ddq, &r.dddq);
                    let worst = (0..27).flat_map(|j| (0..2).map(move |i| (j, i)))
                        .map(|(j, i)| (f64::from(a.h[(j, i)]) - a64.h[(j, i)]).abs()).fold(0.0, f64::max);
                    assert!(worst < 50.0 * f64::from(T::EPSILON), "activation differs by {worst:e}");
                    let (q, dq, ddq) = (q.map(f64::from), dq.map(f64::from), ddq.map(f64::from));
                    let worst = (0..27).flat_map(|j| (0..2).map(move |i| (j, i)))
                        .map(|(j, i)| (f64::from(a.h[(j, i)]) - closed_form::activation(&q, &dq, &ddq, j, i)).abs())
                        .fold(0.0, f64::max);
                    assert!(worst < 50.0 * f64::from(T::EPSILON), "activation differs from (30) by {worst:e}");
                    let (p1, p2) = (Vector2::new(rng.uniform(1e6, 9e6), rng.uniform(1e6, 9e6)), Vector2::new(rng.uniform(1e6, 9e6), rng.uniform(1e6, 9e6)));
                    let f = h.force_coefficients(&to_t(&r.q), &to_t(&r.dq), &to_t(&p1), &to_t(&p2), 1.0);
                    let f64c = h64.force_coefficients(&r.q, &r.dq, &p1, &p2, 1.0);
                    assert!(close(&f.phi1_pos, &f64c.phi1_pos, 100.0) && close(&f.phi1_neg, &f64c.phi1_neg, 100.0));
                    assert!(close(&f.phi2, &f64c.phi2, 100.0));
                }
            }
        }
    )*};
}

for_each_scalar!(scalar_f32: f32, scalar_f64: f64);

/// The supervisor, one test per criterion: each latches with its reason
/// (`flags.latched`), the latching step and every later one return the hold
/// command, no state of the law advances while latched (a nominal
/// measurement included), and only `reset()` clears it.
mod supervisor {
    use super::*;
    use crate::supervisor::{LatchReason, SafeMode};

    /// The paper's controller with the hold safe mode (the checks below
    /// need a command that depends on the measurement), edited.
    fn ctrl(edit: impl FnOnce(&mut crate::ControllerConfig<f64, 2, 27>)) -> Ctrl<f64> {
        let mut cfg = paper::controller_config::<f64>();
        cfg.supervisor.safe_mode = SafeMode::hold_for_envelope(&cfg.ppf, &cfg.valve_limit_v);
        edit(&mut cfg);
        cfg.build(paper::nominal_arm()).unwrap()
    }

    /// The default safe mode closes the valve: u = 0 on every joint from the
    /// latching step on, whatever the measurement.
    #[test]
    fn close_valve_is_the_default_safe_mode() {
        let cfg = paper::controller_config::<f64>();
        assert_eq!(cfg.supervisor.safe_mode, SafeMode::CloseValve);
        let c = cfg.build(paper::nominal_arm()).unwrap();
        let mut s = c.init_state();
        let mut latched = 0;
        for k in 0..2_000 {
            // 5× the envelope, held: stuck after T_s = 0.5 s.
            let (mut m, r) = at([0.05, 0.0]);
            m.dq = Vector2::new(0.3 * (k as f64 * 0.01).sin(), -0.2);
            let cmd = c.update(&mut s, &m, &r, 10.0 + k as f64 * 1e-3, 1e-3);
            if cmd.telemetry.flags.latched.is_some() {
                assert_eq!(cmd.u, Vector2::zeros());
                latched += 1;
            }
        }
        assert!(latched > 1_400, "latched for {latched} steps");
    }

    /// Late in the run (μ ≈ μ∞: the envelope is ±0.01 rad), on a constant
    /// reference, the arm at rest with static pressures.
    fn at(q_err: [f64; 2]) -> (Measurement<f64, 2>, Reference<f64, 2>) {
        let r = Reference::constant(Vector2::new(1.0, 0.2));
        let m = Measurement {
            q: r.q + Vector2::from(q_err),
            dq: Vector2::zeros(),
            p1: Vector2::new(4e6, 5e6),
            p2: Vector2::new(2e6, 4e6),
        };
        (m, r)
    }

    /// Steps `drive(k)` from t = 10 s at 1 ms until a latch, then checks the
    /// latch's contract; returns the latch time (s after 10).
    fn latch_and_check(
        c: &Ctrl<f64>,
        want: LatchReason,
        drive: impl Fn(usize) -> (Measurement<f64, 2>, Reference<f64, 2>),
    ) -> f64 {
        let mut s = c.init_state();
        let dt = 1e-3;
        let mut latched_at = None;
        for k in 0..10_000 {
            let t = 10.0 + k as f64 * dt;
            let (m, r) = drive(k);
            let before = s;
            let cmd = c.update(&mut s, &m, &r, t, dt);
            if let Some(reason) = cmd.telemetry.flags.latched {
                assert_eq!(reason, want);
                latched_at = Some(k as f64 * dt);
                // The latching step advanced nothing of the law.
                assert_eq!(
                    (s.rise1, s.rise2, s.w_hat),
                    (before.rise1, before.rise2, before.w_hat)
                );
                let latch = s.supervisor.latch.expect("latch stored");
                assert_eq!((latch.reason, latch.q_hold), (want, m.q));
                // Its command is the hold's: u = sat(−kp (q − q_hold) − kd q̇), q = q_hold.
                let SafeMode::HoldPosition {
                    kd_v_s_per_rad,
                    limit_v,
                    ..
                } = c.config().supervisor.safe_mode
                else {
                    unreachable!()
                };
                let want_u =
                    (-kd_v_s_per_rad.component_mul(&m.dq)).zip_map(&limit_v, |u, l| u.clamp(-l, l));
                assert_eq!(cmd.u, want_u);
                break;
            }
        }
        let t_latch = latched_at.unwrap_or_else(|| panic!("{want:?} never latched"));
        // Latched: a nominal measurement 2 mrad off the hold position gets the
        // hold command; nothing advances; the flag stays.
        let (mut m, r) = at([0.0, 0.0]);
        m.q = s.supervisor.latch.unwrap().q_hold + Vector2::new(0.002, 0.0);
        let frozen = s;
        let cmd = c.update(&mut s, &m, &r, 30.0, 1e-3);
        assert_eq!(cmd.telemetry.flags.latched, Some(want));
        let SafeMode::HoldPosition { kp_v_per_rad, .. } = c.config().supervisor.safe_mode else {
            unreachable!()
        };
        assert!(
            (cmd.u[0] + kp_v_per_rad[0] * 0.002).abs() < 1e-12,
            "{}",
            cmd.u
        );
        // Nothing but the time of the last update.
        assert_eq!(s.last_t, Some(30.0));
        assert_eq!(
            ControllerState { last_t: None, ..s },
            ControllerState {
                last_t: None,
                ..frozen
            }
        );
        // Only reset() clears it.
        s.reset();
        assert!(s.supervisor.latch.is_none());
        let (m, r) = at([0.0, 0.0]);
        let cmd = c.update(&mut s, &m, &r, 0.0, 1e-3);
        assert_eq!(cmd.telemetry.flags.latched, None);
        t_latch
    }

    #[test]
    fn stuck_outside() {
        let c = ctrl(|_| {});
        // 0.05 rad, 5× the envelope, held there: no progress.
        let t_latch = latch_and_check(&c, LatchReason::Stuck { joint: 0 }, |_| at([0.05, 0.0]));
        assert!((0.499..=0.502).contains(&t_latch), "{t_latch}");
    }

    #[test]
    fn outside_for_too_long_although_coming_back() {
        // Saturation and the outside share off: 40× the bound saturates
        // the valve and is well outside, which would latch first.
        let c = ctrl(|cfg| {
            cfg.supervisor.max_saturated_share = 1.0;
            cfg.supervisor.max_outside_share = 1.0;
        });
        // From 40× the bound, back by 0.1 % per step: always progress, still
        // outside after T_o = 3 s.
        let t_latch = latch_and_check(&c, LatchReason::Outside { joint: 0 }, |k| {
            at([0.4 * 0.999f64.powi(k as i32), 0.0])
        });
        assert!((2.999..=3.002).contains(&t_latch), "{t_latch}");
    }

    #[test]
    fn repeated_exits() {
        let c = ctrl(|_| {});
        // 20 ms outside every 0.2 s: the 8th exit, at 1.4 s, latches.
        let t_latch = latch_and_check(&c, LatchReason::RepeatedExits { joint: 1 }, |k| {
            at([0.0, if k % 200 < 20 { 0.02 } else { 0.0 }])
        });
        assert!((1.399..=1.401).contains(&t_latch), "{t_latch}");
    }

    #[test]
    fn saturation() {
        // Stuck off: the error sits just outside (1.2× the bound, not "well
        // outside") without progress, and a rate error far beyond what the
        // valve gives saturates it.
        let c = ctrl(|cfg| cfg.supervisor.max_stuck_s = f64::INFINITY);
        let t_latch = latch_and_check(&c, LatchReason::Saturation { joint: 1 }, |_| {
            let (mut m, r) = at([0.0, 0.012]);
            m.dq[1] = 50.0;
            (m, r)
        });
        // The share reaches 0.5 after ln 2 · W_s ≈ 0.69 s of saturation; the
        // command swings once from +10 V to −10 V through ~23 unsaturated
        // samples at 0.17–0.19 s (the inconsistent input: q̇ = 50 rad/s, q
        // fixed), which delays it to 0.72 s.
        assert!((0.69..=0.75).contains(&t_latch), "{t_latch}");
    }

    #[test]
    fn joint_range() {
        let c = ctrl(|cfg| cfg.supervisor.q_max_rad = Vector2::new(1.005, 10.0));
        let t_latch = latch_and_check(&c, LatchReason::JointRange { joint: 0 }, |k| {
            at([if k < 100 { 0.0 } else { 0.006 }, 0.0])
        });
        assert!((0.0995..=0.1005).contains(&t_latch), "{t_latch}");
    }

    #[test]
    fn error_limit() {
        let c = ctrl(|cfg| cfg.supervisor.max_error_rad = Vector2::new(0.1, 0.1));
        let t_latch = latch_and_check(&c, LatchReason::ErrorLimit { joint: 1 }, |k| {
            at([0.0, if k < 50 { 0.0 } else { -0.2 }])
        });
        assert!((0.0495..=0.0505).contains(&t_latch), "{t_latch}");
    }

    #[test]
    fn input_fault() {
        let c = ctrl(|_| {});
        // A pressure sensor stuck at an implausible reading: 0 V from the
        // first step, latched after T_f = 0.2 s.
        let t_latch = latch_and_check(&c, LatchReason::InputFault { joint: 0 }, |_| {
            let (mut m, r) = at([0.0, 0.0]);
            m.p1[0] = 1e300;
            (m, r)
        });
        assert!((0.199..=0.201).contains(&t_latch), "{t_latch}");
    }

    /// Disabled, it never latches, whatever the inputs.
    #[test]
    fn disabled_never_latches() {
        let c = ctrl(|cfg| cfg.supervisor.enabled = false);
        let mut s = c.init_state();
        for k in 0..5000 {
            let (m, r) = at([0.5, -0.5]);
            let cmd = c.update(&mut s, &m, &r, 10.0 + k as f64 * 1e-3, 1e-3);
            assert_eq!(cmd.telemetry.flags.latched, None);
        }
    }
}

#[test]
fn negative_dt_is_flagged_bad_dt_not_nonfinite_input() {
    // Old behaviour: a negative dt was reported as `nonfinite_input`.
    let ctrl = controller::<f64>(Variant::PpfRiseNn);
    let mut s = ctrl.init_state();
    let (good, r) = paper_measurement(0.0, 1.0);
    ctrl.update(&mut s, &good, &r, 0.0, 1e-4);
    let before = s;
    for (k, dt) in [-1e-4, f64::INFINITY, f64::NAN].into_iter().enumerate() {
        let f = ctrl
            .update(&mut s, &good, &r, 1e-4 * (k + 1) as f64, dt)
            .telemetry
            .flags;
        assert!(
            f.step.contains(StepFlags::BAD_DT)
                && !f.step.contains(StepFlags::NONFINITE_INPUT)
                && f.is_safe_command(),
            "dt {dt}: {f:?}"
        );
        assert_eq!(law(&s), law(&before));
    }
}

#[test]
fn dt_1e300_is_flagged_and_leaves_the_state() {
    // Old behaviour: dt = 1e300 advanced the integrals to ~1e300 with no
    // flag, and the next sane step overflowed (the state was poisoned).
    let ctrl = controller::<f64>(Variant::PpfRiseNn);
    let mut s = ctrl.init_state();
    let (good, r) = paper_measurement(0.0, 1.0);
    ctrl.update(&mut s, &good, &r, 0.0, 1e-4);
    let before = s;
    let f = ctrl.update(&mut s, &good, &r, 1e-4, 1e300).telemetry.flags;
    assert!(
        f.step.contains(StepFlags::BAD_DT) && f.is_safe_command(),
        "{f:?}"
    );
    assert_eq!(law(&s), law(&before));
    let just_over = ctrl
        .update(
            &mut s,
            &good,
            &r,
            2e-4,
            crate::backstepping::MAX_DT_S * 1.000_001,
        )
        .telemetry
        .flags;
    assert!(just_over.step.contains(StepFlags::BAD_DT));
    let cmd = ctrl.update(&mut s, &good, &r, 3e-4, 1e-4);
    assert!(
        cmd.telemetry.flags.is_nominal(),
        "{:?}",
        cmd.telemetry.flags
    );
    assert!(s.rise1.iter().chain(s.rise2.iter()).all(|x| x.abs() < 1e6));
}

#[test]
fn two_loops_on_one_state_are_flagged_bad_time() {
    // Old behaviour: two loops driving one state each advanced its
    // integrals at every sample (twice per sample in all), with no flag.
    let ctrl = controller::<f64>(Variant::PpfRiseNn);
    let (good, r) = paper_measurement(0.0, 1.0);
    let mut shared = ctrl.init_state();
    let mut alone = ctrl.init_state();
    for k in 0..50 {
        let t = k as f64 * 1e-4;
        let a = ctrl.update(&mut shared, &good, &r, t, 1e-4);
        let b = ctrl.update(&mut shared, &good, &r, t, 1e-4);
        let solo = ctrl.update(&mut alone, &good, &r, t, 1e-4);
        assert!(
            !a.telemetry.flags.step.contains(StepFlags::BAD_TIME)
                && !a.telemetry.flags.is_safe_command()
        );
        assert!(
            b.telemetry.flags.step.contains(StepFlags::BAD_TIME) && b.u == Vector2::zeros(),
            "step {k}"
        );
        assert_eq!(a.u, solo.u, "the first loop is unaffected");
    }
    assert_eq!(
        law(&shared),
        law(&alone),
        "the second loop advanced nothing"
    );
    // Backwards and negative times too; reset() starts a new run.
    assert!(ctrl
        .update(&mut shared, &good, &r, 1e-3, 1e-4)
        .telemetry
        .flags
        .step
        .contains(StepFlags::BAD_TIME));
    assert!(ctrl
        .update(&mut shared, &good, &r, -1.0, 1e-4)
        .telemetry
        .flags
        .step
        .contains(StepFlags::BAD_TIME));
    shared.reset();
    assert!(ctrl
        .update(&mut shared, &good, &r, 0.0, 1e-4)
        .telemetry
        .flags
        .is_nominal());
}

#[test]
fn an_f32_clock_that_stops_advancing_is_not_flagged_bad_time() {
    // A firmware clock `t = k as f32 * Ts` at 10 kHz repeats values once
    // ulp(t) > Ts/2 (after about 17 min): one loop, not two. The first
    // version of the check flagged 18 % of the samples at 1024 s, 50 % at
    // 2000 s (0 V commands), and an accumulated `t += Ts` latched the
    // supervisor's input fault within 0.2 s.
    let ctrl = controller::<f32>(Variant::PpfRiseNn);
    let (mut m, r) = paper_measurement(0.0, 1.0);
    (m.q, m.dq) = (r.q, r.dq); // on the trajectory: nothing else to latch on
    let (m, r) = (to32(&m), ref32(&r));
    let mut s = ctrl.init_state();
    let mut repeats = 0;
    let mut last = f32::NEG_INFINITY;
    for k in 20_000_000u32..20_020_000 {
        let t = k as f32 * 1e-4;
        repeats += usize::from(t == last);
        last = t;
        let f = ctrl.update(&mut s, &m, &r, t, 1e-4).telemetry.flags;
        assert!(
            !f.step.contains(StepFlags::BAD_TIME) && f.latched.is_none(),
            "k = {k}"
        );
    }
    assert!(repeats > 5_000, "the clock did repeat: {repeats}");
    // An accumulated clock that stopped at 2048 s.
    let mut t = 2048.0_f32;
    for _ in 0..5_000 {
        t += 1e-4;
        let f = ctrl.update(&mut s, &m, &r, t, 1e-4).telemetry.flags;
        assert!(!f.step.contains(StepFlags::BAD_TIME) && f.latched.is_none());
    }
    // Equal times with a resolvable step still are a second loop.
    let mut s = ctrl.init_state();
    ctrl.update(&mut s, &m, &r, 1.0, 1e-4);
    assert!(ctrl
        .update(&mut s, &m, &r, 1.0, 1e-4)
        .telemetry
        .flags
        .step
        .contains(StepFlags::BAD_TIME));
}

#[test]
fn mass_kg_negative_zero_is_refused() {
    // Old behaviour: -0.0 passed `>= 0` and the arm validated.
    let mut cfg = paper::arm_config::<f64>();
    cfg.mass_kg[0] = -0.0;
    assert_eq!(
        cfg.validate(),
        Err(crate::ConfigError::Negative("arm.mass_kg").in_joint(0))
    );
    cfg.mass_kg[0] = 0.0;
    assert_ne!(
        cfg.validate(),
        Err(crate::ConfigError::Negative("arm.mass_kg").in_joint(0))
    );
}
