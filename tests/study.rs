//! `mmrl run`: matrix expansion, `--index` and `--only`, skipping finished runs, resuming, and
//! refusing a study directory written by another config.

use mmrl::config::parse_study;
use mmrl::experiment::study_runner::{at_index, filter};
use std::path::Path;
use std::process::Command;

fn mmrl(args: &[&str]) -> (bool, String) {
    let out =
        Command::new(env!("CARGO_BIN_EXE_mmrl")).args(args).current_dir(env!("CARGO_MANIFEST_DIR")).output().unwrap();
    (out.status.success(), String::from_utf8_lossy(&out.stderr).into())
}

#[test]
fn matrix_expansion_index_and_filters() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/examples/synthetic.toml")).unwrap();
    let study = parse_study(Path::new("synthetic.toml"), &text).unwrap();
    let m = study.matrix();
    assert_eq!(m.len(), 3 * 2);
    let names: Vec<String> = m.iter().map(|r| format!("{}/{}/{}", r.variant, r.condition, r.seed)).collect();
    assert_eq!(names[0], "GVE/default/0");
    assert_eq!(names[3], "GVE-sac-ae/default/1");
    assert!(m.iter().enumerate().all(|(i, r)| r.index == i));
    let one = at_index(m.clone(), 4).unwrap();
    assert_eq!((one[0].variant.as_str(), one[0].seed), ("GVE-rgb-only", 0));
    assert!(at_index(m.clone(), 6).unwrap_err().to_string().contains("has 6 runs"));
    let some = filter(m.clone(), "variant=GVE,variant=GVE-sac-ae,seed=1").unwrap();
    assert_eq!(some.iter().map(|r| r.index).collect::<Vec<_>>(), vec![1, 3]);
    assert!(filter(m.clone(), "colour=red").unwrap_err().to_string().contains("unknown key `colour`"));
    assert!(filter(m, "variant=nope").unwrap_err().to_string().contains("matches no run"));
}

#[test]
fn finished_runs_are_skipped_and_a_foreign_config_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let study = dir.path().join("two-seeds.toml");
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/examples/pendulum-tiny.toml"))
        .unwrap()
        .replace("seeds = 1", "seeds = 2");
    std::fs::write(&study, text).unwrap();
    let out = dir.path().join("runs");
    let args = |steps: &'static str| {
        vec![
            "run".to_string(),
            study.display().to_string(),
            "--jobs".into(),
            "2".into(),
            "--steps".into(),
            steps.into(),
            "--out".into(),
            out.display().to_string(),
        ]
    };
    let run = |a: Vec<String>| mmrl(&a.iter().map(String::as_str).collect::<Vec<_>>());
    let (ok, err) = run(args("300"));
    assert!(ok, "{err}");
    assert!(err.contains("2 run(s), 0 already done, 2 to run"), "{err}");
    for seed in [0, 1] {
        assert!(out.join(format!("pendulum-tiny/base/default/seed-{seed}/summary.json")).is_file());
    }
    let (ok, err) = run(args("300"));
    assert!(ok && err.contains("2 already done, 0 to run"), "{err}");
    // A run whose summary is gone is picked up again and completed from its checkpoint.
    std::fs::remove_file(out.join("pendulum-tiny/base/default/seed-1/summary.json")).unwrap();
    let (ok, err) = run(args("300"));
    assert!(ok && err.contains("1 already done, 1 to run"), "{err}");
    // Another step budget is another config: refused, naming the runs.
    let (ok, err) = run(args("400"));
    assert!(!ok);
    assert!(err.contains("different config") && err.contains("base/default/seed-0"), "{err}");
}
