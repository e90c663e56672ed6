//! A plugin crate's binary gets the whole CLI: this test binary is one (it links the example's
//! `gated-concat` plugin and, when asked through the environment, runs `mmrl::cli::main`), and
//! it drives itself as a user would: `list` shows the plugin, `check` passes it, and a tiny study
//! with it trains with `run --jobs 2` (whose children re-invoke this same executable), reports
//! and shows its status.
//!
//! `harness = false` (Cargo.toml): `main` below is the whole test.

#[path = "../examples/custom_fusion/gated_concat.rs"]
mod gated_concat;

use std::process::{Command, ExitCode};

/// Set in the children: run as the plugin crate's `mmrl`.
const AS_CLI: &str = "MMRL_CUSTOM_PLUGIN_TEST_AS_CLI";

fn main() -> ExitCode {
    if std::env::var_os(AS_CLI).is_some() {
        return mmrl::cli::main();
    }
    the_plugin_binary_lists_checks_trains_and_reports();
    println!("custom_plugin: ok");
    ExitCode::SUCCESS
}

fn cli(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(std::env::current_exe().unwrap())
        .args(args)
        .env(AS_CLI, "1")
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    (out.status.success(), String::from_utf8_lossy(&out.stdout).into(), String::from_utf8_lossy(&out.stderr).into())
}

fn the_plugin_binary_lists_checks_trains_and_reports() {
    let (ok, stdout, err) = cli(&["list"]);
    assert!(ok, "{err}");
    let line = stdout.lines().find(|l| l.trim_start().starts_with("gated-concat")).expect("list shows the plugin");
    assert!(line.contains("learnable sigmoid gate"), "{line}");
    assert!(stdout.contains("transfuser"), "the built-in plugins are there too");

    let (ok, stdout, err) = cli(&["check", "gated-concat"]);
    assert!(ok && stdout.contains("passes the compliance suite"), "{stdout}{err}");

    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().display().to_string();
    let study = "examples/custom_fusion/gated.toml";
    let (ok, stdout, err) = cli(&["validate", study]);
    assert!(ok && stdout.contains("variant gated") && stdout.contains("fusion gated-concat"), "{stdout}{err}");
    let (ok, _, err) = cli(&["run", study, "--jobs", "2", "--out", &out]);
    assert!(ok, "{err}");
    for variant in ["gated", "concat"] {
        let summary = dir.path().join(format!("gated/{variant}/default/seed-0/summary.json"));
        assert!(summary.is_file(), "{} missing; {err}", summary.display());
    }
    let report = std::fs::read_to_string(dir.path().join("gated/report.md")).unwrap();
    assert!(report.contains("gated") && report.contains("concat"), "{report}");
    let (ok, stdout, err) = cli(&["status", study, "--out", &out]);
    assert!(ok && stdout.contains("2 run(s): 2 done"), "{stdout}{err}");
}
