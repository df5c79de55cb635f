//! Python bindings of hydro: the extension module `hydro._hydro`, wrapped by
//! the Python package `hydro` (`python/hydro`).
//!
//! This crate only converts [A3.1]: NumPy arrays ↔ nalgebra vectors
//! (`convert.rs`), Python attributes ↔ the scenario's TOML schema
//! (`scenario.rs`), Rust errors ↔ Python exceptions (`error.rs`, the one place
//! where they are mapped). The controller, the plant, the runner and the
//! metrics are hydro-core's and hydro-sim's.
//!
//! | Python | Rust |
//! |---|---|
//! | `hydro.Scenario` | [`hydro_sim::scenario::Scenario`] behind a shared lock |
//! | `hydro.simulate`, `hydro.simulate_many`, `hydro.LAWS` | the laws of [`hydro_sim::laws::LAWS`] by name (the paper's three, computed torque on the torque arm), GIL released |
//! | `hydro.simulate(s, controller=fn)` | `Simulator` with a Python law (GIL held) |
//! | `hydro.SimulationResult` | [`hydro_sim::run::RunOutput`] as NumPy arrays + `metrics.json` entry |
//! | `hydro.Simulator` | [`hydro_sim::run::Simulator`] one sample per call, [`hydro_sim::run::Suspended`] between calls |
//! | `hydro.Controller` | `BacksteppingController` + its state, N ∈ {1, 2, 3, 6} |
//! | `hydro.Plant` | `HydraulicArm` + [`hydro_sim::integrate::Rk4`] |
//! | `hydro.check_gains` | [`hydro_sim::gains::check_scenario`] (report as a dict) |
//! | `hydro.ConfigError`, `hydro.SimulationError` | `ScenarioError`, `SimFailure` |
//!
//! The crate has no Rust tests of its own (`test = false`): its tests are
//! the Python suite in `tests/`, run by `./test.sh` after `pip install`.

/// Declares an enum over the supported joint counts, one boxed `$inner<N>`
/// per variant, with `n_joints()` [B11].
macro_rules! any_dof {
    ($(#[$m:meta])* $name:ident($inner:ident)) => {
        $(#[$m])*
        pub(crate) enum $name {
            /// One joint.
            N1(Box<$inner<1>>),
            /// Two joints (the paper's arm).
            N2(Box<$inner<2>>),
            /// Three joints.
            N3(Box<$inner<3>>),
            /// Six joints.
            N6(Box<$inner<6>>),
        }

        impl From<Box<$inner<1>>> for $name {
            fn from(x: Box<$inner<1>>) -> Self {
                Self::N1(x)
            }
        }
        impl From<Box<$inner<2>>> for $name {
            fn from(x: Box<$inner<2>>) -> Self {
                Self::N2(x)
            }
        }
        impl From<Box<$inner<3>>> for $name {
            fn from(x: Box<$inner<3>>) -> Self {
                Self::N3(x)
            }
        }
        impl From<Box<$inner<6>>> for $name {
            fn from(x: Box<$inner<6>>) -> Self {
                Self::N6(x)
            }
        }

        impl $name {
            /// The number of joints n.
            pub(crate) fn n_joints(&self) -> usize {
                match self {
                    Self::N1(_) => 1,
                    Self::N2(_) => 2,
                    Self::N3(_) => 3,
                    Self::N6(_) => 6,
                }
            }
        }
    };
}

/// Builds an [`any_dof!`] enum for a scenario's joint count: `$make` is
/// evaluated with the const `$N` set to it (through
/// [`hydro_sim::with_joints!`], the simulator's one joint-count dispatch).
/// Evaluates to `Result<$any>`; an unsupported count is
/// [`hydro_sim::scenario::ScenarioError::unsupported_joints`].
macro_rules! by_dof {
    ($s:expr, $any:ident, $N:ident => $make:expr) => {{
        let s: &hydro_sim::scenario::Scenario = &$s;
        hydro_sim::with_joints!(s.joints(), $N => $any::from(Box::new($make)))
            .map_err($crate::error::Error::Scenario)
    }};
}

/// Evaluates `$body` with `$x` bound to the boxed value of whichever joint
/// count an [`any_dof!`] enum holds.
macro_rules! dispatch {
    ($any:ident: $e:expr, $x:ident => $body:expr) => {
        match $e {
            $any::N1($x) => $body,
            $any::N2($x) => $body,
            $any::N3($x) => $body,
            $any::N6($x) => $body,
        }
    };
}

pub(crate) use {any_dof, by_dof, dispatch};

mod callback;
mod controller;
mod convert;
mod error;
mod gains;
mod plant;
mod scenario;
mod sim;
mod stepper;

use pyo3::prelude::*;
use pyo3::types::PyTuple;

/// The extension module `hydro._hydro` (re-exported by the `hydro` package).
#[pymodule]
fn _hydro(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add_class::<scenario::PyScenario>()?;
    m.add_class::<scenario::PyScenarioTable>()?;
    m.add_class::<scenario::PyScenarioTableList>()?;
    m.add_class::<controller::PyController>()?;
    m.add_class::<plant::PyPlant>()?;
    m.add_class::<sim::SimulationResult>()?;
    m.add_class::<stepper::PySimulator>()?;
    sim::add_signal_properties(&py.get_type::<sim::SimulationResult>())?;
    m.add_function(wrap_pyfunction!(sim::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(sim::simulate_many, m)?)?;
    m.add_function(wrap_pyfunction!(gains::check_gains, m)?)?;
    m.add("ConfigError", py.get_type::<error::ConfigError>())?;
    m.add("SimulationError", py.get_type::<error::SimulationError>())?;
    m.add("SIGNALS", PyTuple::new(py, hydro_sim::record::SIGNALS)?)?;
    // The paper's three (what `Controller` and `Simulator` run), and every
    // law `simulate` runs by name.
    m.add(
        "CONTROLLERS",
        PyTuple::new(py, hydro_sim::hydro_core::Variant::ALL.map(|v| v.name()))?,
    )?;
    m.add("LAWS", PyTuple::new(py, hydro_sim::laws::NAMES)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
