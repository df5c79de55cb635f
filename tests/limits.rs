//! Resource limits (issue 13, item 3; `docs/limits.md`): one test per case,
//! named after it. Each input used to crash, hang or be accepted silently
//! (the old behaviour is in the comment of each test); now it runs or is
//! refused before any work starts, with an error that says how to fix it.

use hydro::core::Variant;
use hydro::sim::limits;
use hydro::sim::robustness::{long_run, monte_carlo, monte_carlo_replay_scenario, McConfig};
use hydro::sim::run::{Method, SimError};
use hydro::sim::scenario::{Config, Scenario, ScenarioError};
use hydro::sim::study::{run_scenario, StudyError};
use std::ops::ControlFlow;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

/// The paper scenario after `edit`, validated: its error.
fn refused(edit: impl FnOnce(&mut Scenario)) -> ScenarioError {
    let mut s = Scenario::paper();
    edit(&mut s);
    s.validate().expect_err("accepted")
}

/// The tables of a two-joint scenario.
fn c2(s: &mut Scenario) -> &mut Config<2> {
    s.config_mut::<2>().expect("a two-joint scenario")
}

/// The paper scenario with one line of its TOML replaced.
fn paper_with(from: &str, to: &str) -> Result<Scenario, ScenarioError> {
    let text = hydro::sim::scenario::PAPER_TOML;
    assert!(text.contains(from), "no `{from}` in the paper scenario");
    let s = Scenario::from_toml_str(&text.replacen(from, to, 1))?;
    s.validate()?;
    Ok(s)
}

/// Runs the CLI with `args` (with a time limit: a hang fails the test).
fn hydro(args: &[&str]) -> (bool, String, String, Duration) {
    let start = Instant::now();
    let mut child = Command::new(env!("CARGO_BIN_EXE_hydro"))
        .args(args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("the hydro binary");
    while child.try_wait().expect("wait").is_none() {
        if start.elapsed() > Duration::from_secs(60) {
            let _ = child.kill();
            panic!("hydro {args:?} did not finish in 60 s");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let out = child.wait_with_output().expect("output");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
        start.elapsed(),
    )
}

fn tmp(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("hydro-limits-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

// ---- crashes and hangs ----

#[test]
fn duration_1e6_with_record_every_1_is_refused_naming_the_record_every_that_fits() {
    // Old: "memory allocation of 80000000008 bytes failed", abort (rc 134).
    let e = refused(|s| {
        s.sim_mut().duration_s = 1e6;
        s.sim_mut().record_every = 1;
    });
    assert_eq!(e.field, "sim.record_every", "{e}");
    assert!(e.reason.contains("256 MiB"), "{e}");
    let need: u32 = e
        .reason
        .rsplit("at least ")
        .next()
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no record_every in `{e}`"));
    // The suggested record_every fits, one less does not.
    let mut s = Scenario::paper();
    s.sim_mut().duration_s = 1e6;
    s.sim_mut().record_every = need;
    s.validate().expect("the suggested record_every fits");
    s.sim_mut().record_every = need - 1;
    assert_eq!(s.validate().unwrap_err().field, "sim.record_every");
}

#[test]
fn long_run_hours_1e12_is_refused() {
    // Old: abort allocating 5.7e13 windows.
    let e = long_run(
        &Scenario::paper(),
        1e12 * 3600.0,
        20.0 * std::f64::consts::PI,
        None,
    )
    .unwrap_err();
    assert_eq!(e.field, "long_run.window_s", "{e}");
    let (ok, _, err, _) = hydro(&["long-run", "--hours", "1e12"]);
    assert!(
        !ok && err.contains("more than the limit of 100000"),
        "{err}"
    );
    // With windows that fit, the plant-step limit still refuses it.
    let e = long_run(&Scenario::paper(), 1e12 * 3600.0, 1e12, None).unwrap_err();
    assert_eq!(e.field, "long_run.duration_s", "{e}");
    assert!(e.reason.contains("plant steps"), "{e}");
}

#[test]
fn long_run_hours_1e_3_window_s_1e_9_is_refused() {
    // Old: abort allocating 3.6e9 windows.
    let e = long_run(&Scenario::paper(), 3.6, 1e-9, None).unwrap_err();
    assert_eq!(e.field, "long_run.window_s");
    assert!(e.reason.contains("at least one sample"), "{e}");
    let (ok, _, err, _) = hydro(&["long-run", "--hours", "1e-3", "--window-s", "1e-9"]);
    assert!(!ok && err.contains("long_run.window_s"), "{err}");
}

#[test]
fn study_ts_s_1e_300_is_refused() {
    // Old: at the time of the issue an abort; at the base of this branch
    // refused by the scenario's sample count (20 s of the scenario), while
    // `--ts-s 1e-8 --duration-s 1e9` (the study's own duration) aborted
    // allocating its recording.
    for (ts, duration) in [(1e-300, 20.0), (1e-8, 1e9)] {
        let cfg = McConfig {
            ts_s: ts,
            duration_s: duration,
            runs: 1,
            ..McConfig::default()
        };
        let e = monte_carlo(&Scenario::paper(), &cfg, None).unwrap_err();
        assert_eq!(e.field, "study.ts_s", "{e}");
        assert!(e.reason.contains("plant steps"), "{e}");
        assert!(!e.reason.contains("0.0000000"), "numbers are short: {e}");
    }
    let (ok, _, err, _) = hydro(&["study", "--ts-s", "1e-8", "--duration-s", "1e9"]);
    assert!(!ok && err.contains("study.ts_s"), "{err}");
}

#[test]
fn substeps_4294967295_is_refused() {
    // Old: accepted, then the run hung (8.6e14 RK4 steps).
    let e = refused(|s| s.sim_mut().substeps = u32::MAX);
    assert_eq!(e.field, "sim.substeps");
    assert!(e.reason.contains("10000"), "{e}");
    let e = refused(|s| s.sim_mut().substeps = limits::MAX_SUBSTEPS + 1);
    assert_eq!(e.field, "sim.substeps");
    // The total: many samples times many sub-steps.
    let e = refused(|s| {
        s.sim_mut().substeps = 10_000;
        s.sim_mut().duration_s = 1000.0;
        s.sim_mut().record_every = 1000;
    });
    assert_eq!(e.field, "sim.ts_s", "{e}");
    assert!(e.reason.contains("plant steps"), "{e}");
}

#[test]
fn dev_zero_as_a_scenario_file_is_refused() {
    // Old: read without limit (1 GB in 0.8 s, until the memory ran out).
    if !Path::new("/dev/zero").exists() {
        return;
    }
    let start = Instant::now();
    let e = Scenario::from_file(Path::new("/dev/zero")).unwrap_err();
    assert!(e.reason.contains("1048576 bytes"), "{e}");
    assert!(start.elapsed() < Duration::from_secs(5));
    let big = tmp("big.toml");
    let mut text = hydro::sim::scenario::PAPER_TOML.to_string();
    while text.len() <= limits::MAX_SCENARIO_FILE_BYTES as usize {
        text.push_str("# padding padding padding padding padding padding padding\n");
    }
    std::fs::write(&big, &text).unwrap();
    assert!(Scenario::from_file(&big)
        .unwrap_err()
        .reason
        .contains("limit"));
    // The same limit for TOML text (old: a 50 MB text with a 1e7-element
    // array took 6 s and 2.5 GB to parse, then failed validation).
    let e = Scenario::from_toml_str(&text).unwrap_err();
    assert_eq!(e.field, "(toml)");
    assert!(e.reason.contains("limit"), "{e}");
}

#[test]
fn out_naming_a_file_fails_before_the_run() {
    // Old: `hydro run --out FILE` ran the whole simulation, printed its
    // table, then failed with "File exists (os error 17)".
    let file = tmp("a-file");
    std::fs::write(&file, "").unwrap();
    let f = file.to_str().unwrap();
    for args in [
        vec!["run", "--scenario", "paper", "--out", f],
        vec!["paper", "--no-figures", "--out", f],
    ] {
        let (ok, out, err, _) = hydro(&args);
        assert!(!ok && err.contains("--out"), "{err}");
        assert!(out.is_empty(), "nothing ran: {out}");
    }
}

#[test]
fn bad_json_path_fails_before_the_run() {
    // Old: long-run and study ran to the end, printed the report, then
    // failed on the path.
    for args in [
        vec![
            "long-run",
            "--hours",
            "0.01",
            "--json",
            "/nonexistent-dir/x.json",
        ],
        vec![
            "study",
            "--runs",
            "2",
            "--duration-s",
            "1",
            "--json",
            "/nonexistent-dir/x.json",
        ],
    ] {
        let (ok, out, err, _) = hydro(&args);
        assert!(!ok && err.contains("/nonexistent-dir/x.json"), "{err}");
        assert!(out.is_empty(), "nothing ran: {out}");
    }
}

#[test]
fn run_interrupted_by_its_progress_callback_keeps_the_partial_run() {
    // Old: the callback could not stop a run (the Python bindings' Ctrl-C).
    let mut calls = 0;
    let mut progress = |_f: f64| {
        calls += 1;
        if calls == 3 {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    };
    let r = run_scenario(
        &Scenario::paper(),
        Variant::Rise,
        Method::Rk4,
        Some(&mut progress),
    );
    let Err(StudyError::Simulation(f)) = r else {
        panic!("not interrupted")
    };
    let SimError::Interrupted { t, step } = f.error else {
        panic!("{}", f.error)
    };
    assert!(t > 0.0 && step > 0 && t < 1.0, "t {t}, step {step}");
    let rec = &f.partial.recording;
    assert!(!rec.is_empty() && rec.t().last().copied() <= Some(t));
}

// ---- silently accepted ----

/// A one-run, 10 ms `hydro study` with `--counts-per-rev counts`.
fn study_with_counts(counts: &str) -> (bool, String, String, Duration) {
    hydro(&[
        "study",
        "--runs",
        "1",
        "--duration-s",
        "0.01",
        "--counts-per-rev",
        counts,
    ])
}

#[test]
fn counts_per_rev_nan_is_refused() {
    // Old: NaN > 0 is false, so the study ran without quantisation.
    assert!(limits::q_step_from_counts(f64::NAN).is_err());
    let (ok, out, err, _) = study_with_counts("nan");
    assert!(
        !ok && out.is_empty() && err.contains("--counts-per-rev"),
        "{err}"
    );
}

#[test]
fn counts_per_rev_1e_300_is_refused() {
    // Old: a step of 2π/1e-300 = inf rad; every angle read 0.
    assert!(limits::q_step_from_counts(1e-300).is_err());
    assert!(limits::q_step_from_counts(63.0).is_err());
    assert_eq!(limits::q_step_from_counts(0.0), Ok(0.0));
    assert_eq!(
        limits::q_step_from_counts(65536.0),
        Ok(std::f64::consts::TAU / 65536.0)
    );
    let (ok, _, err, _) = study_with_counts("1e-300");
    assert!(!ok && err.contains("1e-300"), "{err}");
    // And a q_step_rad given directly (the library's McConfig).
    let cfg = McConfig {
        q_step_rad: f64::INFINITY,
        ..McConfig::default()
    };
    assert_eq!(
        monte_carlo(&Scenario::paper(), &cfg, None)
            .unwrap_err()
            .field,
        "study.q_step_rad"
    );
}

#[test]
fn study_substeps_0_is_refused() {
    // Old: silently run with 1 sub-step.
    let cfg = McConfig {
        substeps: 0,
        runs: 1,
        duration_s: 0.01,
        ..McConfig::default()
    };
    let e = monte_carlo(&Scenario::paper(), &cfg, None).unwrap_err();
    assert_eq!(
        (e.field.as_str(), e.reason.as_str()),
        ("study.substeps", "must be at least 1")
    );
    let e = monte_carlo_replay_scenario(&Scenario::paper(), &cfg, 0, 1).unwrap_err();
    assert_eq!(e.field, "study.substeps");
}

#[test]
fn mass_kg_negative_zero_is_refused() {
    // Old: -0.0 passed `>= 0` (refused at the base only by the end-stop
    // check, with a message about `physics.stop_damping`).
    let e = paper_with("mass_kg = [8.0, 4.0]", "mass_kg = [-0.0, 4.0]").unwrap_err();
    assert_eq!(e.field, "arm.mass_kg[0]", "{e}");
    assert!(e.reason.contains("-0.0"), "{e}");
}

#[test]
fn nominal_factor_1e_6_is_refused() {
    // Old: ran 0.59 rad off (max |e| of joint 1) without a warning.
    let e = refused(|s| c2(s).nominal.factor = 1e-6);
    assert_eq!(e.field, "nominal.factor");
    assert!(e.reason.contains("[0.1, 10]"), "{e}");
}

#[test]
fn nominal_factor_100_is_refused() {
    // Old: ran (0.66 rad off, saturated); at the time of the issue it went
    // non-finite.
    assert_eq!(
        refused(|s| c2(s).nominal.factor = 100.0).field,
        "nominal.factor"
    );
    // The ends of the range are accepted.
    for f in [0.1, 10.0] {
        let mut s = Scenario::paper();
        c2(&mut s).nominal.factor = f;
        s.validate().unwrap_or_else(|e| panic!("factor {f}: {e}"));
    }
}

#[test]
fn kappa_1e9_is_refused() {
    // Old: accepted; the envelope collapsed at once and the run went 1 rad
    // off (joint 2 outside its range for 4.8 s).
    let e = refused(|s| c2(s).ppf.kappa = 1e9);
    assert_eq!(e.field, "sim.ts_s");
    assert!(e.reason.contains("ppf.kappa"), "{e}");
}

#[test]
fn restart_kappa_1e9_is_refused() {
    // Already refused at the base of this branch (the restart policy was
    // replaced by `ppf.edge`); kept so that it stays refused.
    let e = paper_with("kappa = 2.0", "kappa = 2.0\nrestart_kappa = 1e9").unwrap_err();
    assert_eq!(e.field, "ppf.restart_kappa");
}

#[test]
fn ts_0_5_s_is_refused() {
    // Old: went non-finite; at the base refused only by the end-stop check
    // of the physical plant (`physics.stop_stiffness`).
    let e = refused(|s| s.sim_mut().ts_s = 0.5);
    assert_eq!(e.field, "sim.ts_s", "{e}");
    assert!(
        e.reason.contains("gains.kr2") && e.reason.contains("0.01818"),
        "{e}"
    );
    // The bound is what the error says: just under it passes this rule.
    let e = refused(|s| {
        s.sim_mut().ts_s = 1.0 / 55.0 * 1.001;
        s.set_plant_model(hydro::sim::physics::PlantModel::Ideal);
    });
    assert_eq!(e.field, "sim.ts_s", "{e}");
}

#[test]
fn name_with_nul_is_refused() {
    // Old: printed raw (a NUL byte in the warning and the metrics).
    let e = refused(|s| c2(s).name = "evil\0name".into());
    assert_eq!(e.field, "name");
    assert!(e.reason.contains("U+0000"), "{e}");
    assert!(!e.to_string().contains('\0'), "the error escapes it");
}

#[test]
fn name_with_rtl_override_is_refused() {
    // Old: printed raw (U+202E reverses what a terminal shows after it).
    for c in ['\u{202E}', '\u{2066}', '\u{200F}', '\u{1b}', '\n'] {
        let e = refused(|s| c2(s).name = format!("paper{c}exe.toml"));
        assert_eq!(e.field, "name", "{c:?}");
        assert!(!e.to_string().contains(c));
    }
    assert_eq!(refused(|s| c2(s).name = String::new()).field, "name");
    assert_eq!(refused(|s| c2(s).name = "x".repeat(257)).field, "name");
    let mut s = Scenario::paper();
    c2(&mut s).name = "bras hydraulique 2 DDL — ε".into();
    s.validate().expect("ordinary Unicode is fine");
}

#[test]
fn name_with_zero_width_or_format_characters_is_refused() {
    // Old (review): "pa\u{200B}per" looked exactly like "paper" in every
    // table; soft hyphens, byte-order marks and tag characters too.
    for c in [
        '\u{200B}',
        '\u{200D}',
        '\u{00AD}',
        '\u{FEFF}',
        '\u{2028}',
        '\u{FFF9}',
        '\u{E0041}',
    ] {
        let e = refused(|s| c2(s).name = format!("pa{c}per"));
        assert_eq!(e.field, "name", "{c:?}");
    }
}

#[test]
fn study_runs_1e12_is_refused() {
    // Old (review): "memory allocation of 232000000000000 bytes failed",
    // signal 6 (the reports were reserved from the unchecked count); 0 runs
    // printed a table of inf and -inf.
    for runs in ["1000000000000", "0"] {
        let (ok, out, err, _) = hydro(&["study", "--runs", runs, "--duration-s", "0.01"]);
        assert!(
            !ok && out.is_empty() && err.contains("study.runs"),
            "{runs}: {err}"
        );
    }
}

#[test]
fn faults_times_1e9_is_refused() {
    // Old (review): 7.8 GB resident within 20 s building the job list.
    let (ok, out, err, elapsed) = hydro(&["faults", "--times", "1000000000"]);
    assert!(
        !ok && out.is_empty() && err.contains("faults.times"),
        "{err}"
    );
    assert!(elapsed < Duration::from_secs(30));
}

#[test]
fn threads_0_or_1e7_is_refused() {
    // Old (review): 0 silently became 1; 1e7 threads for 2 runs did not
    // finish in 60 s (every thread was spawned).
    for threads in ["0", "10000000"] {
        let (ok, _, err, _) = hydro(&[
            "study",
            "--runs",
            "2",
            "--duration-s",
            "0.01",
            "--threads",
            threads,
        ]);
        assert!(!ok && err.contains("study.threads"), "{threads}: {err}");
        let (ok, _, err, _) = hydro(&["faults", "--threads", threads]);
        assert!(!ok && err.contains("faults.threads"), "{threads}: {err}");
        let (ok, _, err, _) = hydro(&["adversarial", "--threads", threads]);
        assert!(
            !ok && err.contains("adversarial.threads"),
            "{threads}: {err}"
        );
    }
    assert_eq!(
        limits::workers("x", 64, 2),
        Ok(2),
        "never more workers than jobs"
    );
}

#[test]
fn adaptive_rtol_nan_or_0_is_refused() {
    // Old (review): NaN failed at run time as "step collapsed at t = 0", 0
    // and 1e300 ran.
    for rtol in ["nan", "0", "1e300", "1e-300"] {
        let (ok, out, err, _) = hydro(&["run", "--adaptive-rtol", rtol, "--out", "/nonexistent/x"]);
        assert!(
            !ok && out.is_empty() && err.contains("--adaptive-rtol"),
            "{rtol}: {err}"
        );
    }
    assert!(limits::check_rtol("r", 1e-8).is_ok());
}

#[test]
fn shipped_scenarios_are_within_every_limit() {
    for s in [Scenario::paper(), Scenario::heavy(), Scenario::excavator()] {
        s.validate().unwrap_or_else(|e| panic!("{}: {e}", s.name()));
    }
    // And the study's and long run's defaults.
    let cfg = McConfig::default();
    limits::check_run("study", cfg.ts_s, cfg.substeps, cfg.duration_s, u32::MAX, 2).unwrap();
}
