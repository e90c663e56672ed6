//! `mmrl status` on a fabricated study directory: done, partial (with and without a running
//! process), missing and foreign runs, the totals and the core time left.

use mmrl::config::load_study;
use mmrl::experiment::status::{RunStatus, study_status};
use mmrl::experiment::{EvalResult, RunSummary, resolved_config, run_dir};
use std::process::Command;
use std::time::{Duration, SystemTime};

#[test]
fn status_reports_done_partial_missing_and_foreign_runs() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("four.toml");
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/examples/pendulum-tiny.toml")).unwrap();
    std::fs::write(&file, text.replace("seeds = 1", "seeds = 5")).unwrap();
    let study = load_study(&file).unwrap();
    let root = dir.path().join("runs");
    let v = &study.variants[0];
    let run = |seed| {
        let d = run_dir(&root, "pendulum-tiny", "base", "default", seed);
        std::fs::create_dir_all(d.join("checkpoint")).unwrap();
        std::fs::write(d.join("config.toml"), resolved_config(v, "default", seed, 1200)).unwrap();
        d
    };
    // seed 0: done, 100 s on 2 threads.
    let done = RunSummary {
        dir: run(0),
        variant: "base".into(),
        condition: "default".into(),
        seed: 0,
        steps: 1200,
        updates: 1000,
        seconds: 100.0,
        final_eval: EvalResult {
            step: 1200,
            returns: vec![-150.0, -160.0],
            mean_return: -155.0,
            std_return: 5.0,
            distances: vec![],
            collisions: vec![],
            late_collisions: vec![],
        },
        threads: Some(2),
        provenance: None,
    };
    std::fs::write(done.dir.join("summary.json"), serde_json::to_string(&done).unwrap()).unwrap();
    // seed 1: checkpoint at 600, progress at 700 (fresh: running).
    let partial = run(1);
    std::fs::write(partial.join("checkpoint/state.json"), "{\"step\": 600}").unwrap();
    std::fs::write(partial.join("progress.txt"), "700 1200\n").unwrap();
    // seed 2: started, no checkpoint. seed 3: missing. seed 4: another config.
    run(2);
    let foreign = run(4);
    std::fs::write(foreign.join("config.toml"), "something else").unwrap();

    let status = study_status(&study, &root, None, SystemTime::now() + Duration::from_secs(5));
    let states: Vec<&RunStatus> = status.rows.iter().map(|r| &r.status).collect();
    assert!(matches!(states[0], RunStatus::Done { final_return, threads: Some(2), .. } if *final_return == -155.0));
    assert!(matches!(
        states[1],
        RunStatus::Partial { checkpoint_step: Some(600), live_step: Some(700), running: true, checkpoint_age: Some(_) }
    ));
    assert!(matches!(states[2], RunStatus::Partial { checkpoint_step: None, running: false, .. }));
    assert_eq!(states[3], &RunStatus::Missing);
    assert_eq!(states[4], &RunStatus::Foreign);
    assert_eq!(status.counts(), (1, 2, 1, 1));
    // 200 core-s per 1200 steps; left: 600 (seed 1) + 1200 (seed 2, no checkpoint) + 1200 (seed 3).
    let left = status.core_seconds_left().unwrap();
    assert!((left - 200.0 / 1200.0 * 3000.0).abs() < 1e-9, "{left}");
    // An hour later seed 1 is no longer running, and its checkpoint (a bare state.json, which
    // `run` would refuse) is judged: damaged.
    let later = study_status(&study, &root, None, SystemTime::now() + Duration::from_secs(3600));
    assert!(matches!(&later.rows[1].status, RunStatus::Damaged(why) if why.starts_with("checkpoint:")));

    let out = Command::new(env!("CARGO_BIN_EXE_mmrl"))
        .args(["status", &file.display().to_string(), "--out", &root.display().to_string()])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let line =
        |seed: u64| text.lines().find(|l| l.contains(&format!("seed {seed} "))).unwrap_or_else(|| panic!("{text}"));
    assert!(line(0).contains("done") && line(0).contains("final return -155.00"), "{text}");
    assert!(
        line(1).contains("running")
            && line(1).contains("step 700 / 1200")
            && line(1).contains("checkpoint at step 600"),
        "{text}"
    );
    assert!(line(2).contains("partial") && line(2).contains("no checkpoint yet"), "{text}");
    assert!(line(3).contains("missing"), "{text}");
    assert!(line(4).contains("another config"), "{text}");
    assert!(
        text.contains("5 run(s): 1 done, 2 partial, 1 missing, 1 from another config")
            && text.contains("0.1 core-hours left"),
        "{text}"
    );
    // A status of a study never run.
    let empty = study_status(&study, &dir.path().join("nowhere"), None, SystemTime::now());
    assert_eq!(empty.counts(), (0, 0, 5, 0));
    assert_eq!(empty.core_seconds_left(), None);
    assert!(empty.render().contains("no finished run yet"));
}

#[test]
fn a_run_whose_lock_a_live_trainer_holds_is_running_without_a_progress_file() {
    let dir = tempfile::tempdir().unwrap();
    let file = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/pendulum-tiny.toml");
    let study = load_study(std::path::Path::new(file)).unwrap();
    let root = dir.path().join("runs");
    let run = run_dir(&root, "pendulum-tiny", "base", "default", 0);
    std::fs::create_dir_all(&run).unwrap();
    std::fs::write(run.join("config.toml"), resolved_config(&study.variants[0], "default", 0, 1200)).unwrap();
    let mut trainer = Command::new("sleep").arg("60").spawn().unwrap();
    let host = mmrl::experiment::run_lock::host_name();
    std::fs::write(run.join("lock"), format!("pid {}\nhost {host}\n", trainer.id())).unwrap();
    let running = study_status(&study, &root, None, SystemTime::now());
    trainer.kill().unwrap();
    trainer.wait().unwrap();
    assert!(matches!(running.rows[0].status, RunStatus::Partial { running: true, live_step: None, .. }));
    // Its trainer gone, the lock left behind is stale: the run is partial.
    let after = study_status(&study, &root, None, SystemTime::now());
    assert!(matches!(after.rows[0].status, RunStatus::Partial { running: false, .. }));
}
