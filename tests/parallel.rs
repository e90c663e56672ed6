//! `mmrl run --jobs`: one live progress line for all children, and no orphans: killing the
//! parent alone (SIGKILL) takes its training children down with it.

use std::io::Read;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The `mmrl train` children writing under the output root `out`.
fn children_training(out: &Path) -> Vec<u32> {
    let needle = out.display().to_string();
    std::fs::read_dir("/proc")
        .unwrap()
        .filter_map(|e| e.ok()?.file_name().to_str()?.parse::<u32>().ok())
        .filter(|pid| {
            let cmd = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
            let cmd = String::from_utf8_lossy(&cmd).replace('\0', " ");
            cmd.contains(" train ") && cmd.contains(&needle)
        })
        .collect()
}

#[cfg(target_os = "linux")]
#[test]
fn killing_the_parent_alone_stops_its_children_and_progress_is_shown() {
    let dir = tempfile::tempdir().unwrap();
    let study = dir.path().join("long.toml");
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/examples/pendulum-tiny.toml"))
        .unwrap()
        .replace("seeds = 1", "seeds = 2")
        .replace("steps = 1200", "steps = 200000");
    std::fs::write(&study, text).unwrap();
    let mut parent = Command::new(env!("CARGO_BIN_EXE_mmrl"))
        .args(["run", study.to_str().unwrap(), "--jobs", "2", "--out"])
        .arg(dir.path().join("runs"))
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let progress = |seed: u32| dir.path().join(format!("runs/pendulum-tiny/base/default/seed-{seed}/progress.txt"));
    let start = Instant::now();
    while !(progress(0).is_file() && progress(1).is_file()) {
        assert!(start.elapsed() < Duration::from_secs(120), "the children never reported progress");
        std::thread::sleep(Duration::from_millis(200));
    }
    assert_eq!(children_training(&dir.path().join("runs")).len(), 2, "two training children");
    parent.kill().unwrap(); // SIGKILL: no chance to clean up
    parent.wait().unwrap();
    let start = Instant::now();
    while !children_training(&dir.path().join("runs")).is_empty() {
        assert!(start.elapsed() < Duration::from_secs(10), "children outlived their killed parent");
        std::thread::sleep(Duration::from_millis(100));
    }
    let mut err = String::new();
    parent.stderr.take().unwrap().read_to_string(&mut err).unwrap();
    assert!(err.contains("runs 0/2 done | base/default/0 ") && err.contains("| eta "), "{err}");
}

#[test]
fn editing_the_study_file_while_it_runs_changes_none_of_its_later_runs() {
    // Three runs, one at a time in two-job mode's queue order: the file is broken as soon as
    // the first child reports progress, and the two later children still train what was planned.
    let dir = tempfile::tempdir().unwrap();
    let study = dir.path().join("edited.toml");
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/examples/pendulum-tiny.toml"))
        .unwrap()
        .replace("seeds = 1", "seeds = 3")
        .replace("steps = 1200", "steps = 300");
    std::fs::write(&study, &text).unwrap();
    let out = dir.path().join("runs");
    let mut parent = Command::new(env!("CARGO_BIN_EXE_mmrl"))
        .args(["run", study.to_str().unwrap(), "--jobs", "2", "--no-report", "--out"])
        .arg(&out)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let log = |seed: u32| out.join(format!("pendulum-tiny/base/default/seed-{seed}/train.log"));
    let start = Instant::now();
    while !log(0).is_file() {
        assert!(start.elapsed() < Duration::from_secs(120), "the first child never started");
        std::thread::sleep(Duration::from_millis(20));
    }
    std::fs::write(&study, "this is not a study file").unwrap();
    let status = parent.wait().unwrap();
    let mut err = String::new();
    parent.stderr.take().unwrap().read_to_string(&mut err).unwrap();
    assert!(status.success(), "{err}");
    for seed in 0..3 {
        let summary = out.join(format!("pendulum-tiny/base/default/seed-{seed}/summary.json"));
        assert!(summary.is_file(), "seed {seed} did not finish: {err}");
    }
    let leftovers: Vec<_> = std::fs::read_dir(out.join("pendulum-tiny"))
        .unwrap()
        .filter_map(|e| e.ok()?.file_name().to_str().map(String::from))
        .filter(|n| n.starts_with(".study-"))
        .collect();
    assert!(leftovers.is_empty(), "the snapshot is removed at the end: {leftovers:?}");
}
