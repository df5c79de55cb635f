//! The one place where Rust errors become Python exceptions [A3.3].
//!
//! Every fallible binding returns `Result<_, Error>`; `From<Error> for PyErr`
//! is the single mapping (the orphan rule keeps it here, as in tokenizers):
//!
//! | Rust | Python |
//! |---|---|
//! | [`ScenarioError`] (load or validation) | `hydro.ConfigError` (a `ValueError`) with `.field`, `.reason`, `.file` |
//! | a scenario path that cannot be opened | the OS's `OSError` subclass (`FileNotFoundError`, …) with `errno`, `strerror`, `filename` |
//! | [`SimFailure`] (a run stopped early) | `hydro.SimulationError` (a `RuntimeError`) with `.t`, `.step`, `.partial` |
//! | unknown controller name, bad argument value | `ValueError` |
//! | array of the wrong shape | `ValueError("q: expected shape (2,), got (3,)")` |
//! | array that is not numeric | `TypeError` |
//! | an argument of the wrong type | `TypeError` |
//! | a path of a scenario view that no longer exists | `AttributeError` / `IndexError` |
//! | an unknown signal name | `KeyError` |

use hydro_sim::hydro_core::Variant;
use hydro_sim::run::SimFailure;
use hydro_sim::scenario::{Scenario, ScenarioError};
use hydro_sim::study::StudyError;
use pyo3::exceptions::{
    PyAttributeError, PyIndexError, PyKeyError, PyOSError, PyRuntimeError, PyTypeError,
    PyValueError,
};
use pyo3::prelude::*;
use pyo3::IntoPyObjectExt;

use crate::sim::SimulationResult;

pyo3::create_exception!(
    hydro,
    ConfigError,
    PyValueError,
    "A scenario that failed to load or validate.\n\n\
     Attributes:\n    field (str): the offending field as a TOML path, e.g. \
     ``\"gains.k1\"`` or ``\"hydraulics.joints[0].area_1\"``.\n    \
     reason (str): the rule that was broken.\n    \
     file (str | None): the file, when the scenario came from one."
);

pyo3::create_exception!(
    hydro,
    SimulationError,
    PyRuntimeError,
    "A simulation that stopped early (the plant state became non-finite, or the \
     adaptive integrator's step collapsed).\n\n\
     Attributes:\n    t (float): the time of the failure (s).\n    \
     step (int): the sample index k of the failure.\n    \
     partial (SimulationResult): what was recorded until then."
);

/// Everything a binding can fail with.
#[derive(Debug)]
pub(crate) enum Error {
    /// The scenario does not load or validate.
    Scenario(ScenarioError),
    /// A run stopped early; `controller` ran on scenario `scenario`.
    Simulation {
        failure: Box<SimFailure>,
        scenario: Box<Scenario>,
        controller: String,
    },
    /// `controller=` names no law of `hydro_sim::laws::LAWS`.
    UnknownController(String),
    /// `controller=`/`kind=` of `hydro.Controller` or `hydro.Simulator`
    /// names none of the paper's three controllers.
    UnknownVariant(String),
    /// An array argument has the wrong shape.
    Shape {
        arg: &'static str,
        want: Vec<usize>,
        got: Vec<usize>,
    },
    /// An argument is not a numeric array-like.
    NotNumeric { arg: &'static str, got: String },
    /// A plain bad value (`ValueError`).
    Value(String),
    /// An argument of the wrong type (`TypeError`).
    Type(String),
    /// No such key (`KeyError`).
    Key(String),
    /// A broken internal invariant (`RuntimeError`); never expected.
    Internal(String),
    /// A view's path is gone from its scenario (`AttributeError`).
    Attribute(String),
    /// An index out of range (`IndexError`).
    Index(String),
    /// A file that cannot be opened (`OSError` with errno and filename).
    Os { error: std::io::Error, path: String },
    /// A Python error raised while converting (passed through).
    Python(PyErr),
}

impl From<ScenarioError> for Error {
    fn from(e: ScenarioError) -> Self {
        Error::Scenario(e)
    }
}

impl From<PyErr> for Error {
    fn from(e: PyErr) -> Self {
        Error::Python(e)
    }
}

impl Error {
    /// The OS error `error` of opening `path`.
    pub(crate) fn os(error: std::io::Error, path: &std::path::Path) -> Self {
        Error::Os {
            error,
            path: path.display().to_string(),
        }
    }

    /// The error of a study run (`run_scenario`).
    pub(crate) fn from_study(e: StudyError, scenario: &Scenario, controller: &str) -> Self {
        match e {
            StudyError::Scenario(e) => Error::Scenario(e),
            StudyError::Simulation(failure) => Error::Simulation {
                failure,
                scenario: Box::new(scenario.clone()),
                controller: controller.to_string(),
            },
        }
    }
}

/// A shape as Python prints it: `(2,)`, `(2, 3)`, `()`.
pub(crate) fn shape_str(shape: &[usize]) -> String {
    match shape {
        [one] => format!("({one},)"),
        _ => {
            let parts: Vec<String> = shape.iter().map(usize::to_string).collect();
            format!("({})", parts.join(", "))
        }
    }
}

fn with_attrs<const K: usize>(
    py: Python<'_>,
    err: PyErr,
    attrs: [(&str, PyResult<Py<PyAny>>); K],
) -> PyErr {
    let value = err.value(py);
    for (name, v) in attrs {
        // Exception instances have a __dict__, and the values are plain
        // objects: this cannot fail in practice, and if it did the exception
        // itself is still the right one, without that attribute.
        if let Ok(v) = v {
            let _ = value.setattr(name, v);
        }
    }
    err
}

fn to_py(py: Python<'_>, e: Error) -> PyErr {
    match e {
        Error::Scenario(e) => {
            let attrs = [
                ("field", e.field.clone().into_py_any(py)),
                ("reason", e.reason.clone().into_py_any(py)),
                ("file", e.file.clone().into_py_any(py)),
            ];
            with_attrs(py, ConfigError::new_err(e.to_string()), attrs)
        }
        Error::Simulation {
            failure,
            scenario,
            controller,
        } => {
            let (t, step) = failure.error.at();
            let msg = format!(
                "{} ({}, scenario {})",
                failure.error,
                controller,
                scenario.name()
            );
            let partial =
                SimulationResult::from_named(py, &scenario, &controller, failure.partial, f64::NAN)
                    .and_then(|r| r.into_py_any(py));
            let attrs = [
                ("t", t.into_py_any(py)),
                ("step", step.into_py_any(py)),
                ("partial", partial),
            ];
            with_attrs(py, SimulationError::new_err(msg), attrs)
        }
        Error::UnknownController(name) => PyValueError::new_err(hydro_sim::laws::unknown(&name)),
        Error::UnknownVariant(name) => PyValueError::new_err(match hydro_sim::laws::get(&name) {
            Some(law) => format!(
                "controller `{name}` drives the {}: this runs the paper's controllers only ({}); \
                 hydro.simulate and hydro.Simulator run every law",
                law.plant.name(),
                Variant::ALL.map(Variant::name).join(", ")
            ),
            None => format!(
                "unknown controller `{name}`: expected one of {}",
                Variant::ALL.map(Variant::name).join(", ")
            ),
        }),
        Error::Shape { arg, want, got } => PyValueError::new_err(format!(
            "{arg}: expected shape {}, got {}",
            shape_str(&want),
            shape_str(&got)
        )),
        Error::NotNumeric { arg, got } => PyTypeError::new_err(format!(
            "{arg}: expected a float64-convertible array, got {got}"
        )),
        Error::Value(msg) => PyValueError::new_err(msg),
        Error::Type(msg) => PyTypeError::new_err(msg),
        Error::Key(msg) => PyKeyError::new_err(msg),
        Error::Internal(msg) => PyRuntimeError::new_err(format!("internal error: {msg}")),
        Error::Attribute(msg) => PyAttributeError::new_err(msg),
        Error::Index(msg) => PyIndexError::new_err(msg),
        Error::Os { error, path } => os_error(py, &error, path),
        Error::Python(e) => e,
    }
}

/// `OSError(errno, strerror, filename)`, which Python turns into the
/// errno's subclass (`FileNotFoundError` for ENOENT, ...), as `open()` does.
fn os_error(py: Python<'_>, error: &std::io::Error, path: String) -> PyErr {
    let errno = error.raw_os_error().or_else(|| {
        // `IsADirectory` is built without an OS code (see `scenario::load`).
        let name = match error.kind() {
            std::io::ErrorKind::IsADirectory => "EISDIR",
            _ => return None,
        };
        py.import("errno").ok()?.getattr(name).ok()?.extract().ok()
    });
    let strerror = errno
        .and_then(|code| {
            py.import("os")
                .ok()?
                .call_method1("strerror", (code,))
                .ok()?
                .extract::<String>()
                .ok()
        })
        .unwrap_or_else(|| error.to_string());
    PyOSError::new_err((errno, strerror, path))
}

impl From<Error> for PyErr {
    fn from(e: Error) -> Self {
        Python::attach(|py| to_py(py, e))
    }
}

/// `Result` of the bindings.
pub(crate) type Result<T> = std::result::Result<T, Error>;
