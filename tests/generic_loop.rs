//! The generic closed loop with its second plant and second control law:
//! computed torque on the rigid arm driven by ideal torques, PD on the
//! hydraulic arm, and the stepping simulator against the batch run.

use hydro::core::na::{SVector, Vector2};
use hydro::core::{paper, PdController, PlanarArm, PrescribedPerformance, Variant};
use hydro::sim::computed_torque::ComputedTorque;
use hydro::sim::reference::Sinusoid;
use hydro::sim::run::{simulate, Loop, Method, NoHooks, SimConfig, Simulator};
use hydro::sim::scenario::Scenario;
use hydro::sim::torque_arm::{JointState, TorqueArm};

fn trajectory() -> Sinusoid<2> {
    // The paper's (71).
    Sinusoid {
        amplitude: Vector2::new(0.4, 0.2),
        omega_rad_s: Vector2::new(1.2, 2.0),
        phase_rad: Vector2::zeros(),
        offset: Vector2::new(1.0, 0.2),
    }
}

fn envelope() -> PrescribedPerformance<f64, 2> {
    paper::controller_config::<f64>().ppf.build().unwrap()
}

fn true_arm() -> PlanarArm<f64, 2> {
    paper::arm_config::<f64>().build().unwrap()
}

/// 10 s at T_s = 0.1 ms, the shipped scenarios' sample period: 100 000
/// samples (friction's tanh(100 q̇) switches within a millisecond, which a
/// held torque cannot follow).
fn sim() -> SimConfig {
    SimConfig {
        ts_s: 1e-4,
        substeps: 1,
        duration_s: 10.0,
        record_every: 100,
    }
}

/// Computed torque (Kp 400, Kd 40, ±500 N·m) on `nominal` driving the
/// true arm on ideal torques from q(0) = `q0` at rest, along (71).
fn computed_torque_run(nominal: PlanarArm<f64, 2>, q0: Vector2<f64>) -> hydro::sim::run::RunOutput {
    let arm = true_arm();
    let plant = TorqueArm {
        arm,
        tau1: Sinusoid::zero(),
    };
    let r = trajectory();
    let env = envelope();
    let ct = ComputedTorque::new(
        nominal,
        SVector::repeat(400.0),
        SVector::repeat(40.0),
        SVector::repeat(500.0),
    )
    .unwrap();
    let l = Loop {
        plant: &plant,
        nominal: &nominal,
        trajectory: &r,
        envelope: &env,
        x0: JointState {
            q: q0,
            dq: Vector2::zeros(),
        },
        sim: sim(),
        method: Method::Rk4,
        supply_acceleration: false,
    };
    simulate(&l, &ct, None).expect("finite")
}

#[test]
fn computed_torque_on_the_exact_model_converges() {
    let out = computed_torque_run(true_arm(), Vector2::new(1.05, 0.15));
    assert_eq!(out.recording.len(), 1001);
    for (i, m) in out.metrics.iter().enumerate() {
        // e(0) = 0.05 rad decays with ë + 40 ė + 400 e = 0.
        assert!(m.max_abs_e >= 0.049, "joint {i}: max |e| {}", m.max_abs_e);
        assert!(
            m.max_abs_e_late < 1e-3,
            "joint {i}: late max |e| {}",
            m.max_abs_e_late
        );
        assert!(m.nn_rms_err.is_none());
        // The exact model: no lumped uncertainty.
        assert_eq!(m.delta_rms, 0.0, "joint {i}");
    }
}

#[test]
fn computed_torque_on_the_nominal_model_stays_bounded_and_sees_delta() {
    // 60 % of the true masses and friction: the law tracks with a bounded
    // error, and Δd of (28) is the true-minus-nominal inverse dynamics.
    let out = computed_torque_run(paper::nominal_arm::<f64>(), trajectory().value(0.0));
    for (i, m) in out.metrics.iter().enumerate() {
        assert!(
            m.max_abs_e_late < 0.2,
            "joint {i}: late max |e| {}",
            m.max_abs_e_late
        );
        assert!(
            m.max_abs_e_late > 1e-3,
            "joint {i}: late max |e| {}",
            m.max_abs_e_late
        );
        assert!(m.delta_rms > 1.0, "joint {i}: RMS Δd {}", m.delta_rms);
    }
}

#[test]
fn pd_on_the_hydraulic_arm_stays_bounded() {
    let setup = Scenario::paper().build::<2>().unwrap();
    let (_, env) = setup.controller_and_envelope(Variant::Rise);
    let pd = PdController::new(
        SVector::repeat(20.0),
        SVector::repeat(1.0),
        setup.controller.valve_limit_v,
    )
    .unwrap();
    let l = Loop {
        sim: SimConfig {
            ts_s: 1e-4,
            substeps: 1,
            duration_s: 5.0,
            record_every: 100,
        },
        ..setup.closed_loop(&env, Method::Rk4)
    };
    let out = simulate(&l, &pd, None).expect("finite");
    for (i, m) in out.metrics.iter().enumerate() {
        assert!(m.max_abs_e < 0.5, "joint {i}: max |e| {}", m.max_abs_e);
        assert!(
            m.max_abs_e_late > 1e-3,
            "joint {i}: PD has no exact tracking"
        );
        assert!(m.nn_rms_err.is_none());
    }
}

#[test]
fn stepping_is_the_batch_run_bit_for_bit() {
    let setup = Scenario::paper().build::<2>().unwrap();
    let (ctrl, env) = setup.controller_and_envelope(Variant::PpfRiseNn);
    let l = Loop {
        sim: SimConfig {
            duration_s: 0.5,
            record_every: 7,
            ..setup.sim
        },
        ..setup.closed_loop(&env, Method::Rk4)
    };
    let batch = simulate(&l, &ctrl, None).expect("finite");
    let mut hooks = NoHooks;
    let mut s = Simulator::new(&l, &ctrl, &mut hooks);
    s.advance_to(0.25).unwrap();
    assert_eq!(s.index(), (0.25 / l.sim.ts_s).round() as u64);
    assert!((s.time() - 0.25).abs() < 1e-12);
    while s.step().unwrap() {}
    assert!(s.is_done());
    let stepped = s.finish();
    assert_eq!(stepped.recording, batch.recording);
    assert_eq!(stepped.metrics, batch.metrics);
    assert_eq!(stepped.final_state, batch.final_state);
}

#[test]
fn set_command_replaces_the_held_command() {
    let setup = Scenario::paper().build::<2>().unwrap();
    let (ctrl, env) = setup.controller_and_envelope(Variant::PpfRiseNn);
    let l = Loop {
        sim: SimConfig {
            duration_s: 0.05,
            ..setup.sim
        },
        ..setup.closed_loop(&env, Method::Rk4)
    };
    let run = |external: Option<SVector<f64, 2>>| {
        let mut hooks = NoHooks;
        let mut s = Simulator::new(&l, &ctrl, &mut hooks);
        while !s.is_done() {
            let u = s.sample();
            s.set_command(external.unwrap_or(u));
            s.integrate().unwrap();
        }
        (s.state().q, s.finish())
    };
    let (q_own, own) = run(None);
    let batch = simulate(&l, &ctrl, None).unwrap();
    assert_eq!(own.final_state, batch.final_state);
    let (q_zero, _) = run(Some(SVector::zeros()));
    assert_ne!(q_own, q_zero);
}

#[test]
fn suspending_and_resuming_at_every_sample_is_the_batch_run() {
    // The Python stepper resumes the run for each call: that must not
    // change a bit.
    let setup = Scenario::paper().build::<2>().unwrap();
    let (ctrl, env) = setup.controller_and_envelope(Variant::PpfRiseNn);
    let l = Loop {
        sim: SimConfig {
            duration_s: 0.05,
            record_every: 3,
            ..setup.sim
        },
        ..setup.closed_loop(&env, Method::Rk4)
    };
    let batch = simulate(&l, &ctrl, None).unwrap();
    let mut hooks = NoHooks;
    let mut run = Simulator::new(&l, &ctrl, &mut hooks).suspend();
    loop {
        let mut hooks = NoHooks;
        let mut s = Simulator::resume(&l, &ctrl, &mut hooks, run);
        s.integrate().unwrap();
        let done = s.index() == s.last_index();
        if done {
            s.sample();
            assert_eq!(s.finish().recording, batch.recording);
            break;
        }
        run = s.suspend();
    }
    let mut hooks = NoHooks;
    let s = Simulator::new(&l, &ctrl, &mut hooks);
    assert_eq!(s.suspend().index(), 0);
}
