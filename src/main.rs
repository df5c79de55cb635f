//! `hydro`: the command-line program.
//!
//! - `hydro paper --out DIR`: the paper's three-controller comparison on the
//!   paper scenario (in parallel): metrics table, `metrics.json`, one CSV per
//!   controller and the figures (SVG) of Figs. 3–9, all directly in DIR.
//! - `hydro run --scenario FILE --controller NAME --out DIR`: one controller
//!   (any law of `hydro_sim::laws::LAWS`, computed torque on the torque arm
//!   included).
//! - `hydro check-gains --scenario FILE`: the Theorem's conditions for the
//!   scenario's gains (`run` and `paper` print a warning when they fail).
//! - `hydro long-run --scenario paper --hours 1`: PPF-RISE-NN for hours of
//!   simulated time, with per-window envelope use and RISE integral drift.
//! - `hydro study --runs 200 --scenario paper`: the Monte-Carlo robustness
//!   study (sensor noise, Ts = 1 ms, ±40 % plant mismatch), in parallel.
//! - `hydro faults --scenario paper`: the fault table (standard faults at 14
//!   fault times, recovery or latch).
//! - `hydro adversarial --scenario paper`: cases under which the envelope is
//!   lost for good, and how each loss ends.

use clap::{Parser, Subcommand};
use hydro::core::Variant;
use hydro::sim::gains::{check_scenario, CheckOptions};
use hydro::sim::laws::{self, Entry};
use hydro::sim::physics::PlantModel;
use hydro::sim::plant::PlantKind;
use hydro::sim::robustness::{self, McConfig};
use hydro::sim::run::{Method, RunOutput};
use hydro::sim::scenario::{Scenario, ESTIMATORS};
use hydro::sim::study;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

#[derive(Parser)]
#[command(
    name = "hydro",
    version,
    about = "Prescribed-performance RISE-NN control of hydraulic manipulators (Deng et al., IEEE TSMC 2022)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// Which law runs, and on which plant: the scenario's, with its α̇2
/// estimator overridden, SPEC.md 2.6's policies alone, or the paper's ideal
/// plant (the options shared by every simulating command).
#[derive(clap::Args, Clone, Copy)]
struct Law {
    /// The acceleration estimate inside α̇2, overriding the scenario's `acceleration`: nominal, desired, nominal-network, observer or oracle (simulation only; `measured` in a scenario file).
    #[arg(long, value_parser = parse_estimator)]
    estimator: Option<&'static str>,
    /// SPEC.md 2.6's policies alone: the clamp at the envelope's edge, the integrals held while saturated, no supervisor (the first version's controller).
    #[arg(long)]
    clamp_alone: bool,
    /// The plant model, overriding the scenario's `[physics] model`: physical (entrained-air bulk modulus, relief valves, end stops) or ideal (the paper's plant (8); the limits are still detected and reported).
    #[arg(long, value_parser = parse_plant)]
    plant: Option<PlantModel>,
}

fn parse_plant(s: &str) -> Result<PlantModel, String> {
    match s {
        "physical" => Ok(PlantModel::Physical),
        "ideal" => Ok(PlantModel::Ideal),
        _ => Err(format!("unknown plant `{s}`: expected physical or ideal")),
    }
}

#[derive(Subcommand)]
enum Command {
    /// Reproduce the paper's comparison: PPF-RISE-NN, RISE-NN and RISE on a scenario.
    Paper {
        /// Output directory (created if missing).
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// Scenario file (default: the shipped paper scenario).
        #[arg(long)]
        scenario: Option<PathBuf>,
        /// Skip the figures.
        #[arg(long)]
        no_figures: bool,
        #[command(flatten)]
        law: Law,
    },
    /// Run one controller on a scenario.
    Run {
        /// Scenario file (TOML), or the name of a shipped scenario (`hydro_sim::scenario::SHIPPED`: paper, heavy, excavator).
        #[arg(long)]
        scenario: String,
        /// Controller, a law of `hydro_sim::laws::LAWS`: ppf-rise-nn, rise-nn, rise (the hydraulic arm) or computed-torque (the scenario's arm on ideal joint torques).
        #[arg(long, default_value = "ppf-rise-nn", value_parser = parse_law)]
        controller: &'static Entry,
        /// Output directory (created if missing).
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// Integrate adaptively (Dormand–Prince 5(4)) with this relative tolerance instead of RK4.
        #[arg(long)]
        adaptive_rtol: Option<f64>,
        #[command(flatten)]
        law: Law,
    },
    /// Check the Theorem's conditions (Λ of (58), step-1 margin, (51)–(52), Remark 1) for a scenario's gains.
    CheckGains {
        /// Scenario file (TOML), or the name of a shipped scenario (`hydro_sim::scenario::SHIPPED`: paper, heavy, excavator).
        #[arg(long)]
        scenario: String,
        /// Envelope margin m: ρ over λ within m of the bounds (0 < m < 1).
        #[arg(long, default_value_t = 0.05)]
        margin: f64,
        /// Skip the simulations (the α̇2-error part of (52), the run with the suggested gains).
        #[arg(long)]
        no_simulate: bool,
        /// Print the report as JSON.
        #[arg(long)]
        json: bool,
        /// The acceleration estimate inside α̇2, overriding the scenario's `acceleration`: nominal, desired, nominal-network, observer or oracle (simulation only; `measured` in a scenario file).
        #[arg(long, value_parser = parse_estimator)]
        estimator: Option<&'static str>,
    },
    /// Run PPF-RISE-NN for hours of simulated time (no NaN, weights, RISE drift, envelope use over time).
    LongRun {
        /// Scenario: `paper`, `heavy`, `excavator` or a TOML file.
        #[arg(long, default_value = "paper")]
        scenario: String,
        /// Simulated hours.
        #[arg(long, default_value_t = 1.0)]
        hours: f64,
        /// Statistics window (s); 20π s is two periods of the shipped 2-DOF scenarios' trajectory and disturbances.
        #[arg(long, default_value_t = 20.0 * std::f64::consts::PI)]
        window_s: f64,
        /// Also write the report as JSON to this file.
        #[arg(long)]
        json: Option<PathBuf>,
        #[command(flatten)]
        law: Law,
    },
    /// The fault table: standard sensor, valve and torque faults at several fault times, with recovery.
    Faults {
        /// Scenario: `paper`, `heavy`, `excavator` or a TOML file.
        #[arg(long, default_value = "paper")]
        scenario: String,
        /// Fault times, evenly spread over [4 s, 13.7 s].
        #[arg(long, default_value_t = 14)]
        times: usize,
        /// Worker threads.
        #[arg(long, default_value_t = 2)]
        threads: usize,
        /// Also write the report as JSON to this file.
        #[arg(long)]
        json: Option<PathBuf>,
        #[command(flatten)]
        law: Law,
    },
    /// Adversarial cases (βe, supply, valve gain, measurement delay, payload) under which the envelope is lost for good: how each loss ends.
    Adversarial {
        /// Scenario: `paper`, `heavy`, `excavator` or a TOML file.
        #[arg(long, default_value = "paper")]
        scenario: String,
        /// Worker threads.
        #[arg(long, default_value_t = 2)]
        threads: usize,
        /// Also write the report as JSON to this file.
        #[arg(long)]
        json: Option<PathBuf>,
        #[command(flatten)]
        law: Law,
    },
    /// Monte-Carlo robustness study: sensor noise, Ts, ±mismatch of the true plant, in parallel.
    Study {
        /// Scenario: `paper`, `heavy`, `excavator` or a TOML file.
        #[arg(long, default_value = "paper")]
        scenario: String,
        /// Number of runs.
        #[arg(long, default_value_t = 200)]
        runs: usize,
        /// Base seed (run k uses seed + k).
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Controller sample period (s).
        #[arg(long, default_value_t = 1e-3)]
        ts_s: f64,
        /// Plant RK4 steps per sample.
        #[arg(long, default_value_t = 10)]
        substeps: u32,
        /// Duration of each run (s).
        #[arg(long, default_value_t = 20.0)]
        duration_s: f64,
        /// Relative mismatch of masses, payload, βe and valve gains (uniform ±).
        #[arg(long, default_value_t = 0.4)]
        mismatch: f64,
        /// Joint-angle quantisation (counts per revolution; 0 for none).
        #[arg(long, default_value_t = 65536.0)]
        counts_per_rev: f64,
        /// Pressure noise RMS (MPa).
        #[arg(long, default_value_t = 0.05)]
        pressure_noise_mpa: f64,
        /// Worker threads.
        #[arg(long, default_value_t = 2)]
        threads: usize,
        /// Also run every plant with the clamp alone and compare per run.
        #[arg(long)]
        compare_clamp: bool,
        /// Also write the report (every run) as JSON to this file.
        #[arg(long)]
        json: Option<PathBuf>,
        #[command(flatten)]
        law: Law,
        /// Replay run K alone (the same plant and sensors as in the study) and write its time series to `--csv` (and, with `--compare-clamp`, the clamp alone's next to it as `<stem>.clamp.csv`).
        #[arg(long, value_name = "K", requires = "csv")]
        replay: Option<usize>,
        /// The replayed run's recording (CSV, one row per `--record-every` samples).
        #[arg(long, requires = "replay")]
        csv: Option<PathBuf>,
        /// Record every n-th sample of the replay.
        #[arg(long, default_value_t = 1)]
        record_every: u32,
    },
}

/// Prints a warning to stderr when the scenario's gains fail the Theorem's
/// conditions (never an error: the conditions are sufficient, not necessary).
fn warn_gains(scenario: &Scenario) {
    // Without the simulations first: when that already fails (52) on τ2
    // alone, the α̇2-error estimate cannot change the verdict.
    let quick = CheckOptions {
        simulate: false,
        ..CheckOptions::default()
    };
    let report = check_scenario(scenario, &quick).and_then(|r| {
        if r.condition_52.iter().all(|c| c.holds) {
            check_scenario(scenario, &CheckOptions::default())
        } else {
            Ok(r)
        }
    });
    if let Ok(report) = report {
        let failures = report.failures();
        if !failures.is_empty() {
            eprintln!(
                "hydro: warning: the gains of `{}` do not satisfy the Theorem's conditions (details: hydro check-gains):",
                scenario.name()
            );
            for f in failures {
                eprintln!("  - {f}");
            }
        }
    }
}

fn parse_law(s: &str) -> Result<&'static Entry, String> {
    laws::get(s).ok_or_else(|| laws::unknown(s))
}

/// Refuses the hydraulic arm's options for a law on another plant.
fn check_law_options(controller: &Entry, law: Law) -> Result<(), String> {
    if controller.plant != PlantKind::HydraulicArm
        && (law.estimator.is_some() || law.clamp_alone || law.plant.is_some())
    {
        return Err(format!(
            "--estimator, --clamp-alone and --plant configure the hydraulic arm's laws; `{}` drives the {} plant",
            controller.name,
            controller.plant.name()
        ));
    }
    Ok(())
}

fn parse_estimator(s: &str) -> Result<&'static str, String> {
    ESTIMATORS.iter().copied().find(|&n| n == s).ok_or_else(|| {
        let (last, rest) = ESTIMATORS.split_last().unwrap_or((&"", &[]));
        format!(
            "unknown estimator `{s}`: expected {} or {last}",
            rest.join(", ")
        )
    })
}

/// [`load`] with `law`'s estimator, then the clamp alone if asked for.
fn load_with(name: &str, law: Law) -> Result<Scenario, String> {
    let mut s = load(name, law.estimator)?;
    if law.clamp_alone {
        s.set_clamp_alone();
    }
    if let Some(model) = law.plant {
        s.set_plant_model(model);
    }
    Ok(s)
}

/// The shipped scenario `name` or the file at that path, with the
/// estimator overridden when `estimator` is given.
fn load(name: &str, estimator: Option<&'static str>) -> Result<Scenario, String> {
    let mut s = match Scenario::shipped(name) {
        Some(s) => s,
        None => Scenario::from_file(Path::new(name)).map_err(|e| e.to_string())?,
    };
    if let Some(kind) = estimator {
        s.set_estimator(kind).map_err(|e| e.to_string())?;
    }
    Ok(s)
}

/// Fails early (before a long run) when `path` cannot be written.
fn check_writable(path: &Path) -> Result<(), String> {
    std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map(|_| ())
        .map_err(|e| format!("{}: {e}", path.display()))
}

/// Fails early (before a run) when `dir` cannot be created or written: the
/// directory is created, and a probe file written and removed.
fn check_out_dir(dir: &Path) -> Result<(), String> {
    let at = |e: std::io::Error| format!("--out {}: {e}", dir.display());
    std::fs::create_dir_all(dir).map_err(at)?;
    let probe = dir.join(".hydro-write-check");
    std::fs::write(&probe, b"").map_err(at)?;
    std::fs::remove_file(&probe).map_err(at)
}

fn write(path: &Path, text: &str) -> Result<(), String> {
    std::fs::write(path, text).map_err(|e| format!("{}: {e}", path.display()))
}

/// Pretty JSON of a report or metrics document, its error as a message.
macro_rules! to_json {
    ($value:expr) => {
        serde_json::to_string_pretty($value).map_err(|e| e.to_string())
    };
}

/// Prints a report's text table and, when asked for, writes its JSON
/// (`json_text` is called only then).
fn publish(
    text: &str,
    json: Option<&Path>,
    json_text: impl FnOnce() -> Result<String, String>,
) -> Result<(), String> {
    print!("{text}");
    if let Some(path) = json {
        write(path, &json_text()?)?;
    }
    Ok(())
}

/// Says on stderr which plant runs (a scenario without `[physics]` gets
/// the physical one).
fn note_plant(scenario: &Scenario) {
    let plant = match scenario.plant_model() {
        PlantModel::Physical => "physical (cavitation floor, relief valves, end stops; --plant ideal for the paper's (8))",
        PlantModel::Ideal => "ideal (the paper's (8); the physical limits are detected, not enforced)",
    };
    eprintln!("hydro: plant: {plant}");
}

/// A run as the table and the outputs show it: its controller's name and
/// its output.
type Shown<'a> = (&'a str, &'a RunOutput);

fn print_table(runs: &[Shown<'_>]) {
    // 12 wide (the paper's names), wider for a longer name.
    let w = runs.iter().map(|(name, _)| name.len()).fold(12, usize::max);
    println!(
        "{:<w$} {:>5} {:>11} {:>11} {:>11} {:>9} {:>10} {:>8} {:>8}",
        "controller",
        "joint",
        "max|e|",
        "late max|e|",
        "late RMS e",
        "env. use",
        "first out",
        "max|u|",
        "sat. s"
    );
    for (name, output) in runs {
        for (j, m) in output.metrics.iter().enumerate() {
            let first = m
                .first_violation_s
                .map_or_else(|| "kept".to_string(), |t| format!("{t:.3} s"));
            println!(
                "{:<w$} {:>5} {:>11.4e} {:>11.4e} {:>11.4e} {:>9.3} {:>10} {:>8.3} {:>8.4}",
                name,
                j + 1,
                m.max_abs_e,
                m.max_abs_e_late,
                m.rms_e_late,
                m.max_envelope_use,
                first,
                m.max_abs_u,
                m.saturated_s
            );
        }
    }
    // A run at a physical limit is never shown as simply fine.
    for (name, output) in runs {
        for (j, m) in output.metrics.iter().enumerate() {
            if m.at_limits() {
                println!(
                    "{} joint {}: at a physical limit: {:.4} s at the cavitation floor, {:.4} s at relief, {:.4} s on an end stop (deepest {:.3e}), {:.4} s outside the joint range",
                    name,
                    j + 1,
                    m.cavitation_s,
                    m.relief_s,
                    m.end_stop_s,
                    m.max_penetration,
                    m.outside_range_s
                );
            }
        }
    }
}

/// Writes `metrics.json` (the document `json`), one CSV per run and, if
/// asked for, the paper's figures into `out`.
fn write_outputs(
    out: &Path,
    json: &serde_json::Value,
    runs: &[Shown<'_>],
    figures: bool,
) -> Result<(), String> {
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    write(&out.join("metrics.json"), &to_json!(json)?)?;
    for (name, output) in runs {
        write(&out.join(format!("{name}.csv")), &output.recording.to_csv())?;
    }
    if figures {
        let pairs: Vec<(&str, &hydro::sim::record::Recording)> = runs
            .iter()
            .map(|(name, output)| (*name, &output.recording))
            .collect();
        hydro::sim::plot::write_paper_figures(out, &pairs).map_err(|e| format!("figures: {e}"))?;
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result: Result<(), String> = match cli.command {
        Command::Paper {
            out,
            scenario,
            no_figures,
            law,
        } => (|| {
            let scenario = match scenario {
                Some(p) => load_with(&p.to_string_lossy(), law)?,
                None => load_with("paper", law)?,
            };
            check_out_dir(&out)?;
            warn_gains(&scenario);
            note_plant(&scenario);
            let start = Instant::now();
            let runs =
                study::compare(&scenario, &Variant::ALL, Method::Rk4).map_err(|e| e.to_string())?;
            let shown: Vec<Shown<'_>> =
                runs.iter().map(|r| (r.variant.name(), &r.output)).collect();
            print_table(&shown);
            let json = study::metrics_json(&scenario, &runs);
            write_outputs(&out, &json, &shown, !no_figures)?;
            eprintln!(
                "wrote {} ({:.2} s)",
                out.display(),
                start.elapsed().as_secs_f64()
            );
            Ok(())
        })(),
        Command::Run {
            scenario,
            controller,
            out,
            adaptive_rtol,
            law,
        } => (|| {
            if let Some(rtol) = adaptive_rtol {
                hydro::sim::limits::check_rtol("--adaptive-rtol", rtol)
                    .map_err(|e| format!("--adaptive-rtol: {}", e.reason))?;
            }
            check_law_options(controller, law)?;
            let scenario = load_with(&scenario, law)?;
            check_out_dir(&out)?;
            if controller.plant == PlantKind::HydraulicArm {
                warn_gains(&scenario);
                note_plant(&scenario);
            } else {
                eprintln!(
                    "hydro: plant: {} (the scenario's arm on ideal joint torques, no hydraulics; u in {})",
                    controller.plant.name(),
                    controller.plant.input_unit()
                );
            }
            let method = adaptive_rtol.map_or(Method::Rk4, |rtol| Method::DormandPrince { rtol });
            let tty = std::io::stderr().is_terminal();
            let mut last = -1i64;
            let mut progress = |f: f64| {
                let pct = (f * 100.0) as i64;
                if tty && pct / 5 != last / 5 {
                    last = pct;
                    eprint!("\r{} {:>3} %", controller.name, pct);
                }
                std::ops::ControlFlow::Continue(())
            };
            let run = controller.simulate(&scenario, method, Some(&mut progress));
            if tty {
                eprintln!();
            }
            let run = run.map_err(|e| e.to_string())?;
            let shown = [(controller.name, &run.output)];
            print_table(&shown);
            write_outputs(&out, &run.metrics_json(&scenario), &shown, false)?;
            Ok(())
        })(),
        Command::CheckGains {
            scenario,
            margin,
            no_simulate,
            json,
            estimator,
        } => (|| {
            let scenario = load(&scenario, estimator)?;
            let opts = CheckOptions {
                envelope_margin: margin,
                simulate: !no_simulate,
                ..CheckOptions::default()
            };
            let report = check_scenario(&scenario, &opts).map_err(|e| e.to_string())?;
            if json {
                println!("{}", to_json!(&report)?);
            } else {
                print!("{}", report.to_text());
            }
            Ok(())
        })(),
        Command::LongRun {
            scenario,
            hours,
            window_s,
            json,
            law,
        } => (|| {
            let scenario = load_with(&scenario, law)?;
            if let Some(path) = &json {
                check_writable(path)?;
            }
            note_plant(&scenario);
            let tty = std::io::stderr().is_terminal();
            let mut last = -1i64;
            let mut progress = |f: f64| {
                let pct = (f * 100.0) as i64;
                if tty && pct != last {
                    last = pct;
                    eprint!("\rlong run {pct:>3} %");
                }
                std::ops::ControlFlow::Continue(())
            };
            let report =
                robustness::long_run(&scenario, hours * 3600.0, window_s, Some(&mut progress))
                    .map_err(|e| e.to_string())?;
            if tty {
                eprintln!();
            }
            publish(&report.to_text(), json.as_deref(), || to_json!(&report))?;
            if report.finite {
                Ok(())
            } else {
                Err("the plant state became non-finite".to_string())
            }
        })(),
        Command::Adversarial {
            scenario,
            threads,
            json,
            law,
        } => (|| {
            let scenario = load_with(&scenario, law)?;
            note_plant(&scenario);
            if let Some(path) = &json {
                check_writable(path)?;
            }
            let report = hydro::sim::adversarial::adversarial(&scenario, threads)
                .map_err(|e| e.to_string())?;
            publish(&report.to_text(), json.as_deref(), || to_json!(&report))?;
            Ok(())
        })(),
        Command::Faults {
            scenario,
            times,
            threads,
            json,
            law,
        } => (|| {
            let scenario = load_with(&scenario, law)?;
            note_plant(&scenario);
            if let Some(path) = &json {
                check_writable(path)?;
            }
            let report = hydro::sim::faults::fault_table(&scenario, times, threads)
                .map_err(|e| e.to_string())?;
            publish(&report.to_text(), json.as_deref(), || to_json!(&report))?;
            Ok(())
        })(),
        Command::Study {
            scenario,
            runs,
            seed,
            ts_s,
            substeps,
            duration_s,
            mismatch,
            counts_per_rev,
            pressure_noise_mpa,
            threads,
            compare_clamp,
            json,
            law,
            replay,
            csv,
            record_every,
        } => (|| {
            let scenario = load_with(&scenario, law)?;
            if let Some(path) = &json {
                check_writable(path)?;
            }
            note_plant(&scenario);
            let q_step_rad = hydro::sim::limits::q_step_from_counts(counts_per_rev)
                .map_err(|e| format!("--counts-per-rev {}", e.reason))?;
            let cfg = McConfig {
                runs,
                seed,
                ts_s,
                substeps,
                duration_s,
                mismatch,
                q_step_rad,
                p_sigma_pa: pressure_noise_mpa * 1e6,
                threads,
                compare_clamp,
            };
            if let (Some(index), Some(path)) = (replay, csv) {
                check_writable(&path)?;
                let (run, rec, clamp_rec) =
                    robustness::monte_carlo_replay_scenario(&scenario, &cfg, index, record_every)
                        .map_err(|e| e.to_string())?;
                write(&path, &rec.to_csv())?;
                if let Some(c) = clamp_rec {
                    write(&path.with_extension("clamp.csv"), &c.to_csv())?;
                }
                println!("{}", to_json!(&run)?);
                return Ok(());
            }
            let tty = std::io::stderr().is_terminal();
            let progress = move |done: usize, total: usize| {
                if tty {
                    eprint!("\rrun {done}/{total}");
                }
            };
            let report = robustness::monte_carlo(&scenario, &cfg, Some(&progress))
                .map_err(|e| e.to_string())?;
            if tty {
                eprintln!();
            }
            publish(&report.to_text(), json.as_deref(), || to_json!(&report))?;
            Ok(())
        })(),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("hydro: {e}");
            ExitCode::FAILURE
        }
    }
}
