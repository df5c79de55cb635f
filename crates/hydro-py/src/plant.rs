//! `hydro.Plant`: the simulator's true plant (rigid arm + actuators +
//! valves + pressure dynamics + disturbances) for users who own the loop or
//! want to check the model against their own tools.
//!
//! The state is flat, x = [q, q̇, P1, P2] (4n numbers, the layout of
//! `ArmState::to_flat`); the rigid-body terms are those of the plant's arm
//! (true parameters), evaluated by hydro-core's `ArmDynamics`.

use hydro_sim::hydraulic_arm::ArmState;
use hydro_sim::hydro_core::ArmDynamics;
use hydro_sim::plant::Plant;
use hydro_sim::scenario::Setup;
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;

use crate::convert::{array1, array2, finite, to_vec, to_vector};
use crate::error::{Error, Result};

/// A validated scenario's plant and trajectory for N joints.
pub(crate) struct PlantOf<const N: usize> {
    setup: Setup<N>,
}

type Arr1<'py> = Bound<'py, PyArray1<f64>>;

impl<const N: usize> PlantOf<N> {
    fn state(x: &Bound<'_, PyAny>) -> Result<ArmState<N>> {
        let v = to_vec(x, "x", 4 * N)?;
        ArmState::from_flat(&v).ok_or(Error::Shape {
            arg: "x",
            want: vec![4 * N],
            got: vec![v.len()],
        })
    }

    fn initial_state<'py>(&self, py: Python<'py>) -> Arr1<'py> {
        array1(py, &self.setup.x0.to_flat())
    }

    fn derivative<'py>(
        &self,
        py: Python<'py>,
        t: f64,
        x: &Bound<'py, PyAny>,
        u: &Bound<'py, PyAny>,
    ) -> Result<Arr1<'py>> {
        let x = Self::state(x)?;
        let u = to_vector::<N>(u, "u")?;
        Ok(array1(
            py,
            &self.setup.plant.derivative(t, &x, &u).to_flat(),
        ))
    }

    fn step<'py>(
        &self,
        py: Python<'py>,
        t: f64,
        x: &Bound<'py, PyAny>,
        u: &Bound<'py, PyAny>,
        dt: f64,
        substeps: u32,
    ) -> Result<Arr1<'py>> {
        let x = Self::state(x)?;
        let u = to_vector::<N>(u, "u")?;
        let h = dt / f64::from(substeps);
        Ok(array1(
            py,
            &self.setup.plant.rk4_steps(t, &x, &u, h, substeps).to_flat(),
        ))
    }

    fn mass_matrix<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> Result<Bound<'py, PyArray2<f64>>> {
        let q = to_vector::<N>(q, "q")?;
        Ok(array2(py, &self.setup.plant.arm.mass_matrix(&q)))
    }

    fn coriolis<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        dq: &Bound<'py, PyAny>,
    ) -> Result<Bound<'py, PyArray2<f64>>> {
        let q = to_vector::<N>(q, "q")?;
        let dq = to_vector::<N>(dq, "dq")?;
        Ok(array2(py, &self.setup.plant.arm.coriolis(&q, &dq)))
    }

    fn gravity<'py>(&self, py: Python<'py>, q: &Bound<'py, PyAny>) -> Result<Arr1<'py>> {
        let q = to_vector::<N>(q, "q")?;
        Ok(array1(py, self.setup.plant.arm.gravity(&q).as_slice()))
    }

    fn friction<'py>(&self, py: Python<'py>, dq: &Bound<'py, PyAny>) -> Result<Arr1<'py>> {
        let dq = to_vector::<N>(dq, "dq")?;
        Ok(array1(py, self.setup.plant.arm.friction(&dq).as_slice()))
    }

    fn reference<'py>(
        &self,
        py: Python<'py>,
        t: f64,
    ) -> (Arr1<'py>, Arr1<'py>, Arr1<'py>, Arr1<'py>) {
        let r = self.setup.trajectory.reference(t);
        (
            array1(py, r.q.as_slice()),
            array1(py, r.dq.as_slice()),
            array1(py, r.ddq.as_slice()),
            array1(py, r.dddq.as_slice()),
        )
    }
}

crate::any_dof!(
    /// A [`PlantOf`] of any supported joint count.
    AnyPlant(PlantOf)
);

/// The simulator's true plant: the rigid arm with the true parameters,
/// cylinder or rotary actuators, servo valves, pressure dynamics (8)–(10)
/// and the disturbances τ1, τ2 of the scenario.
///
/// The state is a flat float64 array ``x = [q, dq, P1, P2]`` of shape
/// (4n,) (rad, rad/s, Pa, Pa); the input is the valve command u (V), held
/// over a step (zero-order hold).
///
/// Args:
///     scenario (Scenario | str | os.PathLike): the experiment, or the path
///         of a scenario TOML file (validated here).
///
/// Raises:
///     ConfigError: the scenario or file is invalid.
///     FileNotFoundError: the file does not exist (another ``OSError`` if
///         it cannot be opened).
///     TypeError: ``scenario`` is neither a Scenario nor a path.
#[pyclass(name = "Plant", module = "hydro._hydro", frozen)]
pub struct PyPlant {
    inner: AnyPlant,
    /// The scenario it was built from (for pickling).
    scenario: hydro_sim::scenario::Scenario,
}

#[pymethods]
impl PyPlant {
    #[new]
    fn new(py: Python<'_>, scenario: &Bound<'_, PyAny>) -> Result<Self> {
        let s = crate::scenario::scenario_arg(py, scenario, "scenario")?;
        let inner = py
            .detach(|| crate::by_dof!(s, AnyPlant, N => PlantOf::<N> { setup: s.build::<N>()? }))?;
        Ok(Self { inner, scenario: s })
    }

    /// Pickle support (and ``copy.deepcopy``): the plant holds no state of
    /// its own, so it is rebuilt from its scenario.
    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, (Py<crate::scenario::PyScenario>,))> {
        let scenario = Py::new(
            slf.py(),
            crate::scenario::PyScenario::new(slf.get().scenario.clone()),
        )?;
        Ok((slf.get_type().into_any(), (scenario,)))
    }

    /// The state at t = 0: ``initial.q_rad``, ``initial.dq_rad_s``, the
    /// chamber-1 pressures of the static balance, ``initial.p2_pa``.
    ///
    /// Returns:
    ///     numpy.ndarray: x0, float64 of shape (4n,).
    fn initial_state<'py>(&self, py: Python<'py>) -> Arr1<'py> {
        crate::dispatch!(AnyPlant: &self.inner, p => p.initial_state(py))
    }

    /// The state derivative ẋ = f(t, x, u).
    ///
    /// Args:
    ///     t (float): time (s).
    ///     x: state, shape (4n,).
    ///     u: valve command (V), shape (n,).
    ///
    /// Returns:
    ///     numpy.ndarray: ẋ, float64 of shape (4n,).
    ///
    /// Raises:
    ///     ValueError: an array has the wrong shape.
    ///     TypeError: an argument is not a numeric array-like.
    fn derivative<'py>(
        &self,
        py: Python<'py>,
        t: f64,
        x: &Bound<'py, PyAny>,
        u: &Bound<'py, PyAny>,
    ) -> Result<Arr1<'py>> {
        crate::dispatch!(AnyPlant: &self.inner, p => p.derivative(py, t, x, u))
    }

    /// From ``t`` to ``t + dt`` with ``u`` held by ``substeps`` classical
    /// RK4 steps of ``dt / substeps`` each: with ``dt = sim.ts_s`` and
    /// ``substeps = sim.substeps``, one sample period of :func:`simulate`,
    /// bit for bit (its sub-steps share the disturbances' sines and the
    /// plant's anchors, so ``substeps`` calls of one step each differ from
    /// it by rounding).
    ///
    /// Args:
    ///     t (float): time (s).
    ///     x: state, shape (4n,).
    ///     u: valve command (V), shape (n,).
    ///     dt (float): step (s).
    ///     substeps (int): RK4 steps within ``dt`` (≥ 1; default 1).
    ///
    /// Returns:
    ///     numpy.ndarray: the state at ``t + dt``, float64 of shape (4n,).
    ///
    /// Raises:
    ///     ValueError: an array has the wrong shape, ``t``/``dt`` is not
    ///         finite, or ``substeps`` is 0.
    ///     TypeError: an argument is not a numeric array-like.
    ///     OverflowError: ``substeps`` is negative or above 2³² − 1.
    #[pyo3(signature = (t, x, u, dt, substeps = 1))]
    fn step<'py>(
        &self,
        py: Python<'py>,
        t: f64,
        x: &Bound<'py, PyAny>,
        u: &Bound<'py, PyAny>,
        dt: f64,
        substeps: u32,
    ) -> Result<Arr1<'py>> {
        let (t, dt) = (finite(t, "t")?, finite(dt, "dt")?);
        if substeps == 0 {
            return Err(Error::Value("substeps: must be at least 1, got 0".into()));
        }
        crate::dispatch!(AnyPlant: &self.inner, p => p.step(py, t, x, u, dt, substeps))
    }

    /// The inertia matrix M(q) of the arm (true parameters), symmetric
    /// positive definite.
    ///
    /// Args:
    ///     q: joint angles (rad), shape (n,).
    ///
    /// Returns:
    ///     numpy.ndarray: M (kg·m²), float64 of shape (n, n).
    fn mass_matrix<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> Result<Bound<'py, PyArray2<f64>>> {
        crate::dispatch!(AnyPlant: &self.inner, p => p.mass_matrix(py, q))
    }

    /// The Coriolis/centrifugal matrix C(q, q̇) (Christoffel symbols, so
    /// that Ṁ − 2C is skew-symmetric); the torque is ``C @ dq``.
    ///
    /// Args:
    ///     q: joint angles (rad), shape (n,).
    ///     dq: joint rates (rad/s), shape (n,).
    ///
    /// Returns:
    ///     numpy.ndarray: C (kg·m²/s), float64 of shape (n, n).
    fn coriolis<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        dq: &Bound<'py, PyAny>,
    ) -> Result<Bound<'py, PyArray2<f64>>> {
        crate::dispatch!(AnyPlant: &self.inner, p => p.coriolis(py, q, dq))
    }

    /// The gravity torque G(q).
    ///
    /// Args:
    ///     q: joint angles (rad), shape (n,).
    ///
    /// Returns:
    ///     numpy.ndarray: G (N·m), float64 of shape (n,).
    fn gravity<'py>(&self, py: Python<'py>, q: &Bound<'py, PyAny>) -> Result<Arr1<'py>> {
        crate::dispatch!(AnyPlant: &self.inner, p => p.gravity(py, q))
    }

    /// The friction torque Tf(q̇) of (2).
    ///
    /// Args:
    ///     dq: joint rates (rad/s), shape (n,).
    ///
    /// Returns:
    ///     numpy.ndarray: Tf (N·m), float64 of shape (n,).
    fn friction<'py>(&self, py: Python<'py>, dq: &Bound<'py, PyAny>) -> Result<Arr1<'py>> {
        crate::dispatch!(AnyPlant: &self.inner, p => p.friction(py, dq))
    }

    /// The scenario's desired trajectory at ``t`` with its first three
    /// derivatives, the reference :func:`simulate` feeds the controller.
    ///
    /// Args:
    ///     t (float): time (s).
    ///
    /// Returns:
    ///     tuple[numpy.ndarray, numpy.ndarray, numpy.ndarray, numpy.ndarray]:
    ///     ``(qd, dqd, ddqd, dddqd)``, each float64 of shape (n,).
    fn reference<'py>(
        &self,
        py: Python<'py>,
        t: f64,
    ) -> (Arr1<'py>, Arr1<'py>, Arr1<'py>, Arr1<'py>) {
        crate::dispatch!(AnyPlant: &self.inner, p => p.reference(py, t))
    }

    /// The number of joints n.
    #[getter]
    fn n_joints(&self) -> usize {
        self.inner.n_joints()
    }

    fn __repr__(&self) -> String {
        format!("<hydro.Plant: {} joints>", self.inner.n_joints())
    }
}
