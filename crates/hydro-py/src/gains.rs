//! `hydro.check_gains`: the Theorem's conditions checker of hydro-sim
//! (`hydro_sim::gains`), the same report as `hydro check-gains`.

use hydro_sim::gains::{check_scenario, CheckOptions};
use pyo3::prelude::*;

use crate::error::{Error, Result};

/// Checks a scenario's gains against the Theorem's conditions (SPEC.md 2.7):
/// Λ (58) positive definite for some Lyapunov weights over the range of
/// ρ Ja the envelope allows, with Lemma 2's ϖ > ς5; the step-1 margin of
/// SPEC.md 2.7a; (51) against the part of τ1 the network cannot learn; (52)
/// against τ2 and the α̇2 error of the scenario's acceleration estimator
/// (estimated along a run); Remark 1. Each entry says how its number was
/// obtained (``"basis"``: certain, lower bound or estimate), and
/// ``"suggestion"`` gives gains that satisfy the computable conditions,
/// with a run of them (can the valve deliver them).
///
/// Args:
///     scenario (Scenario | str | os.PathLike): the experiment, or the path
///         of a scenario TOML file (validated here).
///     envelope_margin (float): m in (0, 1): ρ is taken over λ within m of
///         the envelope's bounds (default 0.05).
///     samples (int): time samples over the run (default 4001).
///     simulate (bool): run the closed loop for the α̇2-error part of (52)
///         and for the suggested gains (default True).
///
/// Returns:
///     dict: the report (the fields of ``hydro_sim::gains::GainReport``)
///     plus ``"failures"`` (list of str, empty when every condition holds)
///     and ``"text"`` (the report as ``hydro check-gains`` prints it).
///
/// Raises:
///     ConfigError: the scenario or an option is invalid.
///     FileNotFoundError: the file does not exist (another ``OSError`` if
///         it cannot be opened).
///
/// Example:
///     >>> r = hydro.check_gains(hydro.Scenario.paper())
///     >>> r["step1"]["holds"]
///     True
#[pyfunction]
#[pyo3(signature = (scenario, envelope_margin = 0.05, samples = 4001, simulate = true))]
pub(crate) fn check_gains(
    py: Python<'_>,
    scenario: &Bound<'_, PyAny>,
    envelope_margin: f64,
    samples: usize,
    simulate: bool,
) -> Result<Py<PyAny>> {
    let s = crate::scenario::scenario_arg(py, scenario, "scenario")?;
    let opts = CheckOptions {
        envelope_margin,
        samples,
        simulate,
    };
    let report = py.detach(|| check_scenario(&s, &opts))?;
    let mut doc =
        serde_json::to_value(&report).map_err(|e| Error::Internal(format!("gain report: {e}")))?;
    doc["failures"] = serde_json::Value::from(report.failures());
    doc["text"] = serde_json::Value::from(report.to_text());
    let text =
        serde_json::to_string(&doc).map_err(|e| Error::Internal(format!("gain report: {e}")))?;
    Ok(py.import("json")?.call_method1("loads", (text,))?.unbind())
}
