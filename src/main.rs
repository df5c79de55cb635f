//! `hydro`: the command-line program.
//!
//! - `hydro paper --out DIR`: the paper's three-controller comparison on the
//!   paper scenario (in parallel): metrics table, `metrics.json`, one CSV per
//!   controller and the figures (SVG) of Figs. 3–9, all directly in DIR.
//! - `hydro run --scenario FILE --controller NAME --out DIR`: one controller.

use clap::{Parser, Subcommand};
use hydro::core::Variant;
use hydro::sim::run::Method;
use hydro::sim::scenario::Scenario;
use hydro::sim::study::{self, ControllerRun};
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
    },
    /// Run one controller on a scenario.
    Run {
        /// Scenario file (TOML); `paper`, `heavy` and `excavator` name the shipped ones.
        #[arg(long)]
        scenario: String,
        /// Controller: ppf-rise-nn, rise-nn or rise.
        #[arg(long, default_value = "ppf-rise-nn", value_parser = parse_variant)]
        controller: Variant,
        /// Output directory (created if missing).
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// Integrate adaptively (Dormand–Prince 5(4)) with this relative tolerance instead of RK4.
        #[arg(long)]
        adaptive_rtol: Option<f64>,
    },
}

fn parse_variant(s: &str) -> Result<Variant, String> {
    Variant::from_name(s)
        .ok_or_else(|| format!("unknown controller `{s}`: expected ppf-rise-nn, rise-nn or rise"))
}

fn load(name: &str) -> Result<Scenario, String> {
    match name {
        "paper" => Ok(Scenario::paper()),
        "heavy" => Ok(Scenario::heavy()),
        "excavator" => Ok(Scenario::excavator()),
        path => Scenario::from_file(Path::new(path)).map_err(|e| e.to_string()),
    }
}

fn write(path: &Path, text: &str) -> Result<(), String> {
    std::fs::write(path, text).map_err(|e| format!("{}: {e}", path.display()))
}

fn print_table(runs: &[ControllerRun]) {
    println!(
        "{:<12} {:>5} {:>11} {:>11} {:>11} {:>9} {:>10} {:>8} {:>8}",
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
    for r in runs {
        for (j, m) in r.output.metrics.iter().enumerate() {
            let first = m
                .first_violation_s
                .map_or_else(|| "kept".to_string(), |t| format!("{t:.3} s"));
            println!(
                "{:<12} {:>5} {:>11.4e} {:>11.4e} {:>11.4e} {:>9.3} {:>10} {:>8.3} {:>8.4}",
                r.variant.name(),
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
}

fn write_outputs(
    out: &Path,
    scenario: &Scenario,
    runs: &[ControllerRun],
    figures: bool,
) -> Result<(), String> {
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let json = study::metrics_json(scenario, runs);
    write(
        &out.join("metrics.json"),
        &serde_json::to_string_pretty(&json).map_err(|e| e.to_string())?,
    )?;
    for r in runs {
        write(
            &out.join(format!("{}.csv", r.variant.name())),
            &r.output.recording.to_csv(),
        )?;
    }
    if figures {
        let pairs: Vec<(&str, &hydro::sim::record::Recording)> = runs
            .iter()
            .map(|r| (r.variant.name(), &r.output.recording))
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
        } => (|| {
            let scenario = match scenario {
                Some(p) => load(&p.to_string_lossy())?,
                None => Scenario::paper(),
            };
            let start = Instant::now();
            let runs =
                study::compare(&scenario, &Variant::ALL, Method::Rk4).map_err(|e| e.to_string())?;
            print_table(&runs);
            write_outputs(&out, &scenario, &runs, !no_figures)?;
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
        } => (|| {
            let scenario = load(&scenario)?;
            let method = adaptive_rtol.map_or(Method::Rk4, |rtol| Method::DormandPrince { rtol });
            let tty = std::io::stderr().is_terminal();
            let mut last = -1i64;
            let mut progress = |f: f64| {
                let pct = (f * 100.0) as i64;
                if tty && pct / 5 != last / 5 {
                    last = pct;
                    eprint!("\r{} {:>3} %", controller.name(), pct);
                }
            };
            let run = study::run_scenario(&scenario, controller, method, Some(&mut progress));
            if tty {
                eprintln!();
            }
            let run = run.map_err(|e| e.to_string())?;
            let runs = [run];
            print_table(&runs);
            write_outputs(&out, &scenario, &runs, false)?;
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
