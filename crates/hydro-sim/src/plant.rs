//! The plant interface: a const system whose state lives outside it [A4.1].
//!
//! The output has no direct feedthrough (y = h(x)), which breaks the
//! algebraic loop between the plant and a sampled controller [A4.4].
//!
//! [`Plant`] is what the integrators advance; [`JointPlant`] is what the
//! closed loop ([`crate::run`]) runs: a plant with n joints, driven by n
//! inputs, measured as a [`Measurement`], whose state holds q and q̇. Its
//! implementations are the hydraulic arm
//! ([`crate::hydraulic_arm::HydraulicArm`], input: valve voltages) and the
//! rigid arm on ideal joint torques ([`crate::torque_arm::TorqueArm`],
//! input: torques).

use crate::physics::LimitState;
use hydro_core::na::{SMatrix, SVector};
use hydro_core::{ArmDynamics, Measurement, Reference};

/// A state that an ODE integrator can advance.
pub trait OdeState: Copy {
    /// `self + h · dx`.
    fn add_scaled(&self, h: f64, dx: &Self) -> Self;
    /// `true` if every component is finite.
    fn is_finite(&self) -> bool;
    /// Root-mean-square of `err_i / (atol_i + rtol · max(|self_i|, |x_new_i|))`:
    /// the error measure of adaptive step-size control, with per-component
    /// absolute tolerances `atol` (states mix radians and pascals).
    fn scaled_error(&self, x_new: &Self, err: &Self, atol: &Self, rtol: f64) -> f64;
}

/// A continuous-time system ẋ = f(t, x, u), y = h(t, x).
pub trait Plant {
    /// The integrated state (a struct with named fields).
    type State: OdeState;
    /// The input held over a sample period.
    type Input: Copy;
    /// What a sensor sees.
    type Output: Copy;
    /// ẋ = f(t, x, u).
    fn derivative(&self, t: f64, x: &Self::State, u: &Self::Input) -> Self::State;
    /// One classical RK4 step from `t` to `t + h` with `u` held
    /// ([`crate::integrate::rk4`] of [`derivative`](Self::derivative)). A
    /// plant whose derivative depends on time through signals it can
    /// evaluate for the three stage times at once overrides it (the
    /// hydraulic arm's disturbances: one sin_cos per frequency and step
    /// instead of four); the step's arithmetic is otherwise the same.
    fn rk4_step(&self, t: f64, x: &Self::State, u: &Self::Input, h: f64) -> Self::State {
        crate::integrate::rk4(t, x, h, |_, t, x| self.derivative(t, x, u))
    }
    /// `n` consecutive RK4 steps of size `h` from `t` with `u` held (a
    /// sample period of `n` sub-steps under zero-order hold): step j is
    /// [`rk4_step`](Self::rk4_step) from t + j h. A plant whose time
    /// signals can be carried from step to step overrides it (the
    /// hydraulic arm: one sin_cos per disturbance frequency for all `n`
    /// steps, [`crate::reference::SinusoidWalk`]).
    fn rk4_steps(&self, t: f64, x: &Self::State, u: &Self::Input, h: f64, n: u32) -> Self::State {
        let mut x = *x;
        for j in 0..n {
            x = self.rk4_step(t + f64::from(j) * h, &x, u, h);
        }
        x
    }
    /// y = h(t, x).
    fn output(&self, t: f64, x: &Self::State) -> Self::Output;
}

/// A scalar state, for tests of the integrators.
impl OdeState for f64 {
    fn add_scaled(&self, h: f64, dx: &Self) -> Self {
        self + h * dx
    }
    fn is_finite(&self) -> bool {
        f64::is_finite(*self)
    }
    fn scaled_error(&self, x_new: &Self, err: &Self, atol: &Self, rtol: f64) -> f64 {
        (err / (atol + rtol * self.abs().max(x_new.abs()))).abs()
    }
}

/// Which plant a [`JointPlant`] is: what its input is, and so the unit of
/// the command `u` (and of anything else whose unit depends on the plant,
/// see [`crate::record::Unit::Input`]) and the size of its state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PlantKind {
    /// The hydraulic manipulator ([`crate::hydraulic_arm::HydraulicArm`]):
    /// input the valve voltages (V), state [q, q̇, P1, P2].
    HydraulicArm,
    /// The rigid arm on ideal joint torques
    /// ([`crate::torque_arm::TorqueArm`]): input the torques (N·m), state
    /// [q, q̇].
    TorqueArm,
}

impl PlantKind {
    /// Its name: `hydraulic-arm` or `torque-arm`.
    pub fn name(self) -> &'static str {
        match self {
            PlantKind::HydraulicArm => "hydraulic-arm",
            PlantKind::TorqueArm => "torque-arm",
        }
    }

    /// The unit of its input u: `V` (valve command) or `N·m` (joint torque).
    pub fn input_unit(self) -> &'static str {
        match self {
            PlantKind::HydraulicArm => "V",
            PlantKind::TorqueArm => "N·m",
        }
    }

    /// What its input is, in words (`valve command`, `joint torque`).
    pub fn input_name(self) -> &'static str {
        match self {
            PlantKind::HydraulicArm => "valve command",
            PlantKind::TorqueArm => "joint torque",
        }
    }

    /// The number of values of its flat state ([`JointPlant::to_flat`]) for
    /// `n` joints: 4n ([q, q̇, P1, P2]) or 2n ([q, q̇]).
    pub fn state_len(self, n: usize) -> usize {
        match self {
            PlantKind::HydraulicArm => 4 * n,
            PlantKind::TorqueArm => 2 * n,
        }
    }
}

/// A plant with n joints that the closed loop of [`crate::run`] can run:
/// input n numbers held over a sample (valve voltages, torques), output
/// a [`Measurement`] (chamber pressures zero for a plant without them).
///
/// Besides ẋ = f(t, x, u) and y = h(x), the loop reads the quantities the
/// metrics and the record need; the provided defaults are those of a plant
/// without chambers, physical limits or a model to compare against.
pub trait JointPlant<const N: usize>:
    Plant<Input = SVector<f64, N>, Output = Measurement<f64, N>>
{
    /// Which plant this is (the unit of its input, the size of its state).
    const KIND: PlantKind;

    /// The joint angles q of a state (rad).
    fn q(x: &Self::State) -> SVector<f64, N>;

    /// The joint rates q̇ of a state (rad/s).
    fn dq(x: &Self::State) -> SVector<f64, N>;

    /// The chamber pressures (P1, P2) of a state (Pa); zero by default.
    fn pressures(_x: &Self::State) -> (SVector<f64, N>, SVector<f64, N>) {
        (SVector::zeros(), SVector::zeros())
    }

    /// The true joint acceleration q̈ at (t, x) under the input `u`
    /// (rad/s²), as in ẋ. The loop passes the input held up to the sample,
    /// so a q̈ that depends on the input is its left limit q̈(t_k⁻).
    fn acceleration(&self, t: f64, x: &Self::State, u: &Self::Input) -> SVector<f64, N>;

    /// The mass matrix M(q) of the arm (kg·m²): an external joint torque
    /// τ adds M⁻¹ τ to q̈ (see [`crate::run::Hooks::torque`]).
    fn mass_matrix(&self, q: &SVector<f64, N>) -> SMatrix<f64, N, N>;

    /// Adds `ddq` to the q̈ part of a state derivative `dx`.
    fn add_acceleration(dx: &mut Self::State, ddq: &SVector<f64, N>);

    /// The physical limits the state is at; none by default.
    fn limits(&self, _x: &Self::State) -> LimitState<N> {
        LimitState::none()
    }

    /// The true lumped uncertainty Δd of (28) on the reference r(t)
    /// against the `nominal` model (N·m); zero by default.
    fn lumped_uncertainty<B: ArmDynamics<f64, N>>(
        &self,
        _nominal: &B,
        _r: &Reference<f64, N>,
        _t: f64,
    ) -> SVector<f64, N> {
        SVector::zeros()
    }

    /// The state as a flat vector (the order of the state's fields).
    fn to_flat(x: &Self::State) -> Vec<f64>;

    /// The absolute tolerances of the adaptive integrator, per component.
    fn abs_tolerance() -> Self::State;
}
