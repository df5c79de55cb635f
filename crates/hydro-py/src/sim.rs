//! `hydro.simulate`, `hydro.simulate_many` and `hydro.SimulationResult`:
//! bulk runs of the laws of `hydro_sim::laws::LAWS` (by name) with the GIL
//! released.
//!
//! The result owns the recording as NumPy arrays (time as the first axis,
//! the recording's row-major buffers handed over without a copy) and the
//! metrics as `hydro_sim::study::metrics_json` writes them, so
//! `result.metrics` is the controller's entry of the `metrics.json` that
//! `hydro run` writes.

use std::ops::ControlFlow;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use hydro_sim::hydro_core::{Actuator, ErrorTransform};
use hydro_sim::laws::{Entry, LawRun};
use hydro_sim::plant::PlantKind;
use hydro_sim::record::{Signal, Unit, Width, SIGNALS, TABLE};
use hydro_sim::run::{Method, RunOutput, SimError};
use hydro_sim::scenario::Scenario;
use hydro_sim::study::{controller_json, StudyError};
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::convert::{self, rows};
use crate::error::{Error, Result};
use crate::scenario::{scenario_arg, PyScenario};

/// The recorded signals of one run, with its metrics and its scenario.
///
/// Every recorded signal (:data:`SIGNALS`, hydro-sim's signal table
/// ``record::TABLE``, from which these attributes are made) is a read-only
/// float64 C-order array with time as the first axis: ``t`` of shape (K,),
/// the per-joint ones (``q``, ``u``, ``z1``, ...) of shape (K, n), sampled
/// every ``sim.record_every``-th control sample; each attribute's docstring
/// gives its meaning and :attr:`units` the unit of each column. ``[q, dq, p1, p2]`` at a
/// sample is the plant's whole state there, so a state trajectory can be
/// rebuilt (:attr:`states`).
///
/// ``time``, ``outputs``, ``inputs`` and ``states`` carry python-control's
/// names and its signal-first layout (n, K) for code written against its
/// ``TimeResponseData``; only those names are shared: the signals
/// themselves (``u`` included) stay time-first (K, n), and nothing is
/// squeezed for one joint.
///
/// A result pickles and copies (``pickle``, ``copy.deepcopy``,
/// ``concurrent.futures.ProcessPoolExecutor``, ``dask.distributed``): its
/// arrays travel as NumPy arrays, its scenario as the scenario's TOML.
///
/// Attributes:
///     t, q, dq, ..., z3: the recorded signals (:data:`SIGNALS`).
///     metrics: the run's entry of ``metrics.json``: ``{"joints": [...], "latch": ..., "at_limits": ..., "wall_s": ...}``;
///         each joint's entry has the physical limits: ``cavitation_s``, ``relief_s``,
///         ``end_stop_s``, ``outside_range_s`` (s) and ``max_penetration`` (m, or rad rotary).
///     at_limits: True if some joint reached a physical limit (time at the cavitation
///         floor, at relief, on an end stop or outside its range): such a run left the
///         physical envelope, whatever its tracking metrics say.
///     controller: the controller's name.
///     scenario: the scenario that ran (a copy: changing it changes nothing here).
///     scenario_name: the scenario's name.
///     n_joints: n.
///     wall_s: wall-clock time of the simulation (s); NaN for a partial run.
///     final_state: the plant state at the end, ``[q, dq, P1, P2]``, shape (4n,).
///     adaptive_steps: (accepted, rejected) steps of the adaptive integrator; (0, 0) for RK4.
#[pyclass(name = "SimulationResult", module = "hydro._hydro", frozen)]
pub struct SimulationResult {
    /// The recorded signals, in [`TABLE`] order: (K,) arrays for scalar
    /// signals, (K, n) for per-joint ones (read-only).
    signals: Vec<Py<PyAny>>,
    /// The controller's error transform (for the units).
    transform: ErrorTransform,
    /// The plant the controller drove (for the units and the state's size).
    plant: PlantKind,
    /// The run's entry of ``metrics.json`` (handed out as a deep copy).
    metrics: Py<PyAny>,
    /// The controller's name.
    #[pyo3(get)]
    controller: String,
    /// The scenario that ran.
    scenario: Scenario,
    /// The number of joints n.
    #[pyo3(get)]
    n_joints: usize,
    /// Wall-clock time of the simulation (s).
    #[pyo3(get)]
    wall_s: f64,
    /// The plant state at the end, shape (4n,).
    #[pyo3(get)]
    final_state: Py<PyArray1<f64>>,
    /// (accepted, rejected) adaptive steps.
    #[pyo3(get)]
    adaptive_steps: (usize, usize),
    /// Some joint reached a physical limit.
    #[pyo3(get)]
    at_limits: bool,
}

/// The plant and error transform of the controller named `name`: its
/// entry of `hydro_sim::laws::LAWS`, or a callable's (the hydraulic arm,
/// no transform).
///
/// # Errors
/// [`Error::UnknownController`] for a name that is neither.
fn law_of(name: &str) -> Result<(PlantKind, ErrorTransform)> {
    if name == crate::callback::NAME {
        return Ok((PlantKind::HydraulicArm, ErrorTransform::Identity));
    }
    convert::law(name).map(|l| (l.plant, l.transform))
}

/// The read-only array of signal `s` from its row-major buffer `v`.
fn frozen_signal(py: Python<'_>, s: &Signal, v: Vec<f64>, n: usize) -> PyResult<Py<PyAny>> {
    Ok(match s.width {
        Width::Scalar => frozen1(py, v)?.into_any(),
        Width::Joint => frozen2(py, v, n)?.into_any(),
    })
}

/// Adds one read-only property per row of [`TABLE`] to `SimulationResult`
/// (at module initialisation), with the row's meaning and unit as its
/// docstring: the class's signal attributes come from the table.
pub(crate) fn add_signal_properties(cls: &Bound<'_, pyo3::types::PyType>) -> PyResult<()> {
    let py = cls.py();
    let property = py.import("builtins")?.getattr("property")?;
    for (i, s) in TABLE.iter().enumerate() {
        let get = pyo3::types::PyCFunction::new_closure(
            py,
            None,
            None,
            move |args: &Bound<'_, pyo3::types::PyTuple>, _kwargs| -> PyResult<Py<PyAny>> {
                let me = args.get_item(0)?;
                let me = me.cast::<SimulationResult>()?;
                Ok(me.get().signals[i].clone_ref(args.py()))
            },
        )?;
        let units = match s.unit {
            Unit::Fixed(u) => u.to_string(),
            Unit::Input => {
                let on = |p: PlantKind| format!("{} on the {}", p.input_unit(), p.name());
                format!(
                    "{}; {}",
                    on(PlantKind::HydraulicArm),
                    on(PlantKind::TorqueArm)
                )
            }
            Unit::Transform { ppf, identity } => format!("{ppf}; {identity} for the baselines"),
            Unit::Force { linear, rotary } => format!("{linear}; {rotary} for a rotary actuator"),
        };
        let shape = match s.width {
            Width::Scalar => "(K,)",
            Width::Joint => "(K, n)",
        };
        let doc = format!("{} ({units}), shape {shape}.", capitalised(s.doc));
        cls.setattr(s.name, property.call1((get, py.None(), py.None(), doc))?)?;
    }
    Ok(())
}

/// `text` with its first letter upper-case.
fn capitalised(text: &str) -> String {
    let mut c = text.chars();
    c.next()
        .map(|f| f.to_uppercase().chain(c).collect())
        .unwrap_or_default()
}

/// A read-only (K,) array owning `v`.
fn frozen1(py: Python<'_>, v: Vec<f64>) -> PyResult<Py<PyArray1<f64>>> {
    let a = PyArray1::from_vec(py, v);
    convert::read_only(a.clone().into_any())?;
    Ok(a.unbind())
}

/// A read-only (K, n) array owning the row-major `v`.
fn frozen2(py: Python<'_>, v: Vec<f64>, n: usize) -> PyResult<Py<PyArray2<f64>>> {
    let a = rows(py, v, n)?;
    convert::read_only(a.clone().into_any())?;
    Ok(a.unbind())
}

impl SimulationResult {
    /// Converts a finished (or partial) run of the controller named `name`
    /// (a law of `hydro_sim::laws::LAWS`, or `python` for a callable),
    /// taking its buffers.
    pub(crate) fn from_named(
        py: Python<'_>,
        scenario: &Scenario,
        name: &str,
        output: RunOutput,
        wall_s: f64,
    ) -> PyResult<Self> {
        // The metrics exactly as `hydro run` writes them into metrics.json.
        let entry = &controller_json(&output, wall_s);
        // Straight to Python objects (no Python code runs, so a Ctrl-C that
        // arrives while a batch is converted cannot drop its results).
        let metrics = pythonize::pythonize(py, entry)
            .map_err(|e| PyErr::from(Error::Internal(format!("metrics: {e}"))))?
            .unbind();
        let at_limits = output
            .metrics
            .iter()
            .any(hydro_sim::metrics::JointMetrics::at_limits);
        let adaptive_steps = (output.adaptive.accepted, output.adaptive.rejected);
        let final_state = frozen1(py, output.final_state.clone())?;
        let n_joints = scenario.joints();
        let n = if output.recording.n == 0 {
            n_joints.max(1)
        } else {
            output.recording.n
        };
        let (plant, transform) = law_of(name)?;
        let signals = TABLE
            .iter()
            .zip(output.recording.into_columns())
            .map(|(s, v)| frozen_signal(py, s, v, n))
            .collect::<PyResult<_>>()?;
        Ok(Self {
            signals,
            transform,
            plant,
            metrics,
            controller: name.to_string(),
            scenario: scenario.clone(),
            n_joints,
            wall_s,
            final_state,
            adaptive_steps,
            at_limits,
        })
    }

    /// The array of signal `name` (one of [`SIGNALS`]).
    fn get<'py>(&self, py: Python<'py>, name: &str) -> Bound<'py, PyAny> {
        match TABLE.iter().position(|s| s.name == name) {
            Some(i) => self.signals[i].bind(py).clone(),
            None => unreachable!("no signal {name}"),
        }
    }

    fn from_run(py: Python<'_>, scenario: &Scenario, run: LawRun) -> PyResult<Self> {
        Self::from_named(py, scenario, run.law.name, run.output, run.wall_s)
    }
}

/// Reads `key` of a pickled result's state.
fn item<'py>(state: &Bound<'py, PyDict>, key: &str) -> PyResult<Bound<'py, PyAny>> {
    state
        .get_item(key)?
        .ok_or_else(|| Error::Value(format!("SimulationResult state: missing `{key}`")).into())
}

/// A pickled array of `want` shape (`None`: any length) with a numeric
/// dtype, read into a row-major buffer; errors name the key.
fn restored(
    state: &Bound<'_, PyDict>,
    key: &str,
    want: &[Option<usize>],
) -> PyResult<(Vec<f64>, Vec<usize>)> {
    let py = state.py();
    let bad = |what: String| -> PyErr {
        Error::Value(format!("SimulationResult state: `{key}` {what}")).into()
    };
    let a = py
        .import("numpy")?
        .call_method1("asarray", (item(state, key)?,))
        .map_err(|e| bad(format!("is not an array: {e}")))?;
    let kind: String = a.getattr("dtype")?.getattr("kind")?.extract()?;
    if !matches!(kind.as_str(), "b" | "i" | "u" | "f") {
        let dtype = a.getattr("dtype")?.str()?.to_string();
        return Err(bad(format!("has dtype {dtype}, expected float64")));
    }
    let shape: Vec<usize> = a.getattr("shape")?.extract()?;
    let fits = shape.len() == want.len()
        && shape
            .iter()
            .zip(want)
            .all(|(s, w)| w.is_none_or(|w| w == *s));
    if !fits {
        return Err(bad(format!(
            "has shape {}, expected {}",
            crate::error::shape_str(&shape),
            want.iter()
                .map(|w| w.map_or("K".to_string(), |w| w.to_string()))
                .collect::<Vec<_>>()
                .join(" × ")
        )));
    }
    let flat = a
        .call_method1("astype", ("float64",))?
        .call_method0("ravel")?
        .call_method0("tolist")?;
    Ok((flat.extract()?, shape))
}

/// A scalar of a pickled result's state, of the type `what` names; errors
/// name the key.
fn scalar<'py, T: FromPyObjectOwned<'py>>(
    state: &Bound<'py, PyDict>,
    key: &str,
    what: &str,
) -> PyResult<T> {
    let v = item(state, key)?;
    v.extract::<T>().map_err(|_| {
        let got = v
            .get_type()
            .name()
            .map(|n| n.to_string())
            .unwrap_or_default();
        Error::Value(format!(
            "SimulationResult state: `{key}` must be {what}, got {got}"
        ))
        .into()
    })
}

#[pymethods]
impl SimulationResult {
    /// Rebuilds a result from the state :meth:`__reduce__` wrote (pickle's
    /// constructor; the arrays are copied and checked for shape).
    ///
    /// Raises:
    ///     ValueError: a key is missing or an array has the wrong shape.
    #[staticmethod]
    fn _from_state(py: Python<'_>, state: &Bound<'_, PyDict>) -> PyResult<Self> {
        let scenario = item(state, "scenario")?
            .cast::<PyScenario>()
            .map_err(|_| {
                Error::Type("SimulationResult state: `scenario` is not a Scenario".into())
            })?
            .get()
            .snapshot();
        let n: usize = scalar(state, "n_joints", "an int")?;
        if n != scenario.joints() {
            return Err(Error::Value(format!(
                "SimulationResult state: n_joints {n} but the scenario has {} joints",
                scenario.joints()
            ))
            .into());
        }
        let metrics = item(state, "metrics")?;
        if !metrics.is_instance_of::<PyDict>() {
            return Err(
                Error::Type("SimulationResult state: `metrics` is not a dict".into()).into(),
            );
        }
        let (t, _) = restored(state, "t", &[None])?;
        let k = t.len();
        let mut signals = Vec::with_capacity(TABLE.len());
        for s in TABLE {
            let v = if s.name == "t" {
                t.clone()
            } else {
                let shape = match s.width {
                    Width::Scalar => vec![Some(k)],
                    Width::Joint => vec![Some(k), Some(n)],
                };
                restored(state, s.name, &shape)?.0
            };
            signals.push(frozen_signal(py, s, v, n)?);
        }
        let controller = scalar::<String>(state, "controller", "a str")?;
        let (plant, transform) = law_of(&controller)?;
        // [q, dq, p1, p2], or [q, dq] for the torque arm.
        let (final_state, _) = restored(state, "final_state", &[Some(plant.state_len(n))])?;
        Ok(Self {
            signals,
            transform,
            plant,
            metrics: py
                .import("copy")?
                .call_method1("deepcopy", (metrics,))?
                .unbind(),
            controller,
            scenario,
            n_joints: n,
            wall_s: scalar(state, "wall_s", "a float")?,
            final_state: frozen1(py, final_state)?,
            adaptive_steps: scalar(state, "adaptive_steps", "a pair of ints")?,
            at_limits: scalar(state, "at_limits", "a bool")?,
        })
    }

    /// Pickle support: ``(SimulationResult._from_state, (state,))`` with the
    /// arrays, the metrics and the scenario in ``state``.
    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyDict>,))> {
        let py = slf.py();
        let me = slf.get();
        let state = PyDict::new(py);
        for (s, a) in TABLE.iter().zip(&me.signals) {
            state.set_item(s.name, a.bind(py))?;
        }
        state.set_item("metrics", me.metrics.bind(py))?;
        state.set_item("controller", &me.controller)?;
        state.set_item(
            "scenario",
            Py::new(py, PyScenario::new(me.scenario.clone()))?,
        )?;
        state.set_item("n_joints", me.n_joints)?;
        state.set_item("wall_s", me.wall_s)?;
        state.set_item("final_state", me.final_state.bind(py))?;
        state.set_item("adaptive_steps", me.adaptive_steps)?;
        state.set_item("at_limits", me.at_limits)?;
        Ok((slf.get_type().getattr("_from_state")?, (state,)))
    }

    fn __copy__(slf: &Bound<'_, Self>) -> Py<Self> {
        // Immutable (frozen, read-only arrays): a copy is the object itself.
        slf.clone().unbind()
    }

    fn __deepcopy__(slf: &Bound<'_, Self>, _memo: &Bound<'_, PyAny>) -> Py<Self> {
        slf.clone().unbind()
    }

    /// The run's entry of ``metrics.json``, a new deep copy on each access
    /// (changing it changes nothing here).
    #[getter]
    fn metrics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        py.import("copy")?
            .call_method1("deepcopy", (self.metrics.bind(py),))
    }

    /// The scenario that ran (a new copy on each access: assign it to a
    /// variable before changing it, ``s = r.scenario; s.sim.duration_s = 1``).
    #[getter]
    fn scenario(&self) -> PyScenario {
        PyScenario::new(self.scenario.clone())
    }

    /// The scenario's name.
    #[getter]
    fn scenario_name(&self) -> &str {
        self.scenario.name()
    }

    /// The unit of every column of :meth:`to_pandas` (and of ``hydro run``'s
    /// CSV): ``{"t": "s", "q_1": "rad", ..., "z3_n": "N"}``; ``u_i`` is in V
    /// on the hydraulic arm and in N·m on the torque arm
    /// (``"computed-torque"``), ``z3_i`` in N·m for a rotary actuator, and
    /// the laws without PPF (z1 = e, ρ = 1) have ``z1`` in rad, ``z2`` in
    /// rad/s and ``rho`` in 1.
    #[getter]
    fn units<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyDict>> {
        let out = PyDict::new(py);
        for s in TABLE {
            let unit = |rotary| s.unit.get(self.plant, rotary, self.transform);
            match s.width {
                Width::Scalar => out.set_item(s.name, unit(false))?,
                Width::Joint => {
                    for (j, actuator) in self.scenario.actuators().iter().enumerate() {
                        let rotary = *actuator == Actuator::Rotary;
                        out.set_item(format!("{}_{}", s.name, j + 1), unit(rotary))?;
                    }
                }
            }
        }
        Ok(out)
    }

    /// The sample times (s), shape (K,): ``t`` under python-control's name.
    #[getter]
    fn time<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        self.get(py, "t")
    }

    /// The output y = q (rad), the paper's (8), in python-control's layout:
    /// shape (n, K), signal first (a view of ``q.T``).
    #[getter]
    fn outputs<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.get(py, "q").getattr("T")
    }

    /// The input u (V; N·m on the torque arm) in python-control's layout:
    /// shape (n, K), a view of ``u.T``.
    #[getter]
    fn inputs<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.get(py, "u").getattr("T")
    }

    /// The plant state x = [q, dq, p1, p2] (rad, rad/s, Pa, Pa) in
    /// python-control's layout: shape (4n, K), row i·n + j = component i of
    /// joint j, the layout of :attr:`final_state` (a new read-only array);
    /// on the torque arm (``"computed-torque"``) x = [q, dq], shape (2n, K).
    #[getter]
    fn states<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let names: &[&str] = match self.plant {
            PlantKind::HydraulicArm => &["q", "dq", "p1", "p2"],
            PlantKind::TorqueArm => &["q", "dq"],
        };
        let parts = names
            .iter()
            .map(|n| self.get(py, n).getattr("T"))
            .collect::<PyResult<Vec<_>>>()?;
        let a = py.import("numpy")?.call_method1("concatenate", (parts,))?;
        convert::read_only(a)
    }

    /// A recorded signal by name (one of :data:`SIGNALS`).
    ///
    /// Args:
    ///     name (str): the signal.
    ///
    /// Returns:
    ///     numpy.ndarray: the array, shape (K, n) (``"t"``: (K,)).
    ///
    /// Raises:
    ///     KeyError: no signal of that name.
    fn signal<'py>(&self, py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyAny>> {
        match TABLE.iter().position(|s| s.name == name) {
            Some(i) => Ok(self.signals[i].bind(py).clone()),
            None => Err(Error::Key(format!(
                "no signal `{name}` (signals: {})",
                SIGNALS.join(", ")
            ))
            .into()),
        }
    }

    /// The recording as a ``pandas.DataFrame`` indexed by ``t``, with the
    /// columns of ``hydro run``'s CSV (``q_1``, ..., ``z3_n``) and their
    /// units in ``DataFrame.attrs["units"]`` (:attr:`units`).
    ///
    /// Returns:
    ///     pandas.DataFrame: the table (needs the ``pandas`` extra).
    fn to_pandas<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyAny>> {
        slf.py()
            .import("hydro._frames")?
            .call_method1("to_pandas", (slf,))
    }

    /// The paper's figures of this run with matplotlib (needs the ``plot``
    /// extra): tracking (Fig. 3), errors with the envelope (Figs. 4–5),
    /// network estimate (Fig. 6), inputs (Fig. 7), ρ (Fig. 8) and z1 (Fig. 9);
    /// see :func:`hydro.plot.paper_figures`.
    ///
    /// Args:
    ///     out_dir (str | os.PathLike[str] | None): if given, each figure is
    ///         also saved there as ``<name>.<fmt>``.
    ///     fmt (str): the file format when saving.
    ///     titles (bool): give each figure its "Fig. N: ..." title.
    ///     figsize (tuple[float, float] | None): the size of each figure (in).
    ///     axes (Mapping[str, Sequence[Axes]] | None): draw these figures
    ///         into the caller's axes instead (by file stem, one per panel).
    ///     close (bool | None): close the figures this call made in pyplot
    ///         (they stay usable); default: when they were saved to ``out_dir``.
    ///
    /// Returns:
    ///     dict[str, matplotlib.figure.Figure]: the figures by file stem.
    #[pyo3(signature = (out_dir = None, fmt = "png", *, titles = false, figsize = None, axes = None, close = None))]
    #[allow(clippy::too_many_arguments)]
    fn plot<'py>(
        slf: &Bound<'py, Self>,
        out_dir: Option<&Bound<'py, PyAny>>,
        fmt: &str,
        titles: bool,
        figsize: Option<&Bound<'py, PyAny>>,
        axes: Option<&Bound<'py, PyAny>>,
        close: Option<bool>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let py = slf.py();
        let runs = pyo3::types::PyDict::new(py);
        runs.set_item(&slf.get().controller, slf)?;
        let kwargs = pyo3::types::PyDict::new(py);
        kwargs.set_item("titles", titles)?;
        kwargs.set_item("figsize", figsize)?;
        kwargs.set_item("axes", axes)?;
        kwargs.set_item("close", close)?;
        py.import("hydro.plot")?
            .call_method("paper_figures", (runs, out_dir, fmt), Some(&kwargs))
    }

    fn __len__(&self, py: Python<'_>) -> usize {
        self.get(py, "t").len().unwrap_or(0)
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        format!(
            "<hydro.SimulationResult {} on '{}': {} samples, {} joints>",
            self.controller,
            self.scenario.name(),
            self.__len__(py),
            self.n_joints
        )
    }
}

fn method(adaptive_rtol: Option<f64>) -> Result<Method> {
    match adaptive_rtol {
        None => Ok(Method::Rk4),
        Some(rtol) => match hydro_sim::limits::check_rtol("adaptive_rtol", rtol) {
            Ok(()) => Ok(Method::DormandPrince { rtol }),
            Err(e) => Err(Error::Value(format!("adaptive_rtol: {}", e.reason))),
        },
    }
}

/// How often a run in Rust re-attaches to the interpreter to check for
/// signals (Ctrl-C): about every 50 ms of wall time.
pub(crate) const SIGNAL_CHECK: Duration = Duration::from_millis(50);

/// The partial result of an interrupted run, attached to the exception a
/// signal handler raised (`KeyboardInterrupt` for Ctrl-C) as ``.partial``.
pub(crate) fn interrupted(py: Python<'_>, err: PyErr, partial: Bound<'_, PyAny>) -> Error {
    // An exception instance has a __dict__; if this failed the exception
    // is still the right one, without the attribute.
    let _ = err.value(py).setattr("partial", partial);
    Error::Python(err)
}

/// The result of a run as Python: a finished run, or the partial run of
/// an interrupted one (`None` if it was never started).
fn result_or_partial<'py>(
    py: Python<'py>,
    scenario: &Scenario,
    law: &Entry,
    r: Option<std::result::Result<LawRun, StudyError>>,
) -> PyResult<Bound<'py, PyAny>> {
    Ok(match r {
        None => py.None().into_bound(py),
        Some(Ok(run)) => Py::new(py, SimulationResult::from_run(py, scenario, run)?)?
            .into_bound(py)
            .into_any(),
        Some(Err(StudyError::Simulation(f))) if matches!(f.error, SimError::Interrupted { .. }) => {
            let r = SimulationResult::from_named(py, scenario, law.name, f.partial, f64::NAN)?;
            Py::new(py, r)?.into_bound(py).into_any()
        }
        Some(Err(e)) => PyErr::from(Error::from_study(e, scenario, law.name))
            .into_value(py)
            .into_bound(py)
            .into_any(),
    })
}

fn finish(
    py: Python<'_>,
    scenario: &Scenario,
    law: &Entry,
    r: std::result::Result<LawRun, StudyError>,
) -> Result<SimulationResult> {
    match r {
        Ok(run) => Ok(SimulationResult::from_run(py, scenario, run)?),
        Err(e) => Err(Error::from_study(e, scenario, law.name)),
    }
}

/// Runs one controller on a scenario (the closed loop of ``hydro run``),
/// with the GIL released.
///
/// Args:
///     scenario (Scenario | str | os.PathLike): the experiment, or the path
///         of a scenario TOML file (validated here).
///     controller (str | Callable | None): a law of :data:`LAWS` by name:
///         ``"ppf-rise-nn"`` (default), ``"rise-nn"`` or ``"rise"`` on the
///         hydraulic arm; ``"computed-torque"``: the second
///         plant and law, computed torque (Kp = 1e4 1/s², Kd = 200 1/s, on
///         the scenario's nominal model, torques clipped to ±1e5 N·m; no
///         disturbance rejection, so the paper's τ1 leaves 29 / 83 mrad on
///         the light arm) driving
///         the scenario's true arm on ideal joint torques (no hydraulics:
///         ``u`` is the torque in N·m, ``p1``, ``p2`` are zero and
///         ``final_state`` is ``[q, dq]``); or a callable
///         ``fn(t, q, dq, p1, p2, qd, dqd, ddqd) -> u`` as the control law:
///         called at every sample t_k (s) with the measurement and the
///         reference as float64 arrays of shape (n,) (rad, rad/s, Pa, Pa,
///         rad, rad/s, rad/s²), it returns the valve command (V, n numbers),
///         held over [t_k, t_k+1) and clipped to ±``valve_limit_v``. The
///         loop and the metrics are those of every other run (against the
///         scenario's PPF envelope; z1 = e, ρ = 1, Δ̂d, z2, z3 are zero and
///         ``.controller`` is ``"python"``); the run holds the GIL. Cost
///         per control sample on the paper scenario (1 RK4 step a sample),
///         measured by ``scripts/callable_cost.py`` on a 2-core AMD EPYC
///         shared with other jobs: the whole loop with the Rust RISE law
///         2.2–2.6 µs; with a callable that returns zeros 2.9–4.9 µs (the
///         call, seven arrays in and one command out, costs 0.7–2.6 µs more
///         than RISE's update); with a NumPy PD law (six small-array
///         operations) 6.7–7.6 µs.
///     adaptive_rtol (float | None): integrate adaptively (Dormand–Prince
///         5(4)) with this relative tolerance instead of fixed-step RK4.
///
/// Returns:
///     SimulationResult: the recording and metrics.
///
/// Raises:
///     ConfigError: the scenario is invalid (also when it exceeds a resource
///         limit, before anything runs: see ``docs/limits.md``).
///     Exception: whatever a callable controller raised (or ``ValueError``
///         for a return value that is not n finite numbers), with
///         ``.partial`` the run up to that sample.
///     FileNotFoundError: the file does not exist (another ``OSError`` if
///         it cannot be opened).
///     TypeError: ``scenario`` is neither a Scenario nor a path.
///     SimulationError: the run stopped early (``.t``, ``.step``, ``.partial``).
///     ValueError: ``controller`` names no controller, or ``adaptive_rtol`` is not positive.
///     KeyboardInterrupt: Ctrl-C during the run (checked about every 50 ms); the
///         run stops and the exception's ``.partial`` is the
///         :class:`SimulationResult` recorded until then (any exception a
///         signal handler raises gets the same ``.partial``).
///
/// Example:
///     >>> r = hydro.simulate(hydro.Scenario.paper(), "rise")
///     >>> r.q.shape == (r.t.size, 2)
///     True
#[pyfunction]
#[pyo3(signature = (scenario, controller = None, adaptive_rtol = None))]
pub(crate) fn simulate(
    py: Python<'_>,
    scenario: &Bound<'_, PyAny>,
    controller: Option<&Bound<'_, PyAny>>,
    adaptive_rtol: Option<f64>,
) -> Result<SimulationResult> {
    let method = method(adaptive_rtol)?;
    let name = match controller {
        None => "ppf-rise-nn".to_string(),
        Some(c) => match c.extract::<String>() {
            Ok(name) => name,
            Err(_) if c.is_callable() => {
                let s = scenario_arg(py, scenario, "scenario")?;
                return crate::callback::simulate_callable(py, &s, c, method);
            }
            Err(_) => {
                return Err(Error::Type(format!(
                    "controller: expected a controller name or a callable, got {}",
                    c.get_type()
                        .name()
                        .map(|n| n.to_string())
                        .unwrap_or_default()
                )))
            }
        },
    };
    let law = convert::law(&name)?;
    let s = scenario_arg(py, scenario, "scenario")?;
    // Ctrl-C: the run re-attaches every SIGNAL_CHECK to run the signal
    // handlers; an exception from one stops it, with the partial result.
    let mut signal: Option<PyErr> = None;
    let mut last = Instant::now();
    let mut progress = |_done: f64| {
        if last.elapsed() < SIGNAL_CHECK {
            return ControlFlow::Continue(());
        }
        last = Instant::now();
        match Python::attach(|py| py.check_signals()) {
            Ok(()) => ControlFlow::Continue(()),
            Err(e) => {
                signal = Some(e);
                ControlFlow::Break(())
            }
        }
    };
    let r = py.detach(|| law.simulate(&s, method, Some(&mut progress)));
    if let Some(err) = signal {
        let partial = result_or_partial(py, &s, law, Some(r))?;
        return Err(interrupted(py, err, partial));
    }
    finish(py, &s, law, r)
}

/// Runs one controller on many scenarios in parallel (a Monte-Carlo
/// batch), on a pool of ``threads`` worker threads (the simulator's rayon
/// pool), with the GIL released. The results do not depend on ``threads``.
///
/// Args:
///     scenarios (Iterable[Scenario | str | os.PathLike]): the experiments,
///         or paths of scenario TOML files (all read before any run starts).
///     controller (str): a law of :data:`LAWS`, as for :func:`simulate`
///         (``"ppf-rise-nn"`` by default).
///     threads (int | None): worker threads, at least 1; default: all cores.
///     adaptive_rtol (float | None): as for :func:`simulate`.
///     return_exceptions (bool): if true, a failed run's exception
///         (:class:`ConfigError`, :class:`SimulationError`, or the
///         ``OSError`` of a file that cannot be opened) takes its place in
///         the list instead of being raised.
///
/// Returns:
///     list[SimulationResult]: one result per scenario, in order.
///
/// Raises:
///     ConfigError: a scenario is invalid (the first one, in order).
///     FileNotFoundError: a file does not exist (another ``OSError`` if it
///         cannot be opened), before any run.
///     SimulationError: a run stopped early (the first one, in order).
///     ValueError: bad ``controller``, ``threads`` (below 1) or ``adaptive_rtol``.
///     TypeError: an item is neither a :class:`Scenario` nor a path, or
///         ``threads`` is not an integer.
///     KeyboardInterrupt: Ctrl-C during the batch: every run stops; the
///         exception's ``.partial`` is a list with, per scenario, its
///         :class:`SimulationResult` (the partial one for a run that was
///         interrupted), its exception if it failed, or ``None`` if it
///         never started.
#[pyfunction]
#[pyo3(signature = (
    scenarios,
    controller = "ppf-rise-nn",
    threads = None,
    adaptive_rtol = None,
    return_exceptions = false
))]
pub(crate) fn simulate_many<'py>(
    py: Python<'py>,
    scenarios: &Bound<'py, PyAny>,
    controller: &str,
    threads: Option<&Bound<'py, PyAny>>,
    adaptive_rtol: Option<f64>,
    return_exceptions: bool,
) -> Result<Bound<'py, PyList>> {
    let law = convert::law(controller)?;
    let method = method(adaptive_rtol)?;
    let threads = threads.map(thread_count).transpose()?;
    // A file that cannot be read or validated fails before any run, or
    // takes its place in the list with `return_exceptions`.
    let mut loaded: Vec<Result<Scenario>> = Vec::new();
    for (i, item) in scenarios.try_iter()?.enumerate() {
        let item = item?;
        let s = match scenario_arg(py, &item, &format!("scenarios[{i}]")) {
            Err(e @ (Error::Type(_) | Error::Python(_))) => return Err(e),
            Err(e) if !return_exceptions => return Err(e),
            r => r,
        };
        loaded.push(s);
    }
    let batch: Vec<Scenario> = loaded
        .iter()
        .filter_map(|r| r.as_ref().ok().cloned())
        .collect();
    let workers = match threads {
        Some(k) => k,
        None => std::thread::available_parallelism().map_or(1, |k| k.get()),
    }
    .min(batch.len().max(1));

    // Ctrl-C: this thread checks for signals while the batch runs on the
    // pool of `hydro_sim::batch`; an exception from a handler stops every
    // run (each keeps its partial; one not started is `None`).
    let stop = AtomicBool::new(false);
    let running = AtomicBool::new(true);
    let mut signal: Option<PyErr> = None;
    let mut slots: Vec<Option<std::result::Result<LawRun, StudyError>>> = Vec::new();
    py.detach(|| {
        let main = std::thread::current();
        std::thread::scope(|scope| {
            let batch_thread = scope.spawn(|| {
                let r = hydro_sim::batch::map(workers, batch.len(), |i| {
                    if stop.load(Ordering::Relaxed) {
                        return None;
                    }
                    let mut progress = |_done: f64| {
                        if stop.load(Ordering::Relaxed) {
                            ControlFlow::Break(())
                        } else {
                            ControlFlow::Continue(())
                        }
                    };
                    Some(law.simulate(&batch[i], method, Some(&mut progress)))
                });
                running.store(false, Ordering::Release);
                main.unpark();
                r
            });
            while running.load(Ordering::Acquire) {
                std::thread::park_timeout(SIGNAL_CHECK);
                if signal.is_none() {
                    if let Err(e) = Python::attach(|py| py.check_signals()) {
                        signal = Some(e);
                        stop.store(true, Ordering::Relaxed);
                    }
                }
            }
            slots = batch_thread
                .join()
                .unwrap_or_else(|p| std::panic::resume_unwind(p));
        });
    });

    // One pass over the items; after Ctrl-C every slot is kept (its result,
    // partial result, exception or None) and the list rides on the
    // KeyboardInterrupt.
    let out = PyList::empty(py);
    let mut runs = batch.iter().zip(slots);
    for item in loaded {
        if let Err(e) = item {
            // Only with `return_exceptions` (see above).
            out.append(PyErr::from(e).into_value(py))?;
            continue;
        }
        let (s, slot) = runs
            .next()
            .ok_or_else(|| Error::Internal("a batch run is missing".into()))?;
        let r = slot;
        if signal.is_some() {
            out.append(result_or_partial(py, s, law, r)?)?;
            continue;
        }
        let r = r.ok_or_else(|| Error::Internal("a batch run did not finish".into()))?;
        match finish(py, s, law, r) {
            Ok(res) => out.append(Py::new(py, res)?)?,
            Err(e) if return_exceptions => out.append(PyErr::from(e).into_value(py))?,
            Err(e) => return Err(e),
        }
    }
    if let Some(err) = signal {
        return Err(interrupted(py, err, out.into_any()));
    }
    Ok(out)
}

/// `threads=`: a Python integer of at least 1 (a negative one used to be
/// an `OverflowError` of the conversion to an unsigned integer).
fn thread_count(threads: &Bound<'_, PyAny>) -> Result<usize> {
    let k = threads.call_method0("__index__").map_err(|_| {
        Error::Type(format!(
            "threads: expected an integer, got {}",
            threads
                .get_type()
                .name()
                .map(|n| n.to_string())
                .unwrap_or_default()
        ))
    })?;
    if k.lt(1)? {
        return Err(Error::Value(format!(
            "threads: must be at least 1, got {k}"
        )));
    }
    // More threads than runs are never started.
    Ok(k.extract::<usize>().unwrap_or(usize::MAX))
}
