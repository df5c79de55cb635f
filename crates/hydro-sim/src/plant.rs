//! The plant interface: a const system whose state lives outside it [A4.1].
//!
//! The output has no direct feedthrough (y = h(x)), which breaks the
//! algebraic loop between the plant and a sampled controller [A4.4].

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

/// ẍ = u: the double integrator, the second implementation of [`Plant`]
/// (tests and examples). State (position, velocity).
#[derive(Debug, Clone, Copy, Default)]
pub struct DoubleIntegrator;

/// State of the [`DoubleIntegrator`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PosVel {
    /// Position.
    pub x: f64,
    /// Velocity.
    pub v: f64,
}

impl OdeState for PosVel {
    fn add_scaled(&self, h: f64, dx: &Self) -> Self {
        Self {
            x: self.x + h * dx.x,
            v: self.v + h * dx.v,
        }
    }
    fn is_finite(&self) -> bool {
        self.x.is_finite() && self.v.is_finite()
    }
    fn scaled_error(&self, x_new: &Self, err: &Self, atol: &Self, rtol: f64) -> f64 {
        let a = self.x.scaled_error(&x_new.x, &err.x, &atol.x, rtol);
        let b = self.v.scaled_error(&x_new.v, &err.v, &atol.v, rtol);
        ((a * a + b * b) / 2.0).sqrt()
    }
}

impl Plant for DoubleIntegrator {
    type State = PosVel;
    type Input = f64;
    type Output = PosVel;
    fn derivative(&self, _t: f64, x: &PosVel, u: &f64) -> PosVel {
        PosVel { x: x.v, v: *u }
    }
    fn output(&self, _t: f64, x: &PosVel) -> PosVel {
        *x
    }
}
