//! The law registry (`hydro_sim::laws::LAWS`) through the CLI: `hydro run
//! --controller NAME` runs any of its laws, computed torque on the torque
//! arm included, and its errors list the registry's names.

use hydro::sim::laws;
use hydro::sim::record::Recording;
use hydro::sim::run::Method;
use hydro::sim::scenario::Scenario;
use std::process::Command;

fn hydro(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_hydro"))
        .args(args)
        .output()
        .expect("the hydro binary");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn tmp(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("hydro-laws-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// `hydro run --scenario paper --controller computed-torque --out OUT EXTRA…`.
fn run_computed_torque(out: &std::path::Path, extra: &[&str]) -> (bool, String) {
    let out = out.to_str().unwrap();
    let mut args = vec![
        "run",
        "--scenario",
        "paper",
        "--controller",
        "computed-torque",
        "--out",
        out,
    ];
    args.extend_from_slice(extra);
    hydro(&args)
}

#[test]
fn hydro_run_computed_torque_writes_the_registry_run() {
    let out = tmp("ct");
    let (ok, err) = run_computed_torque(&out, &[]);
    assert!(ok, "{err}");
    assert!(err.contains("torque-arm"), "{err}");
    let mut files: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    files.sort();
    assert_eq!(files, ["computed-torque.csv", "metrics.json"]);
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(doc["plant"], "torque-arm");
    assert_eq!(doc["scenario"], Scenario::paper().name());
    assert_eq!(
        doc["controllers"]["computed-torque"]["joints"]
            .as_array()
            .unwrap()
            .len(),
        2
    );
    // The CSV is the registry entry's run, bit for bit (the CSV round trip
    // is exact): the torque arm (no chambers), torques within ±1e5 N·m.
    let csv =
        Recording::from_csv(&std::fs::read_to_string(out.join("computed-torque.csv")).unwrap())
            .unwrap();
    let law = laws::get("computed-torque").unwrap();
    let run = law.simulate(&Scenario::paper(), Method::Rk4, None).unwrap();
    assert_eq!(csv, run.output.recording);
    assert!(csv["p1"].iter().chain(&csv["p2"]).all(|&p| p == 0.0));
    let max_u = csv["u"].iter().fold(0.0f64, |m, u| m.max(u.abs()));
    assert!(max_u > 1.0 && max_u <= 1e5, "{max_u}");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn an_unknown_controller_lists_the_registry() {
    let (ok, err) = hydro(&["run", "--scenario", "paper", "--controller", "pid"]);
    assert!(!ok);
    assert!(
        err.contains(&format!("expected one of {}", laws::NAMES.join(", "))),
        "{err}"
    );
    assert!(err.contains("computed-torque"), "{err}");
}

#[test]
fn the_hydraulic_options_are_refused_for_the_torque_arm() {
    for opt in [
        &["--plant", "ideal"][..],
        &["--clamp-alone"],
        &["--estimator", "desired"],
    ] {
        let out = tmp("refused");
        let (ok, err) = run_computed_torque(&out, opt);
        assert!(!ok, "{opt:?}");
        assert!(
            err.contains("drives the torque-arm plant"),
            "{opt:?}: {err}"
        );
        assert!(!out.exists(), "{opt:?}: nothing is written");
    }
}
