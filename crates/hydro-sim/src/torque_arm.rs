//! The rigid arm driven by ideal joint torques: the second [`JointPlant`].
//!
//! State x = [q, q̇] (2n numbers), input the joint torques τ (N·m):
//!
//! ```text
//! q̈ = M⁻¹(q) ( τ − C(q, q̇) q̇ − G(q) − Tf(q̇) − τ1(t) )   (1) with Ja F replaced by τ
//! ```
//!
//! with friction Tf (2) and the disturbance torque τ1(t) (72), by
//! [`ArmDynamics::forward_dynamics`]: the hydraulic arm of
//! [`crate::hydraulic_arm`] without its actuators. A non-positive-definite
//! M gives a NaN q̈, which the runner reports as a non-finite state.

use crate::plant::{JointPlant, OdeState, Plant};
use crate::reference::Sinusoid;
use hydro_core::na::{SMatrix, SVector};
use hydro_core::{ArmDynamics, Measurement, Reference};

/// The joint state [q, q̇].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointState<const N: usize> {
    /// Joint angles (rad).
    pub q: SVector<f64, N>,
    /// Joint rates (rad/s).
    pub dq: SVector<f64, N>,
}

impl<const N: usize> OdeState for JointState<N> {
    fn add_scaled(&self, h: f64, dx: &Self) -> Self {
        Self {
            q: self.q + dx.q * h,
            dq: self.dq + dx.dq * h,
        }
    }

    fn is_finite(&self) -> bool {
        self.q.iter().chain(self.dq.iter()).all(|x| x.is_finite())
    }

    fn scaled_error(&self, x_new: &Self, err: &Self, atol: &Self, rtol: f64) -> f64 {
        let parts = [
            (self.q, x_new.q, err.q, atol.q),
            (self.dq, x_new.dq, err.dq, atol.dq),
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
        (sum / (2 * N) as f64).sqrt()
    }
}

/// A rigid arm (any [`ArmDynamics`], the true parameters) on ideal joint
/// torques, with a disturbance torque τ1(t).
#[derive(Debug, Clone, Copy)]
pub struct TorqueArm<A, const N: usize> {
    /// Rigid-body dynamics and friction.
    pub arm: A,
    /// The disturbance torque τ1(t) (N·m), subtracted from τ as in (1).
    pub tau1: Sinusoid<N>,
}

impl<A: ArmDynamics<f64, N>, const N: usize> Plant for TorqueArm<A, N> {
    type State = JointState<N>;
    type Input = SVector<f64, N>;
    type Output = Measurement<f64, N>;

    fn derivative(&self, t: f64, x: &JointState<N>, u: &SVector<f64, N>) -> JointState<N> {
        JointState {
            q: x.dq,
            dq: self.acceleration_with(t, x, u),
        }
    }

    fn output(&self, _t: f64, x: &JointState<N>) -> Measurement<f64, N> {
        Measurement {
            q: x.q,
            dq: x.dq,
            p1: SVector::zeros(),
            p2: SVector::zeros(),
        }
    }
}

impl<A: ArmDynamics<f64, N>, const N: usize> TorqueArm<A, N> {
    fn acceleration_with(&self, t: f64, x: &JointState<N>, u: &SVector<f64, N>) -> SVector<f64, N> {
        let torque = u - self.tau1.value(t);
        self.arm
            .forward_dynamics(&x.q, &x.dq, &torque)
            .unwrap_or(SVector::repeat(f64::NAN))
    }
}

impl<A: ArmDynamics<f64, N>, const N: usize> JointPlant<N> for TorqueArm<A, N> {
    const KIND: crate::plant::PlantKind = crate::plant::PlantKind::TorqueArm;

    fn q(x: &JointState<N>) -> SVector<f64, N> {
        x.q
    }

    fn dq(x: &JointState<N>) -> SVector<f64, N> {
        x.dq
    }

    fn acceleration(&self, t: f64, x: &JointState<N>, u: &SVector<f64, N>) -> SVector<f64, N> {
        self.acceleration_with(t, x, u)
    }

    fn mass_matrix(&self, q: &SVector<f64, N>) -> SMatrix<f64, N, N> {
        self.arm.mass_matrix(q)
    }

    fn add_acceleration(dx: &mut JointState<N>, ddq: &SVector<f64, N>) {
        dx.dq += ddq;
    }

    /// Δd = −(ΔM q̈d + ΔC q̇d + ΔG + ΔTf + τ1(t)) on the reference (28).
    fn lumped_uncertainty<B: ArmDynamics<f64, N>>(
        &self,
        nominal: &B,
        r: &Reference<f64, N>,
        t: f64,
    ) -> SVector<f64, N> {
        let truth = self.arm.inverse_dynamics(&r.q, &r.dq, &r.ddq);
        let nom = nominal.inverse_dynamics(&r.q, &r.dq, &r.ddq);
        -(truth - nom + self.tau1.value(t))
    }

    fn to_flat(x: &JointState<N>) -> Vec<f64> {
        x.q.iter().chain(x.dq.iter()).copied().collect()
    }

    /// 1e-12 rad, 1e-12 rad/s.
    fn abs_tolerance() -> JointState<N> {
        JointState {
            q: SVector::repeat(1e-12),
            dq: SVector::repeat(1e-12),
        }
    }
}
