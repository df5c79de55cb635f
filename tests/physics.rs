//! The physical plant (issue 12): its limits hold in the Monte-Carlo, a run
//! that drives the actuators into their stops and cavitates a chamber is
//! integrated accurately by RK4, and the ideal plant is the paper's.

use hydro::core::na::SVector;
use hydro::core::PlanarArm;
use hydro::sim::hydraulic_arm::{ArmState, HydraulicArm};
use hydro::sim::integrate::{AdaptiveStats, DormandPrince, Integrator, Rk4};
use hydro::sim::scenario::Scenario;

type Arm2 = HydraulicArm<PlanarArm<f64, 2>, 2>;

/// How far below the cavitation floor a chamber may end up (Pa): the
/// floor is approached asymptotically, and an RK4 step can overshoot it
/// slightly (measured at most 0.44 kPa, in the 600 N·m pulse run).
const FLOOR_TOLERANCE_PA: f64 = 1e3;

/// One millisecond of the plant from (t, x) with the input held.
type Step = dyn Fn(&Arm2, f64, &ArmState<2>, &SVector<f64, 2>) -> ArmState<2>;

/// The valve commands of the open-loop "slam": both valves fully open one
/// way, then the other, then shut while the arm moves (V).
fn slam(t: f64) -> SVector<f64, 2> {
    if t < 0.6 {
        SVector::from([10.0, 10.0])
    } else if t < 1.2 {
        SVector::from([-10.0, -10.0])
    } else {
        SVector::zeros()
    }
}

/// Open loop over [0, 2 s] with the input switched on a 1 ms grid, the
/// plant integrated by `step` over each millisecond. Returns the state at
/// every millisecond.
fn open_loop(plant: &Arm2, x0: ArmState<2>, step: &Step) -> Vec<ArmState<2>> {
    open_loop_with(plant, x0, &slam, step)
}

/// [`open_loop`] under another valve schedule.
fn open_loop_with(
    plant: &Arm2,
    x0: ArmState<2>,
    schedule: &dyn Fn(f64) -> SVector<f64, 2>,
    step: &Step,
) -> Vec<ArmState<2>> {
    let mut x = x0;
    let mut out = vec![x];
    for k in 0..2000 {
        let t = f64::from(k) * 1e-3;
        x = step(plant, t, &x, &schedule(t));
        out.push(x);
    }
    out
}

fn rk4(n: u32) -> impl Fn(&Arm2, f64, &ArmState<2>, &SVector<f64, 2>) -> ArmState<2> {
    move |p, t, x, u| {
        let h = 1e-3 / f64::from(n);
        let mut x = *x;
        for j in 0..n {
            x = Rk4.step(p, t + f64::from(j) * h, &x, u, h);
        }
        x
    }
}

fn dp5(rtol: f64) -> impl Fn(&Arm2, f64, &ArmState<2>, &SVector<f64, 2>) -> ArmState<2> {
    move |p, t, x, u| {
        let dp = DormandPrince {
            atol: ArmState {
                q: SVector::repeat(1e-13),
                dq: SVector::repeat(1e-13),
                p1: SVector::repeat(1e-4),
                p2: SVector::repeat(1e-4),
            },
            rtol,
            h_min: 1e-14,
            h_max: 1e-4,
        };
        let mut stats = AdaptiveStats::default();
        dp.integrate(p, (t, t + 1e-3), x, u, 1e-6, &mut stats)
            .expect("adaptive reference")
            .0
    }
}

/// max over the trajectory of |q − q_ref| (rad) and |P − P_ref| (Pa).
fn deviation(a: &[ArmState<2>], b: &[ArmState<2>]) -> (f64, f64) {
    a.iter().zip(b).fold((0.0, 0.0), |(dq, dp), (x, y)| {
        (
            dq.max((x.q - y.q).abs().max()),
            dp.max((x.p1 - y.p1).abs().max())
                .max((x.p2 - y.p2).abs().max()),
        )
    })
}

/// The open-loop slam on the paper plant drives both actuators into their
/// upper stops (0.5–0.6 s) and, once the valves shut at 1.2 s, cavitates
/// the cylinder's chambers (joint 1). The adaptive Dormand–Prince 5(4)
/// holds the error: rtol 1e-10 and 1e-12 agree to 7e-10 rad (asserted
/// 1e-8; measured 9.4e-10). Fixed-step RK4 does not: each contact's onset
/// is a kink in the force, across which RK4 loses its order, so its error
/// jumps at the hit and then stays: 2.6e-4 rad at the Monte-Carlo's
/// 0.1 ms, 1.2e-4 at 0.05 ms, 2.8e-5 at 0.025 ms (halving gains 2.1× and
/// 4.4×, not 16×). Asserted: below 1e-3 rad at 0.1 ms, and each halving
/// reduces it. Runs that hit a stop are therefore flagged (`end_stop_s`), and
/// `--adaptive-rtol` is the integrator for them when accuracy matters.
#[test]
fn stop_hit_and_cavitation_need_the_adaptive_integrator() {
    let setup = Scenario::paper().build::<2>().unwrap();
    let plant = setup.plant;
    let reference = open_loop(&plant, setup.x0, &dp5(1e-12));
    // What the run goes through, on the reference.
    let mut hit = [false; 2];
    let mut cavitated = [false; 2];
    let mut deepest = [0.0f64; 2];
    let floor = plant.physics.fluid.floor_pa();
    for x in &reference {
        let l = plant.physics.limits(&plant.hydraulics, &x.q, &x.p1, &x.p2);
        for i in 0..2 {
            hit[i] |= l.on_stop[i];
            cavitated[i] |= l.cavitating[i];
            deepest[i] = deepest[i].max(l.penetration[i]);
            assert!(
                x.p1[i].min(x.p2[i]) >= floor - FLOOR_TOLERANCE_PA,
                "joint {}: pressure {} below the floor {floor}",
                i + 1,
                x.p1[i].min(x.p2[i])
            );
        }
    }
    println!("stops hit {hit:?} (deepest {deepest:?}), cavitated {cavitated:?}");
    assert!(
        hit.iter().all(|&h| h) && cavitated[0],
        "the slam did not do what it is for"
    );
    let (eq, ep) = deviation(&open_loop(&plant, setup.x0, &dp5(1e-10)), &reference);
    println!("Dormand–Prince rtol 1e-10 against 1e-12: {eq:.3e} rad, {ep:.3e} Pa");
    assert!(
        eq < 1e-8,
        "the adaptive integrator does not hold: {eq:e} rad"
    );
    let mut last = None;
    for n in [10, 20, 40] {
        let (eq, ep) = deviation(&open_loop(&plant, setup.x0, &rk4(n)), &reference);
        println!(
            "RK4 at {:.3} ms: max |q − q_ref| {eq:.3e} rad, max |P − P_ref| {ep:.3e} Pa{}",
            1.0 / f64::from(n),
            last.map(|(a, b): (f64, f64)| format!(" (halving: {:.1}x, {:.1}x)", a / eq, b / ep))
                .unwrap_or_default()
        );
        if n == 10 {
            assert!(eq < 1e-3, "RK4 at 0.1 ms: {eq:e} rad");
        }
        if let Some((a, _)) = last {
            assert!(a > eq, "halving did not reduce the error: {a:e} → {eq:e}");
        }
        last = Some((eq, ep));
    }
}

/// The closed loop on a stop: the 600 N·m pulse of the fault table (0.2 s
/// on joint 2 at 4 s, beyond the actuator's 350 N·m) drives joint 2 past
/// its range onto the upper stop, where the supervisor latches
/// `joint-range` and closes the valves. Asserted: the joint is held by
/// the stop (penetration under 0.01 rad; measured below), the pressures
/// stay above the cavitation floor (within [`FLOOR_TOLERANCE_PA`]) and
/// within 25 % above the relief setting (measured 13.87 MPa against 12:
/// the pulse drives the rotor faster than the servo valve's rated flow,
/// which passes at +10 %). Step halving on the penetration: RK4 at Ts is
/// 13 % off Dormand–Prince (rtol 1e-9), at Ts/2 3.9 % (asserted: the
/// halving brings it closer, within 10 %); the time on the stop agrees to
/// 2 ms.
#[test]
fn a_torque_pulse_ends_on_the_stop() {
    use hydro::core::Variant;
    use hydro::sim::robustness::{Fault, Faults, TimedFault};
    use hydro::sim::run::{simulate_with, Method};
    let mut s = Scenario::paper();
    s.sim_mut().duration_s = 6.0;
    let setup = s.build::<2>().unwrap();
    let physics = setup.plant.physics;
    let (controller, envelope) = setup.controller_and_envelope(Variant::PpfRiseNn);
    let mut results = vec![];
    for (name, method, substeps) in [
        ("RK4 at Ts", Method::Rk4, 1),
        ("RK4 at Ts/2", Method::Rk4, 2),
        (
            "Dormand–Prince 1e-9",
            Method::DormandPrince { rtol: 1e-9 },
            1,
        ),
    ] {
        let mut l = setup.closed_loop(&envelope, method);
        l.sim.substeps = substeps;
        let mut hooks = Faults {
            faults: vec![TimedFault {
                fault: Fault::TorquePulse {
                    joint: 1,
                    torque_nm: 600.0,
                },
                start_s: 4.0,
                end_s: 4.2,
            }],
        };
        let out = simulate_with(&l, &controller, &mut hooks, None).expect("finite");
        let m = &out.metrics[1];
        println!(
            "{name}: latch {:?}; joint 2: {:.3} s on the stop, deepest {:.4e} rad, {:.3} s outside its range, pressures {:.4} to {:.4} MPa",
            out.latch, m.end_stop_s, m.max_penetration, m.outside_range_s, m.p_min_pa / 1e6, m.p_max_pa / 1e6
        );
        let latch = out.latch.clone().expect("latched");
        assert_eq!((latch.reason.as_str(), latch.joint), ("joint-range", 2));
        assert!(m.end_stop_s > 0.5 && m.max_penetration < 0.01, "{m:?}");
        for (i, j) in out.metrics.iter().enumerate() {
            let r = physics.joints[i].relief.setting_pa;
            assert!(
                j.p_min_pa >= physics.fluid.floor_pa() - FLOOR_TOLERANCE_PA,
                "joint {}: {}",
                i + 1,
                j.p_min_pa
            );
            assert!(j.p_max_pa <= 1.25 * r, "joint {}: {}", i + 1, j.p_max_pa);
        }
        results.push(m.max_penetration);
    }
    let (at_ts, at_half) = (
        (results[0] / results[2] - 1.0).abs(),
        (results[1] / results[2] - 1.0).abs(),
    );
    println!(
        "penetration: RK4 at Ts and Ts/2 against the adaptive reference: {:.1} % and {:.1} %",
        100.0 * at_ts,
        100.0 * at_half
    );
    assert!(at_half < at_ts && at_half < 0.1, "{results:?}");
}

/// The check: in the ±40 % Monte-Carlo at 1 ms (plant RK4 at
/// 0.1 ms), no chamber pressure goes below the cavitation floor, none rises
/// above the relief setting by more than its override at the largest
/// servo-valve flow of the study (10 % at the nominal rated flow, × 1.4 for
/// the study's valve gains: 14 %), and no piston passes a stop by more than
/// 1 mm (0.01 rad rotary; these runs touch no stop: the contact bound is
/// `the_stops_hold_within_the_contact_models_penetration`). The runs do
/// reach the floor and the relief (asserted), so the check bites; measured
/// extremes are printed (highest 12.72 MPa against 12 × 1.14).
#[test]
fn monte_carlo_stays_inside_the_physical_limits() {
    use hydro::sim::robustness::{monte_carlo, McConfig};
    for s in [Scenario::paper(), Scenario::heavy()] {
        let setup = s.build::<2>().unwrap();
        let physics = setup.plant.physics;
        let cfg = McConfig {
            runs: 60,
            seed: 7_700,
            ..McConfig::default()
        };
        let r = monte_carlo(&s, &cfg, None).unwrap();
        let floor = physics.fluid.floor_pa();
        let (mut cav, mut rel) = (0, 0);
        for j in &r.joints {
            let i = j.joint - 1;
            let setting = physics.joints[i].relief.setting_pa;
            println!(
                "{} joint {}: {} runs cavitating, {} at relief, {} on a stop; pressures {:.4} to {:.4} MPa (floor {:.4}, setting {:.1}); deepest {:.3e}",
                s.name(), j.joint, j.runs_cavitating, j.runs_relief, j.runs_end_stop,
                j.min_p_pa / 1e6, j.max_p_pa / 1e6, floor / 1e6, setting / 1e6, j.worst_penetration
            );
            assert!(
                j.min_p_pa >= floor - FLOOR_TOLERANCE_PA,
                "{}: {} below the floor",
                s.name(),
                j.min_p_pa
            );
            assert!(
                j.max_p_pa <= 1.14 * setting,
                "{}: {} above the relief",
                s.name(),
                j.max_p_pa
            );
            let stop = if i == 0 { 1e-3 } else { 1e-2 };
            assert!(
                j.worst_penetration <= stop,
                "{}: penetration {}",
                s.name(),
                j.worst_penetration
            );
            cav += j.runs_cavitating;
            rel += j.runs_relief;
        }
        assert!(
            cav > 0 && rel > 0,
            "{}: no run reached the limits",
            s.name()
        );
        assert_eq!(r.failed, 0);
    }
}

/// Both arms driven open loop into their stops with their real inertia
/// (the slam above, and both valves fully open at −10 V for 2 s), RK4 at
/// 0.1 ms: each stop holds its actuator within the contact model's
/// penetration bound, the undamped spring's δ ≤ F/k + √((F/k)² + m_a v²/k)
/// for the push F (the relief force A p_cr (1 + override) plus gravity and
/// τ1 over J_a), the approach speed v and the inertia at the actuator m_a =
/// M_ii/J_a² (the other joints locked: a conservative choice), all taken at
/// the contact (measured against it below); no
/// chamber goes more than [`FLOOR_TOLERANCE_PA`] below the floor, also
/// with the least entrained air a scenario may declare (the floor is
/// sharpest there: measured 0.35 kPa past it on heavy at −10 V).
#[test]
fn the_stops_hold_within_the_contact_models_penetration() {
    use hydro::core::ArmDynamics;
    use hydro::sim::scenario::MIN_ENTRAINED_AIR;
    let down = |_t: f64| SVector::from([-10.0, -10.0]);
    let least_air = |mut s: Scenario| {
        s.config_mut::<2>().unwrap().physics.entrained_air = Some(MIN_ENTRAINED_AIR);
        s
    };
    for s in [
        Scenario::paper(),
        Scenario::heavy(),
        least_air(Scenario::paper()),
        least_air(Scenario::heavy()),
    ] {
        let setup = s.build::<2>().unwrap();
        let plant = setup.plant;
        let ph = plant.physics;
        for (label, schedule) in [
            ("slam", &slam as &dyn Fn(f64) -> SVector<f64, 2>),
            ("-10 V", &down),
        ] {
            let xs = open_loop_with(&plant, setup.x0, schedule, &rk4(10));
            let mut worst = [(0.0f64, 0.0f64); 2]; // (penetration, bound)
            let mut approach = [0.0f64; 2];
            let mut p_min = f64::INFINITY;
            for x in &xs {
                let kin = plant.hydraulics.kinematics(&x.q);
                let l = ph.limits(&plant.hydraulics, &x.q, &x.p1, &x.p2);
                let m = plant.arm.mass_matrix(&x.q);
                let g = plant.arm.gravity(&x.q);
                p_min = p_min.min(x.p1.min()).min(x.p2.min());
                for i in 0..2 {
                    let ja = kin.ja[i].abs();
                    let v = (kin.ja[i] * x.dq[i]).abs();
                    if !l.on_stop[i] {
                        approach[i] = v;
                        continue;
                    }
                    let j = &plant.hydraulics.joints[i];
                    let stop = ph.joints[i].stop;
                    let relief = ph.joints[i].relief.setting_pa * 1.1;
                    let push = j.area_1.max(j.area_2) * relief
                        + (g[i].abs() + plant.disturbance.tau1.amplitude[i].abs()) / ja;
                    // The inertia with the other joints locked, M_ii: at
                    // least the free-joint 1/(M⁻¹)_ii (Schur complement),
                    // and with the latter the bound fails when both joints
                    // sit on their stops (paper at −10 V, joint 1: 2.07e-4 m
                    // against 1.71e-4).
                    let ma = m[(i, i)] / (ja * ja);
                    let fk = push / stop.stiffness;
                    let bound =
                        fk + (fk * fk + ma * approach[i] * approach[i] / stop.stiffness).sqrt();
                    if l.penetration[i] > worst[i].0 {
                        worst[i] = (l.penetration[i], bound.max(worst[i].1));
                    }
                }
            }
            println!("{} {label}: deepest penetration / bound per joint {worst:?}; lowest pressure {p_min:.4e} Pa", s.name());
            assert!(
                worst.iter().any(|w| w.0 > 0.0),
                "{} {label}: no stop hit",
                s.name()
            );
            for (i, w) in worst.iter().enumerate() {
                assert!(
                    w.0 <= w.1,
                    "{} {label} joint {}: {} past the bound {}",
                    s.name(),
                    i + 1,
                    w.0,
                    w.1
                );
            }
            assert!(
                p_min >= ph.fluid.floor_pa() - FLOOR_TOLERANCE_PA,
                "{} {label}: {p_min}",
                s.name()
            );
        }
    }
}

/// A study integrates at its own step: the stops and relief valves are
/// validated there too (at 1 ms the paper's cylinder stop has |s| h = 3.4).
#[test]
fn a_study_at_a_coarse_plant_step_is_refused() {
    use hydro::sim::robustness::{monte_carlo, McConfig};
    let cfg = McConfig {
        runs: 1,
        ts_s: 1e-3,
        substeps: 1,
        ..McConfig::default()
    };
    let e = monte_carlo(&Scenario::paper(), &cfg, None).expect_err("1 ms plant step accepted");
    assert_eq!(e.field, "physics.stop_stiffness[0]", "{e}");
    assert!(e.reason.contains("--substeps 1"), "{e}");
    let fine = McConfig {
        substeps: 10,
        ..cfg
    };
    assert!(monte_carlo(&Scenario::paper(), &fine, None).is_ok());
}

/// The adaptive integrator tells a state gone non-finite from a collapsed
/// step: an external torque that turns NaN at 50 ms makes every stage from
/// there non-finite, which Dormand–Prince reports once its smallest step
/// fails; the run reports `NonFiniteState` at the sample it started from
/// (before issue 14's fix: `StepTooSmall`, "step collapsed"). A torque
/// that jumps by 10^9 N·m inside a sample (finite everywhere) is a real
/// collapse: no step is small enough to meet the tolerance across it.
#[test]
fn dormand_prince_reports_a_non_finite_state_not_a_collapsed_step() {
    use hydro::core::Variant;
    use hydro::sim::run::{simulate_with, Hooks, Method, SimError};
    struct Torque(fn(f64) -> f64);
    impl<S> Hooks<S, 2> for Torque {
        fn has_torque(&self) -> bool {
            true
        }
        fn torque(&self, t: f64) -> SVector<f64, 2> {
            SVector::from([(self.0)(t), 0.0])
        }
    }
    let mut s = Scenario::paper();
    s.sim_mut().duration_s = 0.1;
    let setup = s.build::<2>().unwrap();
    let (controller, envelope) = setup.controller_and_envelope(Variant::PpfRiseNn);
    let l = setup.closed_loop(&envelope, Method::DormandPrince { rtol: 1e-9 });
    let ts = l.sim.ts_s;
    let k_nan = (0.05 / ts).round() as u64;
    let nan = |t: f64| if t >= 0.05 + 0.5e-4 { f64::NAN } else { 0.0 };
    let err = simulate_with(&l, &controller, &mut Torque(nan), None).unwrap_err();
    assert!(
        matches!(err.error, SimError::NonFiniteState { step, .. } if step == k_nan),
        "{:?} (the torque turns NaN inside sample {k_nan})",
        err.error
    );
    assert!(err.partial.final_state.iter().all(|v| v.is_finite()));
    let jump = |t: f64| if t >= 0.05 + 0.5e-4 { 1e9 } else { 0.0 };
    let err = simulate_with(&l, &controller, &mut Torque(jump), None).unwrap_err();
    assert!(
        matches!(err.error, SimError::StepTooSmall { step, .. } if step == k_nan),
        "{:?}",
        err.error
    );
}
