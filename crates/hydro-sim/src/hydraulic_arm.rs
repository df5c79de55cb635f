//! The "true" plant: a rigid arm (any [`ArmDynamics`]) driven by valve-
//! controlled hydraulic actuators (paper Section II, SPEC.md section 1).
//!
//! State x = [q, q̇, P1, P2] (4n numbers, named fields):
//!
//! ```text
//! q̈  = M⁻¹(q) ( Ja(q) (A1 P1 − A2 P2) − C(q, q̇) q̇ − G(q) − Tf(q̇) − τ1(t) )   (1), (11)
//! Ṗ1 = βe/V1 ( Q1 − A1 Ja q̇ − Ct (P1 − P2)) + τ2/(A1 + A2)                    (8)
//! Ṗ2 = βe/V2 (−Q2 + A2 Ja q̇ + Ct (P1 − P2)) − τ2/(A1 + A2)                    (8)
//! ```
//!
//! with the signed-square-root valve flows (9)–(10) and τ2 injected
//! differentially so that ẋ3 receives exactly +τ2 (SPEC.md 1.7). The
//! equations of the arm and of the hydraulics are hydro-core's, the same
//! ones the controller's nominal model uses.
//!
//! With [`PlantModel::Physical`] the pressures follow (P2) instead, with the
//! entrained-air bulk modulus (P1) and the relief flows (P3), and the end
//! stops' contact torques Ja F (P4) join the joint torque of (1)
//! ([`crate::physics`]). [`PlantModel::Ideal`] is the paper's plant above,
//! bit for bit.

use crate::integrate::RK4_STAGE_TIMES;
use crate::physics::{AirSeries, LimitState, Physics, PlantModel};
use crate::plant::{JointPlant, OdeState, Plant};
use crate::reference::Sinusoid;
use hydro_core::hydraulics::Kinematics;
use hydro_core::na::{SMatrix, SVector};
use hydro_core::real::{sin_cos, sin_cos_near};
use hydro_core::{Actuator, ArmDynamics, Hydraulics, Measurement, Reference, TrigAnchor};

/// The physical state [q, q̇, P1, P2].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmState<const N: usize> {
    /// Joint angles (rad).
    pub q: SVector<f64, N>,
    /// Joint rates (rad/s).
    pub dq: SVector<f64, N>,
    /// Chamber 1 pressures (Pa).
    pub p1: SVector<f64, N>,
    /// Chamber 2 pressures (Pa).
    pub p2: SVector<f64, N>,
}

impl<const N: usize> ArmState<N> {
    /// The state as a flat array [q, q̇, P1, P2] (4n numbers).
    pub fn to_flat(&self) -> Vec<f64> {
        [self.q, self.dq, self.p1, self.p2]
            .iter()
            .flat_map(|v| v.iter().copied())
            .collect()
    }

    /// The inverse of [`to_flat`](Self::to_flat); `None` unless `x.len() == 4n`.
    pub fn from_flat(x: &[f64]) -> Option<Self> {
        if x.len() != 4 * N {
            return None;
        }
        let part = |k: usize| SVector::from_column_slice(&x[k * N..(k + 1) * N]);
        Some(Self {
            q: part(0),
            dq: part(1),
            p1: part(2),
            p2: part(3),
        })
    }
}

impl<const N: usize> OdeState for ArmState<N> {
    fn add_scaled(&self, h: f64, dx: &Self) -> Self {
        Self {
            q: self.q + dx.q * h,
            dq: self.dq + dx.dq * h,
            p1: self.p1 + dx.p1 * h,
            p2: self.p2 + dx.p2 * h,
        }
    }

    fn is_finite(&self) -> bool {
        [self.q, self.dq, self.p1, self.p2]
            .iter()
            .all(|v| v.iter().all(|x| x.is_finite()))
    }

    fn scaled_error(&self, x_new: &Self, err: &Self, atol: &Self, rtol: f64) -> f64 {
        let parts = [
            (self.q, x_new.q, err.q, atol.q),
            (self.dq, x_new.dq, err.dq, atol.dq),
            (self.p1, x_new.p1, err.p1, atol.p1),
            (self.p2, x_new.p2, err.p2, atol.p2),
        ];
        let sum: f64 = parts
            .iter()
            .flat_map(|(x, xn, e, a)| {
                (0..N).map(move |i| {
                    let sc = a[i] + rtol * x[i].abs().max(xn[i].abs());
                    (e[i] / sc).powi(2)
                })
            })
            .sum();
        (sum / (4 * N) as f64).sqrt()
    }
}

/// Disturbances τ1 (torque, (1)) and τ2 (actuator force rate, (14)).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Disturbance<const N: usize> {
    /// τ1(t), N·m (72).
    pub tau1: Sinusoid<N>,
    /// τ2(t), N/s for cylinders, N·m/s for rotary actuators (73).
    pub tau2: Sinusoid<N>,
}

impl<const N: usize> Disturbance<N> {
    /// No disturbance.
    pub fn zero() -> Self {
        Self {
            tau1: Sinusoid::zero(),
            tau2: Sinusoid::zero(),
        }
    }
}

/// The hydraulic manipulator: arm + actuators + disturbances.
#[derive(Debug, Clone, Copy)]
pub struct HydraulicArm<A, const N: usize> {
    /// Rigid-body dynamics (the true parameters).
    pub arm: A,
    /// Actuators, valves and supply (the true parameters).
    pub hydraulics: Hydraulics<f64, N>,
    /// τ1, τ2.
    pub disturbance: Disturbance<N>,
    /// The physical limits: which model acts, and what the detection
    /// measures against (the relief settings, the stops, the joint range).
    pub physics: Physics<N>,
}

impl<A: ArmDynamics<f64, N>, const N: usize> HydraulicArm<A, N> {
    /// Load force x3 = A1 P1 − A2 P2 (13).
    pub fn load_force(&self, x: &ArmState<N>) -> SVector<f64, N> {
        self.hydraulics.load_force(&x.p1, &x.p2)
    }

    /// Chamber-1 pressures that hold the arm static at `q` (q̇ = 0, u = 0)
    /// against gravity and τ1(t), given the chamber-2 pressures:
    /// Ja (A1 P1 − A2 P2) = G(q) + Tf(0) + τ1(t).
    pub fn static_pressures(
        &self,
        q: &SVector<f64, N>,
        p2: &SVector<f64, N>,
        t: f64,
    ) -> SVector<f64, N> {
        let torque = self.arm.gravity(q)
            + self.arm.friction(&SVector::zeros())
            + self.disturbance.tau1.value(t);
        let ja = self.hydraulics.jacobian(q);
        SVector::from_fn(|i, _| {
            let j = &self.hydraulics.joints[i];
            (torque[i] / ja[i] + j.area_2 * p2[i]) / j.area_1
        })
    }

    /// The joint acceleration q̈ of (1) at time t and state x (it does not
    /// depend on the valve command: the valve acts on the pressure rates),
    /// with the end stops' torques under the physical model.
    pub fn acceleration(&self, t: f64, x: &ArmState<N>) -> SVector<f64, N> {
        let kin = self.kinematics_without_slope(&x.q);
        self.acceleration_with(&kin, &self.disturbance.tau1.value(t), x, &mut Air::Direct)
    }

    /// The end stops' joint torques Ja F of (P4) (zero under the ideal model).
    pub fn stop_torque(&self, kin: &Kinematics<f64, N>, x: &ArmState<N>) -> SVector<f64, N> {
        let mut tau = SVector::zeros();
        if self.physics.model == PlantModel::Ideal {
            return tau;
        }
        for (i, (j, l)) in self
            .hydraulics
            .joints
            .iter()
            .zip(&self.physics.joints)
            .enumerate()
        {
            // x_a from V1 = V01 + A1 x_a (8): the kinematics already hold it.
            let xa = (kin.v1[i] - j.dead_volume_1_m3) / j.area_1;
            let dxa = kin.ja[i] * x.dq[i];
            tau[i] = kin.ja[i] * l.stop.force(xa, dxa); // (P4)
        }
        tau
    }

    /// q̈ of (1) with τ1 given (its value at the state's time).
    fn acceleration_with(
        &self,
        kin: &Kinematics<f64, N>,
        tau1: &SVector<f64, N>,
        x: &ArmState<N>,
        air: &mut Air<'_, N>,
    ) -> SVector<f64, N> {
        // (1), (11). A non-positive-definite M (impossible for a valid arm)
        // gives NaN, which the runner reports as a non-finite state.
        let torque = kin.ja.component_mul(&self.load_force(x)) - tau1 + self.stop_torque(kin, x);
        let (q, dq) = (&x.q, &x.dq);
        match air {
            Air::Direct => self.arm.forward_dynamics(q, dq, &torque),
            Air::Anchor(a) => self.arm.forward_dynamics_near(q, dq, &torque, &mut a.arm),
            Air::Near(a, _) => self
                .arm
                .forward_dynamics_near(q, dq, &torque, &mut { a.arm }),
        }
        .unwrap_or(SVector::repeat(f64::NAN))
    }

    /// The chamber pressure rates (Ṗ1, Ṗ2): (8) under the ideal model,
    /// (P2) under the physical one.
    pub fn pressure_rates(
        &self,
        kin: &Kinematics<f64, N>,
        t: f64,
        x: &ArmState<N>,
        u: &SVector<f64, N>,
    ) -> (SVector<f64, N>, SVector<f64, N>) {
        self.pressure_rates_with(kin, &self.disturbance.tau2.value(t), x, u, Air::Direct)
    }

    /// [`pressure_rates`](Self::pressure_rates) with τ2 given (its value at
    /// the state's time).
    fn pressure_rates_with(
        &self,
        kin: &Kinematics<f64, N>,
        tau2: &SVector<f64, N>,
        x: &ArmState<N>,
        u: &SVector<f64, N>,
        air: Air<'_, N>,
    ) -> (SVector<f64, N>, SVector<f64, N>) {
        let h = &self.hydraulics;
        if self.physics.model == PlantModel::Ideal {
            return h.pressure_rates_with(kin, &x.dq, &x.p1, &x.p2, u, tau2); // (8)–(10)
        }
        let (q1, q2) = h.valve_flows(u, &x.p1, &x.p2); // (9)–(10)
        let beta_l = h.supply.bulk_modulus_pa;
        let mut dp1 = SVector::zeros();
        let mut dp2 = SVector::zeros();
        let [beta_1, beta_2] = self.bulk_moduli(x, air); // (P1)
        for (i, (j, l)) in h.joints.iter().zip(&self.physics.joints).enumerate() {
            let (b1, b2) = (beta_1[i], beta_2[i]);
            let dxa = kin.ja[i] * x.dq[i];
            let leak = j.leakage * (x.p1[i] - x.p2[i]);
            let d = tau2[i] / (j.area_1 + j.area_2) / beta_l;
            let (r1, r2) = (l.relief.flow(x.p1[i]), l.relief.flow(x.p2[i])); // (P3)
            dp1[i] = b1 * ((q1[i] - j.area_1 * dxa - leak - r1) / kin.v1[i] + d); // (P2)
            dp2[i] = b2 * ((-q2[i] + j.area_2 * dxa + leak - r2) / kin.v2[i] - d);
            // (P2)
        }
        (dp1, dp2)
    }

    /// Ja and the chamber volumes V1, V2 at `q` by the arithmetic of
    /// [`hydro_core::Hydraulics::kinematics`] (the same values bit for bit),
    /// without the slope ∂Ja/∂q that the plant does not use (a division per
    /// cylinder): `ja_slope` is left zero.
    #[inline]
    fn kinematics_without_slope(&self, q: &SVector<f64, N>) -> Kinematics<f64, N> {
        self.kinematics_at_stage(q, &mut Air::Direct)
    }

    /// [`kinematics_without_slope`](Self::kinematics_without_slope) with
    /// the cylinders' sin φ, cos φ (φ = q + θ0, (6)) as `air` says: by
    /// `sin_cos` ([`Air::Direct`]; at [`Air::Anchor`] also kept as the
    /// anchor), or by [`sin_cos_near`] the anchor ([`Air::Near`]).
    #[inline(always)]
    fn kinematics_at_stage(&self, q: &SVector<f64, N>, air: &mut Air<'_, N>) -> Kinematics<f64, N> {
        let mut k = Kinematics {
            ja: SVector::zeros(),
            ja_slope: SVector::zeros(),
            v1: SVector::zeros(),
            v2: SVector::zeros(),
        };
        for (i, j) in self.hydraulics.joints.iter().enumerate() {
            let (xa, ja) = match j.actuator {
                Actuator::Cylinder(cy) => {
                    let phi = q[i] + cy.theta0_rad;
                    let (sin, cos) = match air {
                        Air::Direct => sin_cos(phi),
                        Air::Anchor(a) => {
                            let sc = sin_cos(phi);
                            (a.phi[i], a.sin[i], a.cos[i]) = (phi, sc.0, sc.1);
                            sc
                        }
                        Air::Near(a, _) => sin_cos_near(a.phi[i], a.sin[i], a.cos[i], phi),
                    };
                    let d12 = cy.d1_m * cy.d2_m;
                    let l = (cy.d1_m * cy.d1_m + cy.d2_m * cy.d2_m - 2.0 * d12 * cos).sqrt();
                    (l - cy.d0_m, d12 * sin / l) // (6), (7)
                }
                Actuator::Rotary => (q[i], 1.0),
            };
            k.ja[i] = ja;
            k.v1[i] = j.dead_volume_1_m3 + j.area_1 * xa; // (8)
            k.v2[i] = j.dead_volume_2_m3 - j.area_2 * xa; // (8)
        }
        k
    }

    /// β(P1), β(P2) of (P1) in every chamber, the free air as `air` says.
    #[inline(always)]
    fn bulk_moduli(&self, x: &ArmState<N>, air: Air<'_, N>) -> [[f64; N]; 2] {
        let beta_l = self.hydraulics.supply.bulk_modulus_pa;
        let fluid = &self.physics.fluid;
        let p = [&x.p1, &x.p2];
        let mut beta = [[0.0; N]; 2];
        match air {
            Air::Direct => {
                for c in 0..2 {
                    for i in 0..N {
                        beta[c][i] = fluid.bulk_modulus(beta_l, p[c][i]);
                    }
                }
            }
            Air::Anchor(a) => {
                for c in 0..2 {
                    for i in 0..N {
                        let pg = fluid.air_pressure(p[c][i]);
                        let xf = fluid.air_fraction(pg);
                        (a.pg[c][i], a.inv_pg[c][i], a.x[c][i]) = (pg, 1.0 / pg, xf);
                        beta[c][i] = fluid.mixture_modulus_one_division(beta_l, pg, xf);
                    }
                }
            }
            Air::Near(a, series) => {
                for c in 0..2 {
                    for i in 0..N {
                        let pg = fluid.air_pressure(p[c][i]);
                        let xf = series
                            .fraction_near(a.x[c][i], a.pg[c][i], a.inv_pg[c][i], pg)
                            .unwrap_or_else(|| fluid.air_fraction(pg));
                        beta[c][i] = fluid.mixture_modulus_one_division(beta_l, pg, xf);
                    }
                }
            }
        }
        beta
    }

    /// The true lumped uncertainty Δd of (28) against a nominal model:
    /// Δd = −( ΔM(x1d) ẍ1d + ΔC(x1d, ẋ1d) ẋ1d + ΔG(x1d) + ΔTf(ẋ1d) + τ1(t) ),
    /// Δ = true − nominal: what the network's Δ̂d should approximate.
    pub fn lumped_uncertainty<B: ArmDynamics<f64, N>>(
        &self,
        nominal: &B,
        r: &Reference<f64, N>,
        t: f64,
    ) -> SVector<f64, N> {
        let truth = self.arm.inverse_dynamics(&r.q, &r.dq, &r.ddq);
        let nom = nominal.inverse_dynamics(&r.q, &r.dq, &r.ddq);
        -(truth - nom + self.disturbance.tau1.value(t)) // (28)
    }
}

/// The free air x of (P1) in every chamber at an RK4 step's first stage,
/// with the air partial pressures p_g it was evaluated at (index 0: P1,
/// 1: P2), the anchor of the later stages' [`AirSeries`]; and the
/// cylinders' angles φ = q + θ0 of (6) there with their sines and cosines,
/// the anchor of the later stages' [`sin_cos_near`] (unused for a rotary
/// actuator).
#[derive(Debug, Clone, Copy)]
struct AirAnchor<const N: usize> {
    pg: [[f64; N]; 2],
    inv_pg: [[f64; N]; 2],
    x: [[f64; N]; 2],
    phi: [f64; N],
    sin: [f64; N],
    cos: [f64; N],
    /// The arm's trigonometry there ([`ArmDynamics::forward_dynamics_near`]).
    arm: TrigAnchor<f64, N>,
}

/// How the plant's derivative evaluates the free air of (P1) (the
/// physical model only) and the sines and cosines of the cylinders' angles
/// φ of (6) and of the arm's.
enum Air<'a, const N: usize> {
    /// [`crate::physics::Fluid::bulk_modulus`]: one `powf` per chamber;
    /// one `sin_cos` per angle.
    Direct,
    /// One `powf` per chamber and one `sin_cos` per angle, kept as the
    /// anchor of the later stages (and (P1) with one division).
    Anchor(&'a mut AirAnchor<N>),
    /// The series about the anchor, `powf` only where a pressure moved by
    /// more than [`crate::physics::AIR_SERIES_RADIUS`] of it (and (P1) with
    /// one division); [`sin_cos_near`] the anchor's angles.
    Near(&'a AirAnchor<N>, &'a AirSeries),
}

impl<A: ArmDynamics<f64, N>, const N: usize> HydraulicArm<A, N> {
    /// ẋ of (1) and (8) or (P2) with the disturbances' values τ1, τ2 at the
    /// state's time given.
    fn derivative_with(
        &self,
        tau1: &SVector<f64, N>,
        tau2: &SVector<f64, N>,
        x: &ArmState<N>,
        u: &SVector<f64, N>,
        mut air: Air<'_, N>,
    ) -> ArmState<N> {
        // Ja and the chamber volumes from one evaluation of the actuators.
        let kin = self.kinematics_at_stage(&x.q, &mut air);
        let ddq = self.acceleration_with(&kin, tau1, x, &mut air);
        let (dp1, dp2) = self.pressure_rates_with(&kin, tau2, x, u, air); // (8) or (P2)
        ArmState {
            q: x.dq,
            dq: ddq,
            p1: dp1,
            p2: dp2,
        }
    }
}

impl<A: ArmDynamics<f64, N>, const N: usize> Plant for HydraulicArm<A, N> {
    type State = ArmState<N>;
    type Input = SVector<f64, N>;
    type Output = Measurement<f64, N>;

    fn derivative(&self, t: f64, x: &ArmState<N>, u: &SVector<f64, N>) -> ArmState<N> {
        let d = &self.disturbance;
        self.derivative_with(&d.tau1.value(t), &d.tau2.value(t), x, u, Air::Direct)
    }

    /// [`rk4_steps`](Self::rk4_steps) with one step: τ1 and τ2 at t,
    /// t + h/2 and t + h from one sin_cos per joint for t and one for h/2
    /// (the first step of a [`SinusoidWalk`](crate::reference::SinusoidWalk),
    /// as [`Sinusoid::at_rk4_times`]). The sines and cosines of
    /// the cylinders' angles φ = q + θ0 of (6) and of the arm's
    /// ([`ArmDynamics::forward_dynamics_near`]): one `sin_cos` per angle at
    /// the first stage, at the other three the angle addition about it,
    /// sin(φa + δ) = sin φa cos δ + cos φa sin δ (and cos alike), with the
    /// Taylor polynomials of δ ([`sin_cos_near`]: within 4 ε_mach absolute).
    /// Under the physical model the free air of (P1) takes one `powf` per
    /// chamber at the first stage and the [`AirSeries`] about it at the
    /// other three (`powf` again only where a pressure moved by more than
    /// 2⁻⁷ within the step); (P1) is then evaluated with one division. With
    /// hydro-core's `f64-libm` ([`hydro_core::real::F64_LIBM`]) every stage
    /// evaluates its angles by `sin_cos` and
    /// [`crate::physics::Fluid::bulk_modulus`] as [`Plant::derivative`]
    /// does (the library's results bit for bit).
    fn rk4_step(&self, t: f64, x: &ArmState<N>, u: &SVector<f64, N>, h: f64) -> ArmState<N> {
        self.rk4_steps(t, x, u, h, 1)
    }

    /// [`rk4_step`](Self::rk4_step) `n` times with what the steps can
    /// share: the disturbances by one
    /// [`SinusoidWalk`](crate::reference::SinusoidWalk) each (one sin_cos
    /// per frequency for all `n` steps, within the walk's stated bound of
    /// the direct values), and one anchor for the free air's series and
    /// the angles' `sin_cos_near`, set by the first step's first stage:
    /// every later stage, the later steps' first ones included, is the
    /// series or the angle addition about it, within the same bounds as in
    /// `rk4_step` (they hold about the anchor's exact values at any
    /// distance within their radii; `powf` or `sin_cos` beyond). With
    /// `f64-libm` every stage is direct: `n` calls of `rk4_step` bit for bit.
    fn rk4_steps(
        &self,
        t: f64,
        x: &ArmState<N>,
        u: &SVector<f64, N>,
        h: f64,
        n: u32,
    ) -> ArmState<N> {
        let mut tau1 = self.disturbance.tau1.walk(t, h);
        let mut tau2 = self.disturbance.tau2.walk(t, h);
        let series = AirSeries::new(self.physics.fluid.polytropic_index);
        let mut anchor = AirAnchor::new();
        let mut x = *x;
        for j in 0..n {
            let (t1, t2) = (tau1.next_step(), tau2.next_step());
            x = self.rk4_step_with(&t1, &t2, &x, u, h, &mut anchor, &series, j == 0);
        }
        x
    }

    fn output(&self, _t: f64, x: &ArmState<N>) -> Measurement<f64, N> {
        Measurement {
            q: x.q,
            dq: x.dq,
            p1: x.p1,
            p2: x.p2,
        }
    }
}

impl<A: ArmDynamics<f64, N>, const N: usize> HydraulicArm<A, N> {
    /// One RK4 step of [`Plant::rk4_steps`] given the disturbances' values
    /// at its three stage times (t, t + h/2, t + h). With `fresh` its first
    /// stage sets `anchor` (one `sin_cos` per angle, one `powf` per
    /// chamber); otherwise every stage takes the series and `sin_cos_near`
    /// about the anchor an earlier step set (their bounds are about the
    /// anchor's exact values, whatever the distance within their radii;
    /// beyond a radius the direct function again).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)] // a step's inputs and the anchor it shares
    fn rk4_step_with(
        &self,
        tau1: &[SVector<f64, N>; 3],
        tau2: &[SVector<f64, N>; 3],
        x: &ArmState<N>,
        u: &SVector<f64, N>,
        h: f64,
        anchor: &mut AirAnchor<N>,
        series: &AirSeries,
        fresh: bool,
    ) -> ArmState<N> {
        let t = 0.0; // the stages' times enter through τ1, τ2 alone
        if hydro_core::real::F64_LIBM {
            return crate::integrate::rk4(t, x, h, |s, _, x| {
                let at = RK4_STAGE_TIMES[s & 3];
                self.derivative_with(&tau1[at], &tau2[at], x, u, Air::Direct)
            });
        }
        crate::integrate::rk4(t, x, h, |s, _, x| {
            let at = RK4_STAGE_TIMES[s & 3];
            let air = if s == 0 && fresh {
                Air::Anchor(anchor)
            } else {
                Air::Near(anchor, series)
            };
            self.derivative_with(&tau1[at], &tau2[at], x, u, air)
        })
    }
}

impl<const N: usize> AirAnchor<N> {
    /// Unset (the first stage of a fresh step sets every field).
    fn new() -> Self {
        Self {
            pg: [[0.0; N]; 2],
            inv_pg: [[0.0; N]; 2],
            x: [[0.0; N]; 2],
            phi: [0.0; N],
            sin: [0.0; N],
            cos: [0.0; N],
            arm: TrigAnchor::default(),
        }
    }
}

impl<A: ArmDynamics<f64, N>, const N: usize> JointPlant<N> for HydraulicArm<A, N> {
    const KIND: crate::plant::PlantKind = crate::plant::PlantKind::HydraulicArm;

    fn q(x: &ArmState<N>) -> SVector<f64, N> {
        x.q
    }

    fn dq(x: &ArmState<N>) -> SVector<f64, N> {
        x.dq
    }

    fn pressures(x: &ArmState<N>) -> (SVector<f64, N>, SVector<f64, N>) {
        (x.p1, x.p2)
    }

    /// The valve command does not enter q̈ (it acts on the pressure rates).
    fn acceleration(&self, t: f64, x: &ArmState<N>, _u: &SVector<f64, N>) -> SVector<f64, N> {
        HydraulicArm::acceleration(self, t, x)
    }

    fn mass_matrix(&self, q: &SVector<f64, N>) -> SMatrix<f64, N, N> {
        self.arm.mass_matrix(q)
    }

    fn add_acceleration(dx: &mut ArmState<N>, ddq: &SVector<f64, N>) {
        dx.dq += ddq;
    }

    fn limits(&self, x: &ArmState<N>) -> LimitState<N> {
        self.physics.limits(&self.hydraulics, &x.q, &x.p1, &x.p2)
    }

    fn lumped_uncertainty<B: ArmDynamics<f64, N>>(
        &self,
        nominal: &B,
        r: &Reference<f64, N>,
        t: f64,
    ) -> SVector<f64, N> {
        HydraulicArm::lumped_uncertainty(self, nominal, r, t)
    }

    fn to_flat(x: &ArmState<N>) -> Vec<f64> {
        x.to_flat()
    }

    /// 1e-12 rad, 1e-12 rad/s, 1e-3 Pa.
    fn abs_tolerance() -> ArmState<N> {
        ArmState {
            q: SVector::repeat(1e-12),
            dq: SVector::repeat(1e-12),
            p1: SVector::repeat(1e-3),
            p2: SVector::repeat(1e-3),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;
    use hydro_core::na::Vector2;

    /// The plant's kinematics are hydro-core's, bit for bit (Ja, V1, V2),
    /// over the paper's joint range and beyond.
    #[test]
    fn kinematics_without_slope_equal_hydro_core_s() {
        let plant = Scenario::paper()
            .build::<2>()
            .expect("shipped scenario")
            .plant;
        for k in 0..2000 {
            let q = Vector2::new(0.01 + f64::from(k) * 1e-3, -1.0 + f64::from(k) * 1.1e-3);
            let (a, b) = (
                plant.kinematics_without_slope(&q),
                plant.hydraulics.kinematics(&q),
            );
            assert_eq!((a.ja, a.v1, a.v2), (b.ja, b.v1, b.v2), "q = {q:?}");
        }
    }

    /// The RK4 step's free air (one `powf` per chamber at the first stage,
    /// the series about it at the others, (P1) with one division) against
    /// every stage evaluating [`crate::physics::Fluid::bulk_modulus`], and
    /// its cylinder angles (`sin_cos` at the first stage, [`sin_cos_near`]
    /// it at the others) against `sin_cos` at every stage, with
    /// the same disturbance values: within 2e-15 of the step's scale
    /// (|x| + 6 h |k1|) per component (measured 2.2e-16), over states near
    /// the paper's and
    /// pushed ones whose pressures move by more than 2⁻⁷ within the step
    /// (the `powf` fallback); bit for bit with `f64-libm`; NaN stays NaN.
    #[test]
    fn rk4_step_free_air_matches_the_direct_modulus() {
        let setup = Scenario::paper().build::<2>().expect("shipped scenario");
        let plant = setup.plant;
        let (t, h) = (1.3, 1e-4);
        let direct = |x: &ArmState<2>, u: &Vector2<f64>, h: f64| {
            let tau1 = plant.disturbance.tau1.at_rk4_times(t, h);
            let tau2 = plant.disturbance.tau2.at_rk4_times(t, h);
            crate::integrate::rk4(t, x, h, |s, _, x| {
                let at = RK4_STAGE_TIMES[s & 3];
                plant.derivative_with(&tau1[at], &tau2[at], x, u, Air::Direct)
            })
        };
        let mut worst = 0.0_f64;
        for k in 0..400 {
            let f = f64::from(k);
            let mut x = setup.x0;
            x.q += Vector2::new(0.1 * (0.37 * f).sin(), 0.1 * (0.71 * f).cos());
            x.dq = Vector2::new(0.5 * (1.3 * f).sin(), 0.5 * (0.9 * f).cos());
            x.p1 += Vector2::new(1e6 * (0.53 * f).cos(), 1e6 * (0.29 * f).sin());
            // Every fourth state a drained chamber 2 on joint 1 under full
            // command: its pressure moves by far more than 2⁻⁷ in a step.
            if k % 4 == 0 {
                x.p2[0] = 2e4 * (1.0 + (0.11 * f).sin());
            }
            let u = Vector2::new(10.0 * (0.77 * f).sin(), 10.0 * (0.41 * f).cos());
            let (got, want) = (plant.rk4_step(t, &x, &u, h), direct(&x, &u, h));
            if hydro_core::real::F64_LIBM {
                assert_eq!(got, want, "state {k}");
                continue;
            }
            let k1 = plant.derivative_with(
                &plant.disturbance.tau1.value(t),
                &plant.disturbance.tau2.value(t),
                &x,
                &u,
                Air::Direct,
            );
            let (g, w, x0, d) = (got.to_flat(), want.to_flat(), x.to_flat(), k1.to_flat());
            for i in 0..8 {
                let scale = x0[i].abs() + 6.0 * h * d[i].abs();
                worst = worst.max((g[i] - w[i]).abs() / scale);
            }
        }
        println!("free air in the RK4 step: worst {worst:e} of the step's scale");
        assert!(worst <= 2e-15, "{worst:e}");
        let mut x = setup.x0;
        x.p1[1] = f64::NAN;
        let y = plant.rk4_step(t, &x, &Vector2::new(1.0, 1.0), h);
        assert!(!y.is_finite());
    }

    /// A sample's sub-steps by [`Plant::rk4_steps`] (the disturbances by
    /// one walk, one anchor of the free air and the angles for all steps)
    /// against `n` calls of [`Plant::rk4_step`], open loop with
    /// the command held: one step bit for bit; ten and a thousand within
    /// 1e-12 of |x| + 1 rad (rad/s, MPa) per component (the walk's values
    /// differ from the per-step ones by a few ε of the disturbances'
    /// amplitudes, and the series and angle additions differ by a few ε
    /// from the direct values; measured 1.0e-14 after a thousand steps, where the
    /// held command has amplified them); bit for bit with `f64-libm`.
    #[test]
    fn rk4_steps_match_single_steps() {
        let setup = Scenario::paper().build::<2>().expect("shipped scenario");
        let plant = setup.plant;
        let (t, h) = (3.7, 1e-4);
        let u = Vector2::new(0.8, -0.5);
        let one = |x: &ArmState<2>, n: u32| {
            (0..n).fold(*x, |x, j| plant.rk4_step(t + f64::from(j) * h, &x, &u, h))
        };
        assert_eq!(plant.rk4_steps(t, &setup.x0, &u, h, 1), one(&setup.x0, 1));
        let mut worst = 0.0_f64;
        for n in [10, 1000] {
            let (got, want) = (plant.rk4_steps(t, &setup.x0, &u, h, n), one(&setup.x0, n));
            if hydro_core::real::F64_LIBM {
                assert_eq!(got, want);
                continue;
            }
            // Units: 1 rad and 1 rad/s for q, q̇ (indices 0..4), 1 MPa for the pressures.
            for (i, (g, w)) in got.to_flat().iter().zip(want.to_flat()).enumerate() {
                let unit = if i < 4 { 1.0 } else { 1e6 };
                worst = worst.max((g - w).abs() / (w.abs() + unit));
            }
        }
        println!("rk4_steps against single steps: worst {worst:e} of |x| + unit");
        assert!(worst <= 1e-12, "{worst:e}");
    }
}
