//! `hydro.simulate`, `hydro.simulate_many` and `hydro.SimulationResult`:
//! bulk runs of `hydro_sim::study::run_scenario` with the GIL released.
//!
//! The result owns the recording as NumPy arrays (time as the first axis,
//! the recording's row-major buffers handed over without a copy) and the
//! metrics as `hydro_sim::study::metrics_json` writes them, so
//! `result.metrics` is the controller's entry of the `metrics.json` that
//! `hydro run` writes.

use std::ops::ControlFlow;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use hydro_sim::hydro_core::Variant;
use hydro_sim::record::{Recording, SIGNALS};
use hydro_sim::run::{Method, RunOutput, SimError};
use hydro_sim::scenario::Scenario;
use hydro_sim::study::{metrics_json, run_scenario, ControllerRun, StudyError};
use numpy::{PyArray1, PyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyList;

use crate::convert::{self, rows};
use crate::error::{Error, Result};
use crate::scenario::PyScenario;

/// The recorded signals of one run, with its metrics.
///
/// Every signal is a float64 C-order array with time as the first axis:
/// ``t`` of shape (K,), and ``q``, ``qd``, ``e``, ``env_lo``, ``env_hi``,
/// ``u``, ``p1``, ``p2``, ``delta_hat``, ``delta``, ``rho``, ``z1``, ``z2``,
/// ``z3`` of shape (K, n), sampled every ``sim.record_every``-th control
/// sample (see :data:`SIGNALS` for the meaning and unit of each).
///
/// Attributes:
///     t: sample times (s), shape (K,).
///     q: joint angles (rad), shape (K, n).
///     qd: desired angles (rad).
///     e: tracking errors q − qd (rad).
///     env_lo: lower envelope bound −δ μ(t) (rad).
///     env_hi: upper envelope bound δ̄ μ(t) (rad).
///     u: valve commands (V).
///     p1: chamber-1 pressures (Pa).
///     p2: chamber-2 pressures (Pa).
///     delta_hat: network output Δ̂d (N·m), 0 without a network.
///     delta: true lumped uncertainty Δd (N·m).
///     rho: ρ (1/rad), 1 for the baselines.
///     z1: transformed error z1.
///     z2: filtered error z2.
///     z3: force error z3 (N, or N·m for rotary actuators).
///     metrics: the run's entry of ``metrics.json``: ``{"joints": [...], "latch": ..., "at_limits": ..., "wall_s": ...}``;
///         each joint's entry has the physical limits: ``cavitation_s``, ``relief_s``,
///         ``end_stop_s``, ``outside_range_s`` (s) and ``max_penetration`` (m, or rad rotary).
///     at_limits: True if some joint reached a physical limit (time at the cavitation
///         floor, at relief, on an end stop or outside its range): such a run left the
///         physical envelope, whatever its tracking metrics say.
///     controller: the controller's name.
///     scenario: the scenario's name.
///     n_joints: n.
///     wall_s: wall-clock time of the simulation (s); NaN for a partial run.
///     final_state: the plant state at the end, ``[q, dq, P1, P2]``, shape (4n,).
///     adaptive_steps: (accepted, rejected) steps of the adaptive integrator; (0, 0) for RK4.
#[pyclass(name = "SimulationResult", module = "hydro._hydro", frozen)]
pub struct SimulationResult {
    /// Sample times (s), shape (K,).
    #[pyo3(get)]
    t: Py<PyArray1<f64>>,
    /// Joint angles (rad), shape (K, n).
    #[pyo3(get)]
    q: Py<PyArray2<f64>>,
    /// Desired angles (rad), shape (K, n).
    #[pyo3(get)]
    qd: Py<PyArray2<f64>>,
    /// Tracking errors q − qd (rad), shape (K, n).
    #[pyo3(get)]
    e: Py<PyArray2<f64>>,
    /// Lower envelope bound −δ μ(t) (rad), shape (K, n).
    #[pyo3(get)]
    env_lo: Py<PyArray2<f64>>,
    /// Upper envelope bound δ̄ μ(t) (rad), shape (K, n).
    #[pyo3(get)]
    env_hi: Py<PyArray2<f64>>,
    /// Valve commands (V), shape (K, n).
    #[pyo3(get)]
    u: Py<PyArray2<f64>>,
    /// Chamber-1 pressures (Pa), shape (K, n).
    #[pyo3(get)]
    p1: Py<PyArray2<f64>>,
    /// Chamber-2 pressures (Pa), shape (K, n).
    #[pyo3(get)]
    p2: Py<PyArray2<f64>>,
    /// Network output Δ̂d (N·m), shape (K, n).
    #[pyo3(get)]
    delta_hat: Py<PyArray2<f64>>,
    /// True lumped uncertainty Δd (N·m), shape (K, n).
    #[pyo3(get)]
    delta: Py<PyArray2<f64>>,
    /// ρ (1/rad), shape (K, n).
    #[pyo3(get)]
    rho: Py<PyArray2<f64>>,
    /// Transformed error z1, shape (K, n).
    #[pyo3(get)]
    z1: Py<PyArray2<f64>>,
    /// Filtered error z2, shape (K, n).
    #[pyo3(get)]
    z2: Py<PyArray2<f64>>,
    /// Force error z3, shape (K, n).
    #[pyo3(get)]
    z3: Py<PyArray2<f64>>,
    /// The run's entry of ``metrics.json``.
    #[pyo3(get)]
    metrics: Py<PyAny>,
    /// The controller's name.
    #[pyo3(get)]
    controller: String,
    /// The scenario's name.
    #[pyo3(get)]
    scenario: String,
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

impl SimulationResult {
    /// Converts a finished (or partial) run, taking its buffers.
    pub(crate) fn from_output(
        py: Python<'_>,
        scenario: &Scenario,
        variant: Variant,
        output: RunOutput,
        wall_s: f64,
    ) -> PyResult<Self> {
        // The metrics exactly as `hydro run` writes them into metrics.json.
        let run = ControllerRun {
            variant,
            output,
            wall_s,
        };
        let doc = metrics_json(scenario, std::slice::from_ref(&run));
        let entry = &doc["controllers"][variant.name()];
        let text = serde_json::to_string(entry)
            .map_err(|e| PyErr::from(Error::Internal(format!("metrics: {e}"))))?;
        let metrics = py.import("json")?.call_method1("loads", (text,))?.unbind();
        let ControllerRun { output, .. } = run;
        let at_limits = output
            .metrics
            .iter()
            .any(hydro_sim::metrics::JointMetrics::at_limits);
        let adaptive_steps = (output.adaptive.accepted, output.adaptive.rejected);
        let final_state = convert::array1(py, &output.final_state).unbind();
        // Exhaustive on purpose: a signal added to `Recording` fails to
        // compile here until it is exposed.
        let Recording {
            n,
            t,
            q,
            qd,
            e,
            env_lo,
            env_hi,
            u,
            p1,
            p2,
            delta_hat,
            delta,
            rho,
            z1,
            z2,
            z3,
        } = output.recording;
        let n_joints = scenario.joints();
        let n = if n == 0 { n_joints.max(1) } else { n };
        let m = |v: Vec<f64>| -> PyResult<Py<PyArray2<f64>>> { Ok(rows(py, v, n)?.unbind()) };
        Ok(Self {
            t: PyArray1::from_vec(py, t).unbind(),
            q: m(q)?,
            qd: m(qd)?,
            e: m(e)?,
            env_lo: m(env_lo)?,
            env_hi: m(env_hi)?,
            u: m(u)?,
            p1: m(p1)?,
            p2: m(p2)?,
            delta_hat: m(delta_hat)?,
            delta: m(delta)?,
            rho: m(rho)?,
            z1: m(z1)?,
            z2: m(z2)?,
            z3: m(z3)?,
            metrics,
            controller: variant.name().to_string(),
            scenario: scenario.name.clone(),
            n_joints,
            wall_s,
            final_state,
            adaptive_steps,
            at_limits,
        })
    }

    fn from_run(py: Python<'_>, scenario: &Scenario, run: ControllerRun) -> PyResult<Self> {
        Self::from_output(py, scenario, run.variant, run.output, run.wall_s)
    }
}

#[pymethods]
impl SimulationResult {
    /// A recorded signal by name (one of :data:`SIGNALS`, or ``"t"``).
    ///
    /// Args:
    ///     name (str): the signal.
    ///
    /// Returns:
    ///     numpy.ndarray: the array, shape (K, n) (``"t"``: (K,)).
    ///
    /// Raises:
    ///     KeyError: no signal of that name.
    fn signal<'py>(slf: &Bound<'py, Self>, name: &str) -> PyResult<Bound<'py, PyAny>> {
        if name == "t" || SIGNALS.contains(&name) {
            slf.getattr(name)
        } else {
            Err(Error::Key(format!(
                "no signal `{name}` (signals: t, {})",
                SIGNALS.join(", ")
            ))
            .into())
        }
    }

    /// The recording as a ``pandas.DataFrame`` indexed by ``t``, with the
    /// columns of ``hydro run``'s CSV (``q_1``, ..., ``z3_n``).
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
    /// network estimate (Fig. 6), inputs (Fig. 7), ρ (Fig. 8) and z1 (Fig. 9).
    ///
    /// Args:
    ///     out_dir (str | os.PathLike[str] | None): if given, each figure is
    ///         also saved there as ``<name>.<fmt>``.
    ///     fmt (str): the file format when saving.
    ///
    /// Returns:
    ///     dict[str, matplotlib.figure.Figure]: the figures by file stem.
    #[pyo3(signature = (out_dir = None, fmt = "png"))]
    fn plot<'py>(
        slf: &Bound<'py, Self>,
        out_dir: Option<&Bound<'py, PyAny>>,
        fmt: &str,
    ) -> PyResult<Bound<'py, PyAny>> {
        let runs = pyo3::types::PyDict::new(slf.py());
        runs.set_item(&slf.get().controller, slf)?;
        slf.py()
            .import("hydro.plot")?
            .call_method1("paper_figures", (runs, out_dir, fmt))
    }

    fn __len__(&self, py: Python<'_>) -> usize {
        self.t.bind(py).len()
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        format!(
            "<hydro.SimulationResult {} on '{}': {} samples, {} joints>",
            self.controller,
            self.scenario,
            self.__len__(py),
            self.n_joints
        )
    }
}

fn method(adaptive_rtol: Option<f64>) -> Result<Method> {
    match adaptive_rtol {
        None => Ok(Method::Rk4),
        Some(rtol) if rtol.is_finite() && rtol > 0.0 => Ok(Method::DormandPrince { rtol }),
        Some(rtol) => Err(Error::Value(format!(
            "adaptive_rtol: must be positive and finite, got {rtol}"
        ))),
    }
}

/// How often a run in Rust re-attaches to the interpreter to check for
/// signals (Ctrl-C): about every 50 ms of wall time.
const SIGNAL_CHECK: Duration = Duration::from_millis(50);

/// The partial result of an interrupted run, attached to the exception a
/// signal handler raised (`KeyboardInterrupt` for Ctrl-C) as ``.partial``.
fn interrupted(py: Python<'_>, err: PyErr, partial: Bound<'_, PyAny>) -> Error {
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
    variant: Variant,
    r: Option<std::result::Result<ControllerRun, StudyError>>,
) -> PyResult<Bound<'py, PyAny>> {
    Ok(match r {
        None => py.None().into_bound(py),
        Some(Ok(run)) => Py::new(py, SimulationResult::from_run(py, scenario, run)?)?
            .into_bound(py)
            .into_any(),
        Some(Err(StudyError::Simulation(f))) if matches!(f.error, SimError::Interrupted { .. }) => {
            let r = SimulationResult::from_output(py, scenario, variant, f.partial, f64::NAN)?;
            Py::new(py, r)?.into_bound(py).into_any()
        }
        Some(Err(e)) => PyErr::from(Error::from_study(e, scenario, variant))
            .into_value(py)
            .into_bound(py)
            .into_any(),
    })
}

fn finish(
    py: Python<'_>,
    scenario: &Scenario,
    variant: Variant,
    r: std::result::Result<ControllerRun, StudyError>,
) -> Result<SimulationResult> {
    match r {
        Ok(run) => Ok(SimulationResult::from_run(py, scenario, run)?),
        Err(e) => Err(Error::from_study(e, scenario, variant)),
    }
}

/// Runs one controller on a scenario (the closed loop of ``hydro run``),
/// with the GIL released.
///
/// Args:
///     scenario (Scenario): the experiment (validated here).
///     controller (str): ``"ppf-rise-nn"`` (default), ``"rise-nn"`` or ``"rise"``.
///     adaptive_rtol (float | None): integrate adaptively (Dormand–Prince
///         5(4)) with this relative tolerance instead of fixed-step RK4.
///
/// Returns:
///     SimulationResult: the recording and metrics.
///
/// Raises:
///     ConfigError: the scenario is invalid (also when it exceeds a resource
///         limit, before anything runs: see ``docs/limits.md``).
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
#[pyo3(signature = (scenario, controller = "ppf-rise-nn", adaptive_rtol = None))]
pub(crate) fn simulate(
    py: Python<'_>,
    scenario: PyRef<'_, PyScenario>,
    controller: &str,
    adaptive_rtol: Option<f64>,
) -> Result<SimulationResult> {
    let variant = convert::variant(controller)?;
    let method = method(adaptive_rtol)?;
    let s = scenario.snapshot();
    drop(scenario);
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
    let r = py.detach(|| run_scenario(&s, variant, method, Some(&mut progress)));
    if let Some(err) = signal {
        let partial = result_or_partial(py, &s, variant, Some(r))?;
        return Err(interrupted(py, err, partial));
    }
    finish(py, &s, variant, r)
}

/// Runs one controller on many scenarios in parallel (a Monte-Carlo
/// batch), on ``threads`` worker threads taking scenarios from a shared
/// queue, with the GIL released.
///
/// Args:
///     scenarios (Iterable[Scenario]): the experiments.
///     controller (str): ``"ppf-rise-nn"`` (default), ``"rise-nn"`` or ``"rise"``.
///     threads (int | None): worker threads; default: all cores.
///     adaptive_rtol (float | None): as for :func:`simulate`.
///     return_exceptions (bool): if true, a failed run's exception
///         (:class:`ConfigError` or :class:`SimulationError`) takes its place
///         in the list instead of being raised.
///
/// Returns:
///     list[SimulationResult]: one result per scenario, in order.
///
/// Raises:
///     ConfigError: a scenario is invalid (the first one, in order).
///     SimulationError: a run stopped early (the first one, in order).
///     ValueError: bad ``controller``, ``threads`` or ``adaptive_rtol``.
///     TypeError: an item is not a :class:`Scenario`.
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
    threads: Option<usize>,
    adaptive_rtol: Option<f64>,
    return_exceptions: bool,
) -> Result<Bound<'py, PyList>> {
    let variant = convert::variant(controller)?;
    let method = method(adaptive_rtol)?;
    let mut batch: Vec<Scenario> = Vec::new();
    for item in scenarios.try_iter()? {
        let item = item?;
        let s = item.cast::<PyScenario>().map_err(|_| {
            Error::Type(format!(
                "scenarios: expected Scenario items, got {}",
                item.get_type()
                    .name()
                    .map(|n| n.to_string())
                    .unwrap_or_default()
            ))
        })?;
        batch.push(s.get().snapshot());
    }
    let workers = match threads {
        Some(0) => return Err(Error::Value("threads: must be at least 1".into())),
        Some(k) => k,
        None => std::thread::available_parallelism().map_or(1, |k| k.get()),
    }
    .min(batch.len().max(1));

    type Slot = Mutex<Option<std::result::Result<ControllerRun, StudyError>>>;
    let slots: Vec<Slot> = batch.iter().map(|_| Mutex::new(None)).collect();
    let next = AtomicUsize::new(0);
    // Ctrl-C: this thread checks for signals while the workers run; an
    // exception from a handler stops every run (each keeps its partial).
    let stop = AtomicBool::new(false);
    let running = AtomicUsize::new(workers);
    let mut signal: Option<PyErr> = None;
    py.detach(|| {
        let main = std::thread::current();
        std::thread::scope(|scope| {
            for _ in 0..workers {
                scope.spawn(|| {
                    loop {
                        if stop.load(Ordering::Relaxed) {
                            break;
                        }
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        let (Some(s), Some(slot)) = (batch.get(i), slots.get(i)) else {
                            break;
                        };
                        let mut progress = |_done: f64| {
                            if stop.load(Ordering::Relaxed) {
                                ControlFlow::Break(())
                            } else {
                                ControlFlow::Continue(())
                            }
                        };
                        let r = run_scenario(s, variant, method, Some(&mut progress));
                        *slot
                            .lock()
                            .unwrap_or_else(std::sync::PoisonError::into_inner) = Some(r);
                    }
                    running.fetch_sub(1, Ordering::Release);
                    main.unpark();
                });
            }
            while running.load(Ordering::Acquire) > 0 {
                std::thread::park_timeout(SIGNAL_CHECK);
                if signal.is_none() {
                    if let Err(e) = Python::attach(|py| py.check_signals()) {
                        signal = Some(e);
                        stop.store(true, Ordering::Relaxed);
                    }
                }
            }
        });
    });

    if let Some(err) = signal {
        let partial = PyList::empty(py);
        for (s, slot) in batch.iter().zip(slots) {
            let r = slot
                .into_inner()
                .unwrap_or_else(std::sync::PoisonError::into_inner);
            partial.append(result_or_partial(py, s, variant, r)?)?;
        }
        return Err(interrupted(py, err, partial.into_any()));
    }

    let out = PyList::empty(py);
    for (s, slot) in batch.iter().zip(slots) {
        let r = slot
            .into_inner()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .ok_or_else(|| Error::Internal("a batch run did not finish".into()))?;
        match finish(py, s, variant, r) {
            Ok(res) => out.append(Py::new(py, res)?)?,
            Err(e) if return_exceptions => out.append(PyErr::from(e).into_value(py))?,
            Err(e) => return Err(e),
        }
    }
    Ok(out)
}
