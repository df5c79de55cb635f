//! Resource limits: every input that passes validation either runs within
//! them or is refused before any work starts, with an error that says how
//! to get under the limit. The rationale of each number is in
//! `docs/limits.md`.
//!
//! | limit | value | checked by |
//! |---|---|---|
//! | scenario file or TOML text size | [`MAX_SCENARIO_FILE_BYTES`] (1 MiB) | [`Scenario::from_file`](crate::scenario::Scenario::from_file), [`Scenario::from_toml_str`](crate::scenario::Scenario::from_toml_str) |
//! | length of any array | [`MAX_ARRAY_LEN`] (1024) | validation, the Python bindings before converting |
//! | scenario name | [`MAX_NAME_CHARS`] characters, no control or bidi characters | validation |
//! | plant steps of a run | [`MAX_PLANT_STEPS`] (1e10 = duration / T_s × substeps) | validation, `long_run`, the study |
//! | sub-steps per sample | 1 ..= [`MAX_SUBSTEPS`] (10 000) | validation, the study |
//! | recording | [`MAX_RECORDING_BYTES`] (256 MiB) | validation, the study's replay |
//! | long-run windows | [`MAX_WINDOWS`] (100 000), each at least T_s | `long_run` |
//! | nominal factor | [`NOMINAL_FACTOR_RANGE`] (0.1 ..= 10) | validation |
//! | T_s against the gains | T_s · max(k1, k2, k3, kr2, κ) ≤ [`MAX_RATE_TS`] (1) | validation |
//! | encoder counts per revolution | 0 (none) or ≥ [`MIN_COUNTS_PER_REV`] (64) | the study |

use crate::record::values_per_row;
use crate::scenario::ScenarioError;

/// The largest scenario file read (bytes). The shipped scenarios are about
/// 10 KB; a megabyte of TOML is no hand-written experiment, and the limit
/// keeps `/dev/zero` or a wrong path from being read without end.
pub const MAX_SCENARIO_FILE_BYTES: u64 = 1 << 20;

/// The longest array a scenario holds (per-joint arrays have at most 6
/// entries; a network centre 3). Arrays longer than this are refused
/// before they are converted or validated element by element.
pub const MAX_ARRAY_LEN: usize = 1024;

/// The longest scenario name (characters); it is printed in every table.
pub const MAX_NAME_CHARS: usize = 256;

/// The most plant integration steps one run may take: (duration / T_s) ×
/// substeps. At about 1–2 µs per RK4 step of the 2-DOF plant this is hours
/// of wall time; anything beyond is almost certainly a typo (`duration_s =
/// 1e9`, `ts_s = 1e-300`, `substeps = 4294967295`).
pub const MAX_PLANT_STEPS: f64 = 1e10;

/// The most RK4 sub-steps per control sample. At the shipped T_s = 0.1 ms
/// that is a 10 ns plant step, far finer than any stiffness check needs.
pub const MAX_SUBSTEPS: u32 = 10_000;

/// The largest recording a run may reserve (bytes; it is reserved before
/// the loop so that the loop never allocates): rows × (1 + n × signals) ×
/// 8 bytes. The paper's run records 4.6 MB.
pub const MAX_RECORDING_BYTES: f64 = 256.0 * 1024.0 * 1024.0;

/// The most statistics windows of a long run (each is a row of the report).
pub const MAX_WINDOWS: usize = 100_000;

/// The accepted range of `nominal.factor` (the nominal model's masses,
/// inertias, payload and friction as a fraction of the true ones). The
/// paper uses 0.6; the robustness study varies the plant by ±40 %. A model
/// off by more than an order of magnitude is no nominal model: the RISE and
/// network terms must then absorb a lumped uncertainty Δd larger than the
/// dynamics themselves (at 1e-6 the arm ran 0.59 rad off; at 100 it ran 0.66
/// rad off with the valves saturated).
pub const NOMINAL_FACTOR_RANGE: (f64, f64) = (0.1, 10.0);

/// The bound on T_s times the largest of the law's rates k1, k2, k3, kr2
/// and κ (1/s): a sanity bound, neither necessary nor sufficient for a
/// stable loop. For the gains it is the rate a forward-Euler integral
/// advanced over T_s keeps without overshoot (pole 1 − k T_s ≥ 0; Euler is
/// stable up to 2, and the loop's true rates mix gains with the plant, e.g.
/// k3 + kr2 for z3). For κ, whose envelope μ(t) is evaluated in closed form,
/// κ T_s > 1 means the envelope shrinks by more than e within one sample,
/// faster than the loop can follow. The shipped scenarios have
/// 55 × 0.1 ms = 0.0055, the study's default 1 ms 0.055. (The acceleration
/// observer caps its own ℓ T_s at 1 and is not counted.)
pub const MAX_RATE_TS: f64 = 1.0;

/// The fewest encoder counts per revolution a study quantises with (a step
/// of 2π/64 ≈ 0.1 rad, already larger than the shipped envelopes); 0 means
/// no quantisation.
pub const MIN_COUNTS_PER_REV: f64 = 64.0;

/// The most runs of one Monte-Carlo study (a million 20 s runs at 1 ms are
/// days of CPU; each run's report is kept).
pub const MAX_RUNS: usize = 1_000_000;

/// The most fault times of one fault table (each is a row per fault; the
/// standard list spreads them over 9.7 s).
pub const MAX_FAULT_TIMES: usize = 1000;

/// The most worker threads of a study, a fault table or the adversarial
/// cases (more than the jobs are never started).
pub const MAX_THREADS: usize = 1024;

/// Checks a worker-thread count (1 ..= [`MAX_THREADS`]) and returns the
/// number of workers to start for `jobs` jobs: at most one per job.
///
/// # Errors
/// 0, or more than [`MAX_THREADS`], naming `field`.
pub fn workers(field: &str, threads: usize, jobs: usize) -> Result<usize, ScenarioError> {
    if threads == 0 || threads > MAX_THREADS {
        return Err(err(
            field,
            format!("must be in 1..={MAX_THREADS}, got {threads}"),
        ));
    }
    Ok(threads.min(jobs.max(1)))
}

/// Checks a count of jobs: 1 ..= `max`, naming `field`.
///
/// # Errors
/// 0, or more than `max`.
pub fn count(field: &str, n: usize, max: usize) -> Result<(), ScenarioError> {
    if n == 0 || n > max {
        return Err(err(field, format!("must be in 1..={max}, got {n}")));
    }
    Ok(())
}

/// Checks the relative tolerance of the adaptive integrator: finite, in
/// (0, 1) (1e-300 would never finish a step, NaN failed as a collapsed step).
///
/// # Errors
/// Any other value, naming `field`.
pub fn check_rtol(field: &str, rtol: f64) -> Result<(), ScenarioError> {
    if !(rtol > 0.0 && rtol < 1.0) {
        return Err(err(field, format!("must be in (0, 1), got {}", num(rtol))));
    }
    if rtol < 1e-14 {
        return Err(err(
            field,
            format!(
                "{} is below what float64 can hold over a step (at least 1e-14)",
                num(rtol)
            ),
        ));
    }
    Ok(())
}

/// `x` as a short number in messages: plain between 1e-4 and 1e6,
/// scientific otherwise (`1e-300`, not three hundred zeros).
pub fn num(x: f64) -> String {
    if x == 0.0 || !x.is_finite() || (1e-4..1e6).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

fn err(field: &str, reason: String) -> ScenarioError {
    ScenarioError {
        file: None,
        field: field.to_string(),
        reason,
    }
}

/// Bytes the recording of `rows` samples of `n` joints reserves.
pub fn recording_bytes(n: usize, rows: f64) -> f64 {
    rows * values_per_row(n) as f64 * 8.0
}

/// Checks the sampling of one run against the limits: `substeps` in
/// 1 ..= [`MAX_SUBSTEPS`], at most [`MAX_PLANT_STEPS`] plant steps, and a
/// recording (every `record_every`-th of the round(duration / T_s) + 1
/// samples, `n` joints) of at most [`MAX_RECORDING_BYTES`]. `prefix` names
/// the fields (`sim` for a scenario, `study` for the study's settings).
/// T_s and the duration must already be positive and finite.
///
/// # Errors
/// The first limit exceeded, naming the field and how to get under it.
pub fn check_run(
    prefix: &str,
    ts_s: f64,
    substeps: u32,
    duration_s: f64,
    record_every: u32,
    n: usize,
) -> Result<(), ScenarioError> {
    if substeps == 0 {
        return Err(err(
            &format!("{prefix}.substeps"),
            "must be at least 1".into(),
        ));
    }
    if substeps > MAX_SUBSTEPS {
        return Err(err(
            &format!("{prefix}.substeps"),
            format!("{substeps} is more than the limit of {MAX_SUBSTEPS} RK4 steps per sample"),
        ));
    }
    let samples = (duration_s / ts_s).round() + 1.0;
    let steps = (duration_s / ts_s) * f64::from(substeps);
    if steps.is_nan() || steps > MAX_PLANT_STEPS {
        return Err(err(
            &format!("{prefix}.ts_s"),
            format!(
                "the run takes {steps:.3e} plant steps (duration {} s / T_s {} s × {substeps} substeps), more than the limit of {MAX_PLANT_STEPS:e}: shorten the duration, raise T_s or lower the substeps",
                num(duration_s),
                num(ts_s)
            ),
        ));
    }
    if record_every == 0 {
        return Err(err(
            &format!("{prefix}.record_every"),
            "must be at least 1".into(),
        ));
    }
    let rows = ((samples - 1.0) / f64::from(record_every)).floor() + 1.0;
    let bytes = recording_bytes(n, rows);
    if bytes > MAX_RECORDING_BYTES {
        // The smallest record_every whose recording fits.
        let per_row = recording_bytes(n, 1.0);
        let max_rows = (MAX_RECORDING_BYTES / per_row).floor().max(2.0);
        let need = ((samples - 1.0) / (max_rows - 1.0)).ceil();
        return Err(err(
            &format!("{prefix}.record_every"),
            format!(
                "the recording would take {:.3e} bytes ({rows:.0} rows of {} values), more than the limit of {} MiB: raise record_every to at least {need:.0}",
                bytes,
                values_per_row(n),
                MAX_RECORDING_BYTES / (1024.0 * 1024.0)
            ),
        ));
    }
    Ok(())
}

/// `true` for characters a name may not hold: control characters (NUL, the
/// escape of terminal sequences, newlines), the bidirectional formatting
/// characters that reorder what a terminal shows (U+202A–U+202E,
/// U+2066–U+2069, U+200E, U+200F, U+061C), and the invisible format and
/// separator characters that make two names look alike (soft hyphen U+00AD,
/// U+180E, zero-width U+200B–U+200D, line and paragraph separators U+2028,
/// U+2029, U+2060–U+2065, the byte-order mark U+FEFF, the interlinear
/// annotations U+FFF9–U+FFFB, the tag characters U+E0000–U+E007F).
pub fn is_forbidden_in_name(c: char) -> bool {
    c.is_control()
        || matches!(
            c,
            '\u{202A}'..='\u{202E}'
                | '\u{2066}'..='\u{2069}'
                | '\u{200E}'
                | '\u{200F}'
                | '\u{061C}'
                | '\u{00AD}'
                | '\u{180E}'
                | '\u{200B}'..='\u{200D}'
                | '\u{2028}'
                | '\u{2029}'
                | '\u{2060}'..='\u{2065}'
                | '\u{FEFF}'
                | '\u{FFF9}'..='\u{FFFB}'
                | '\u{E0000}'..='\u{E007F}'
        )
}

/// Checks a scenario name: not empty, at most [`MAX_NAME_CHARS`]
/// characters, no control or bidirectional formatting characters.
///
/// # Errors
/// The rule broken, with the offending character as an escape.
pub fn check_name(name: &str) -> Result<(), ScenarioError> {
    if name.is_empty() {
        return Err(err("name", "must not be empty".into()));
    }
    let chars = name.chars().count();
    if chars > MAX_NAME_CHARS {
        return Err(err(
            "name",
            format!("{chars} characters, more than the limit of {MAX_NAME_CHARS}"),
        ));
    }
    if let Some((i, c)) = name
        .chars()
        .enumerate()
        .find(|&(_, c)| is_forbidden_in_name(c))
    {
        return Err(err(
            "name",
            format!(
                "character {} is {} (U+{:04X}): control and bidirectional formatting characters are not allowed (they would be printed raw)",
                i + 1,
                c.escape_unicode(),
                u32::from(c)
            ),
        ));
    }
    Ok(())
}

/// The quantisation step (rad) of an encoder with `counts_per_rev` counts
/// per revolution: 0 for none (`counts_per_rev` = 0).
///
/// # Errors
/// A count that is not finite, negative, or between 0 and
/// [`MIN_COUNTS_PER_REV`] (NaN used to mean no quantisation, 1e-300 an
/// infinite step that reads every angle as 0).
pub fn q_step_from_counts(counts_per_rev: f64) -> Result<f64, ScenarioError> {
    if counts_per_rev == 0.0 {
        return Ok(0.0);
    }
    if !(counts_per_rev.is_finite() && counts_per_rev >= MIN_COUNTS_PER_REV) {
        return Err(err(
            "study.counts_per_rev",
            format!(
                "{}: must be 0 (no quantisation) or a finite count of at least {MIN_COUNTS_PER_REV}",
                num(counts_per_rev)
            ),
        ));
    }
    Ok(std::f64::consts::TAU / counts_per_rev)
}
