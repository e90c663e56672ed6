//! `mmrl run --jobs`: one live progress line for all children, and no orphans: killing the
//! parent alone (SIGKILL) takes its training children down with it.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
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

/// `examples/pendulum-tiny.toml` with `seeds` seeds of `steps` steps, written into `dir`.
fn pendulum_study(dir: &Path, name: &str, seeds: usize, steps: usize) -> PathBuf {
    let study = dir.join(name);
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/examples/pendulum-tiny.toml"))
        .unwrap()
        .replace("seeds = 1", &format!("seeds = {seeds}"))
        .replace("steps = 1200", &format!("steps = {steps}"));
    std::fs::write(&study, text).unwrap();
    study
}

/// `mmrl run STUDY --jobs 2 [extra] --out RUNS`, stderr piped.
fn run_two_jobs(study: &Path, runs: &Path, extra: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_mmrl"))
        .args(["run", study.to_str().unwrap(), "--jobs", "2"])
        .args(extra)
        .arg("--out")
        .arg(runs)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Wait (at most 2 min) until both seeds of `runs`' pendulum study report progress.
fn wait_for_both_childrens_progress(runs: &Path) {
    let progress = |seed: u32| runs.join(format!("pendulum-tiny/base/default/seed-{seed}/progress.txt"));
    let start = Instant::now();
    while !(progress(0).is_file() && progress(1).is_file()) {
        assert!(start.elapsed() < Duration::from_secs(120), "the children never reported progress");
        std::thread::sleep(Duration::from_millis(200));
    }
}

/// Wait (at most 10 s) until no `mmrl train` child writes under `runs`.
fn wait_for_children_gone(runs: &Path) {
    let start = Instant::now();
    while !children_training(runs).is_empty() {
        assert!(start.elapsed() < Duration::from_secs(10), "children outlived their killed parent");
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// The `.study-*` snapshots in a study's output directory.
fn snapshots(study_dir: &Path) -> Vec<String> {
    std::fs::read_dir(study_dir)
        .unwrap()
        .filter_map(|e| e.ok()?.file_name().to_str().map(String::from))
        .filter(|n| n.starts_with(".study-"))
        .collect()
}

#[cfg(target_os = "linux")]
#[test]
fn killing_the_parent_alone_stops_its_children_and_progress_is_shown() {
    let dir = tempfile::tempdir().unwrap();
    let study = pendulum_study(dir.path(), "long.toml", 2, 200000);
    let runs = dir.path().join("runs");
    let mut parent = run_two_jobs(&study, &runs, &[]);
    wait_for_both_childrens_progress(&runs);
    assert_eq!(children_training(&runs).len(), 2, "two training children");
    parent.kill().unwrap(); // SIGKILL: no chance to clean up
    parent.wait().unwrap();
    wait_for_children_gone(&runs);
    let mut err = String::new();
    parent.stderr.take().unwrap().read_to_string(&mut err).unwrap();
    assert!(err.contains("runs 0/2 done | base/default/0 ") && err.contains("| eta "), "{err}");
}

#[test]
fn editing_the_study_file_while_it_runs_changes_none_of_its_later_runs() {
    // Three runs, one at a time in two-job mode's queue order: the file is broken as soon as
    // the first child reports progress, and the two later children still train what was planned.
    let dir = tempfile::tempdir().unwrap();
    let study = pendulum_study(dir.path(), "edited.toml", 3, 300);
    let out = dir.path().join("runs");
    let mut parent = run_two_jobs(&study, &out, &["--no-report"]);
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
    let leftovers = snapshots(&out.join("pendulum-tiny"));
    assert!(leftovers.is_empty(), "the snapshot is removed at the end: {leftovers:?}");
}

#[cfg(target_os = "linux")]
#[test]
fn a_second_runner_of_the_same_study_is_refused_and_a_killed_ones_litter_is_cleaned_up() {
    use mmrl::experiment::parallel::StudySnapshot;
    use mmrl::experiment::run_lock::live_holder;
    let dir = tempfile::tempdir().unwrap();
    let study = pendulum_study(dir.path(), "long.toml", 2, 200000);
    let runs = dir.path().join("runs");
    let mut first = run_two_jobs(&study, &runs, &[]);
    let seed_dir = |seed: u32| runs.join(format!("pendulum-tiny/base/default/seed-{seed}"));
    wait_for_both_childrens_progress(&runs);
    for seed in 0..2 {
        let holder = live_holder(&seed_dir(seed)).expect("a training run holds its lock");
        assert!(children_training(&runs).contains(&holder.pid), "the lock names a training child");
    }
    let log_before = std::fs::read_to_string(seed_dir(0).join("train.log")).unwrap();

    // A second runner of the same study skips both runs, saying who trains them; that is not a
    // failure (the first runner finishes them and writes the report), so it exits 0 without a
    // report of its own.
    let second = run_two_jobs(&study, &runs, &[]).wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&second.stderr);
    assert!(second.status.success(), "{err}");
    assert_eq!(err.matches("SKIPPED, being trained by process").count(), 2, "{err}");
    assert!(err.contains("2 run(s) being trained by another process") && !err.contains("failed"), "{err}");
    assert!(!runs.join("pendulum-tiny/report.md").exists(), "the second runner writes no report");
    let log_after = std::fs::read_to_string(seed_dir(0).join("train.log")).unwrap();
    assert!(log_after.starts_with(&log_before), "the running child's log was truncated");

    // Killed outright, the first runner leaves its snapshot, its children (SIGTERM) their locks;
    // neither holds anything any more, and the next snapshot write removes the stale one.
    first.kill().unwrap();
    first.wait().unwrap();
    wait_for_children_gone(&runs);
    let snapshots = || snapshots(&runs.join("pendulum-tiny"));
    assert_eq!(snapshots().len(), 1, "a SIGKILLed runner cannot remove its snapshot");
    for seed in 0..2 {
        assert!(seed_dir(seed).join("lock").is_file(), "a SIGTERMed child leaves its lock");
        // A child whose command line is gone may still be exiting for a moment.
        let start = Instant::now();
        while let Some(holder) = live_holder(&seed_dir(seed)) {
            let stat = std::fs::read_to_string(format!("/proc/{}/stat", holder.pid));
            assert!(start.elapsed() < Duration::from_secs(10), "a dead child's lock is stale: {holder} {stat:?}");
            std::thread::sleep(Duration::from_millis(50));
        }
    }
    let fresh = StudySnapshot::write(&study, &runs.join("pendulum-tiny")).unwrap();
    assert_eq!(snapshots(), vec![fresh.path().file_name().unwrap().to_str().unwrap().to_string()]);
    drop(fresh);
    assert!(snapshots().is_empty());
}

#[test]
fn no_run_starts_after_the_start_deadline_and_the_next_run_trains_the_rest() {
    // Three runs of 1000 steps (800 updates: seconds each), two at a time, none to start after
    // 1 s: seeds 0 and 1 start at once (planning takes milliseconds), seed 2 could start only
    // when one of them has finished, so it is left and named; the same command without the flag
    // trains it.
    let dir = tempfile::tempdir().unwrap();
    let study = pendulum_study(dir.path(), "deadline.toml", 3, 1000);
    let out = dir.path().join("runs");
    let seed_dir = |seed: u32| out.join(format!("pendulum-tiny/base/default/seed-{seed}"));
    let first = run_two_jobs(&study, &out, &["--no-report", "--no-start-after", "1s"]).wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&first.stderr);
    assert!(first.status.success(), "runs left for later are not a failure: {err}");
    for seed in 0..2 {
        assert!(seed_dir(seed).join("summary.json").is_file(), "seed {seed} was started and finishes: {err}");
    }
    assert!(!seed_dir(2).exists(), "seed 2 must not start after the deadline: {err}");
    assert!(err.contains("1 run(s) not started (--no-start-after 1s)"), "{err}");
    assert!(err.contains(&seed_dir(2).display().to_string()), "the run left is named: {err}");

    let second = run_two_jobs(&study, &out, &["--no-report"]).wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&second.stderr);
    assert!(second.status.success(), "{err}");
    assert!(err.contains("3 run(s), 2 already done, 1 to run"), "{err}");
    assert!(seed_dir(2).join("summary.json").is_file(), "{err}");
}

#[test]
fn a_zero_start_window_starts_nothing_in_either_mode() {
    let dir = tempfile::tempdir().unwrap();
    let study = pendulum_study(dir.path(), "zero.toml", 2, 300);
    for jobs in ["1", "2"] {
        let out = dir.path().join(format!("runs-{jobs}"));
        let output = Command::new(env!("CARGO_BIN_EXE_mmrl"))
            .args(["run", study.to_str().unwrap(), "--jobs", jobs, "--no-report", "--no-start-after", "0s", "--out"])
            .arg(&out)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&output.stderr);
        assert!(output.status.success(), "--jobs {jobs}: {err}");
        assert!(err.contains("2 run(s) not started (--no-start-after 0s)"), "--jobs {jobs}: {err}");
        let base = out.join("pendulum-tiny/base/default");
        assert!(!base.join("seed-0").exists() && !base.join("seed-1").exists(), "--jobs {jobs}: nothing trains");
    }
    let bad = Command::new(env!("CARGO_BIN_EXE_mmrl"))
        .args(["run", study.to_str().unwrap(), "--no-start-after", "90"])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("`45s`, `90m`, `2h`"));
}

#[test]
fn two_runners_of_one_study_both_end_well_and_the_last_writes_the_report() {
    // Two `mmrl run` of one study at once, one run at a time each: each skips what the other
    // trains; neither counts that as a failure; the study ends complete with its report.
    let dir = tempfile::tempdir().unwrap();
    let study = pendulum_study(dir.path(), "twice.toml", 4, 1000);
    let runs = dir.path().join("runs");
    let start = || {
        Command::new(env!("CARGO_BIN_EXE_mmrl"))
            .args(["run", study.to_str().unwrap(), "--out", runs.to_str().unwrap()])
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    let (a, b) = (start(), start());
    let (a, b) = (a.wait_with_output().unwrap(), b.wait_with_output().unwrap());
    let (ea, eb) = (String::from_utf8_lossy(&a.stderr), String::from_utf8_lossy(&b.stderr));
    assert!(a.status.success() && b.status.success(), "A: {ea}\nB: {eb}");
    assert!(!ea.contains("failed") && !eb.contains("failed"), "A: {ea}\nB: {eb}");
    for seed in 0..4 {
        assert!(runs.join(format!("pendulum-tiny/base/default/seed-{seed}/summary.json")).is_file());
    }
    assert!(runs.join("pendulum-tiny/report.md").is_file(), "A: {ea}\nB: {eb}");
}
