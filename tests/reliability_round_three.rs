//! Bad input, round three (issue "Reliability, round three"), met through the binary: the
//! sequential plan fixed before its runs and never rewritten, its bounds, one runner per study;
//! reports that check each run's curve and summary against each other and their directory;
//! `--reuse` of an edited run; a checkpoint without its state's checksum; options that have no
//! effect; and the messages of `eval`, `status` and `run` that pointed the wrong way.

use std::path::{Path, PathBuf};
use std::process::Command;

fn mmrl(args: &[&str]) -> (bool, String) {
    let out =
        Command::new(env!("CARGO_BIN_EXE_mmrl")).args(args).current_dir(env!("CARGO_MANIFEST_DIR")).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    (out.status.success(), text)
}

/// A tiny pendulum study of `variants` arms that train alike (so no pair is ever decided), with
/// `seeds` seeds, and `[report]` as given.
fn twin_study(dir: &Path, variants: &[&str], seeds: usize, report: &str) -> PathBuf {
    let mut text = format!(
        "[study]\nname = \"seq\"\nseeds = {seeds}\nsteps = 60\neval_every = 60\neval_episodes = 1\n\
         final_eval_episodes = 1\ncheckpoint_every = 60\n\
         [env]\nkind = \"pendulum\"\nepisode_length = 20\n[[modality]]\nkind = \"state\"\n\
         [encoder]\nkind = \"mlp\"\nhidden = [8]\nlatent = 4\n[value]\nkind = \"gve\"\nhidden = [8]\n\
         [sac]\nbatch_size = 8\ninit_steps = 40\nreplay_capacity = 100\nactor_hidden = [8]\naux = {{ hidden = 8 }}\n"
    );
    for v in variants {
        text.push_str(&format!("[[variant]]\nname = \"{v}\"\n"));
    }
    text.push_str(report);
    let path = dir.join("seq.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn until_decided(file: &Path, out: &Path, extra: &[&str]) -> (bool, String) {
    let mut args = vec!["run", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--until-decided"];
    args.extend_from_slice(extra);
    mmrl(&args)
}

#[test]
fn sequential_bounds_are_refused_before_anything_runs() {
    let dir = tempfile::tempdir().unwrap();
    let file = twin_study(dir.path(), &["a", "b"], 3, "");
    let out = dir.path().join("runs");
    // Bad 1 and 2: a panic (capacity overflow) and an abort (a 4 TB allocation).
    for m in ["18446744073709551615", "1000000000000", "1000000"] {
        let (ok, text) = until_decided(&file, &out, &["--max-seeds", m]);
        assert!(!ok && text.contains("--max-seeds must be at most 10000"), "{m}: {text}");
        assert!(!text.contains("panicked") && !text.contains("memory allocation"), "{text}");
    }
    let (ok, text) = until_decided(&file, &out, &["--stages", "2,10001"]);
    assert!(!ok && text.contains("at most 10000 seeds per arm") && text.contains("10001"), "{text}");
    // --max-seeds 0 / 1 answer about --max-seeds, not about a --stages nobody gave.
    for m in ["0", "1"] {
        let (ok, text) = until_decided(&file, &out, &["--max-seeds", m]);
        assert!(!ok && text.contains("--max-seeds must be at least 2") && !text.contains("--stages"), "{text}");
    }
    // seeds = 5 with --max-seeds 3 used to plan one look at 3 seeds without a word.
    let five = twin_study(dir.path(), &["a", "b"], 5, "");
    let (ok, text) = until_decided(&five, &out, &["--max-seeds", "3"]);
    assert!(!ok && text.contains("--max-seeds 3 is below the study's seeds = 5"), "{text}");
    // The sequential flags without --until-decided used to be ignored, exit 0.
    for flags in [["--stages", "2,3"], ["--max-seeds", "4"], ["--spending", "pocock"]] {
        let (ok, text) = mmrl(&["run", file.to_str().unwrap(), "--out", out.to_str().unwrap(), flags[0], flags[1]]);
        assert!(!ok && text.contains("--until-decided"), "{flags:?}: {text}");
    }
    let (ok, text) = mmrl(&["run", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--new-plan"]);
    assert!(!ok && text.contains("--until-decided"), "{text}");
    // A one-variant study has no pair to decide: refused, instead of looping on "not all finished".
    let one = twin_study(dir.path(), &["only"], 2, "");
    let (ok, text) = until_decided(&one, &out, &[]);
    assert!(!ok && text.contains("has one variant (only)"), "{text}");
    assert!(!out.exists(), "nothing trained");
}

#[test]
fn the_plan_is_recorded_before_the_runs_and_another_plan_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let file = twin_study(dir.path(), &["a", "b"], 2, "");
    let out = dir.path().join("runs");
    let study = out.join("seq");
    let (ok, log) = until_decided(&file, &out, &["--stages", "2,3,4"]);
    assert!(ok, "{log}");
    let record = std::fs::read_to_string(study.join("sequential.json")).unwrap();
    let json: serde_json::Value = serde_json::from_str(&record).unwrap();
    assert_eq!(json["looks"].as_array().unwrap().len(), 3, "{record}");
    assert_eq!((json["metric"].as_str(), json["focus"].as_str()), (Some("final"), Some("")), "{record}");
    // Weak: the per-look lines say "open" before the last look, "not told apart" only at it.
    let rerun = until_decided(&file, &out, &["--stages", "2,3,4"]);
    assert!(rerun.0, "{}", rerun.1);
    let lines: Vec<&str> = rerun.1.lines().filter(|l| l.contains("Welch p")).collect();
    assert_eq!(lines.len(), 3, "{}", rerun.1);
    assert!(lines[0].ends_with(": open") && lines[1].ends_with(": open"), "{lines:?}");
    assert!(lines[2].ends_with("not told apart (the last look)"), "{lines:?}");
    assert_eq!(std::fs::read_to_string(study.join("sequential.json")).unwrap(), record);
    // Bad 3 and 4: another plan re-judged the same runs and overwrote the record.
    for other in [vec!["--stages", "2,4"], vec!["--stages", "2,3,4", "--spending", "obrien-fleming"]] {
        let (ok, text) = until_decided(&file, &out, &other);
        assert!(!ok, "{other:?}: {text}");
        assert!(text.contains("holds this study's plan") && text.contains("looks at 2, 3, 4 seeds per arm"), "{text}");
        assert!(text.contains("This command asks for another: looks at 2, "), "{text}");
        assert!(text.contains("--new-plan"), "{text}");
        assert_eq!(std::fs::read_to_string(study.join("sequential.json")).unwrap(), record, "the record is kept");
    }
    // Bad 6: [report] edited between looks (the measure, the pair) switched silently.
    for report in ["[report]\nmetric = \"auc\"\n", "[report]\nfocus = \"b\"\n"] {
        let edited = twin_study(dir.path(), &["a", "b"], 2, report);
        let (ok, text) = until_decided(&edited, &out, &["--stages", "2,3,4"]);
        assert!(!ok && text.contains("holds this study's plan"), "{report}: {text}");
        assert!(text.contains("metric final, every pair"), "{text}");
    }
    // Bad 5: a plan that ends below the seeds already trained would leave them out.
    std::fs::remove_file(study.join("sequential.json")).unwrap();
    let (ok, text) = until_decided(&file, &out, &["--stages", "2,3"]);
    assert!(!ok && text.contains("beyond this plan's last look (3 seeds per arm"), "{text}");
    assert!(text.contains("a / default seed 3") && !study.join("sequential.json").exists(), "{text}");
    std::fs::write(study.join("sequential.json"), &record).unwrap();
    // Refused with --new-plan too, and then the recorded plan stays where it was.
    let (ok, text) = until_decided(&file, &out, &["--stages", "2,3", "--new-plan"]);
    assert!(!ok && text.contains("beyond this plan's last look"), "{text}");
    assert_eq!(std::fs::read_to_string(study.join("sequential.json")).unwrap(), record);
    assert!(!study.join("sequential.superseded-1.json").exists(), "nothing moved aside");
    // An explicit new plan is taken, the old record kept beside it and named in the report.
    let edited = twin_study(dir.path(), &["a", "b"], 2, "[report]\nmetric = \"auc\"\n");
    let (ok, text) = until_decided(&edited, &out, &["--stages", "2,3,4", "--new-plan"]);
    assert!(ok && text.contains("kept as sequential.superseded-1.json"), "{text}");
    assert_eq!(std::fs::read_to_string(study.join("sequential.superseded-1.json")).unwrap(), record);
    let md = std::fs::read_to_string(study.join("report.md")).unwrap();
    assert!(
        md.contains("This plan replaced 1 earlier plan(s)") && md.contains("`sequential.superseded-1.json`"),
        "{md}"
    );
}

#[test]
fn a_second_sequential_runner_of_a_study_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let file = twin_study(dir.path(), &["a", "b"], 2, "");
    let out = dir.path().join("runs");
    // A live runner's lock (this test process stands in for it).
    let lock_dir = out.join("seq/.until-decided");
    std::fs::create_dir_all(&lock_dir).unwrap();
    let host = mmrl::experiment::run_lock::host_name();
    std::fs::write(lock_dir.join("lock"), format!("pid {}\nhost {host}\n", std::process::id())).unwrap();
    let (ok, text) = until_decided(&file, &out, &["--stages", "2,3"]);
    assert!(!ok && text.contains("is being decided by another `mmrl run --until-decided`"), "{text}");
    assert!(text.contains(&format!("process {}", std::process::id())), "{text}");
    assert!(!out.join("seq/sequential.json").exists() && !out.join("seq/report.md").exists(), "nothing written");
}

/// The tiny pendulum study trained for 300 steps: (study file, runs root, run directory).
fn trained_run(dir: &Path) -> (PathBuf, PathBuf, PathBuf) {
    let text =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/pendulum-tiny.toml")).unwrap();
    let file = dir.join("study.toml");
    std::fs::write(&file, text.replace("eval_every = 600", "eval_every = 100")).unwrap();
    let out = dir.join("runs");
    let (ok, text) = mmrl(&["run", file.to_str().unwrap(), "--steps", "300", "--out", out.to_str().unwrap()]);
    assert!(ok, "{text}");
    (file, out.clone(), out.join("pendulum-tiny/base/default/seed-0"))
}

/// An edit of a run's `summary.json`.
type SummaryEdit = dyn Fn(&mut serde_json::Value);

fn edit_json(path: &Path, edit: impl Fn(&mut serde_json::Value)) {
    let mut v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    edit(&mut v);
    std::fs::write(path, serde_json::to_string_pretty(&v).unwrap()).unwrap();
}

#[test]
fn a_report_counts_a_run_only_when_its_files_agree() {
    let dir = tempfile::tempdir().unwrap();
    let (_, out, run) = trained_run(dir.path());
    let study = out.join("pendulum-tiny");
    let s = study.to_str().unwrap();
    let (eval, summary) = (run.join("eval.csv"), run.join("summary.json"));
    let (good_eval, good_summary) =
        (std::fs::read_to_string(&eval).unwrap(), std::fs::read_to_string(&summary).unwrap());
    assert_eq!(good_eval.lines().count(), 4, "three evaluations: {good_eval}");
    let restore = || {
        std::fs::write(&eval, &good_eval).unwrap();
        std::fs::write(&summary, &good_summary).unwrap();
    };
    assert!(mmrl(&["report", s]).0);
    // Each damage leaves the run out with its reason (the only run here: the report says so).
    let header = good_eval.lines().next().unwrap().to_string();
    let cut: String = good_eval.lines().take(2).map(|l| format!("{l}\n")).collect();
    let mut rows: Vec<String> = good_eval.lines().map(str::to_string).collect();
    rows[1] = "100,NaN,0,,,2".into();
    let nan_row: String = rows.iter().map(|l| format!("{l}\n")).collect();
    let middle_gone: String =
        good_eval.lines().enumerate().filter(|(i, _)| *i != 2).map(|(_, l)| format!("{l}\n")).collect();
    let cases: Vec<(&str, String, Option<&SummaryEdit>)> = vec![
        ("eval.csv ends at step 100, the run's last step is 300", cut, None), // bad 7
        ("`NaN` is not a finite number", nan_row, None),
        ("eval.csv has a header and no evaluation", format!("{header}\n"), None),
        ("eval.csv is empty", String::new(), None),
        ("a row missing or out of order", middle_gone, None),
        (
            "is not the mean of its returns",
            good_eval.clone(),
            Some(&|v| v["final_eval"]["mean_return"] = 99999.0.into()),
        ),
        (
            "not a finite value within",
            good_eval.clone(),
            Some(&|v| {
                v["final_eval"]["returns"] = serde_json::json!([1e300, 1e300]);
                v["final_eval"]["mean_return"] = 1e300.into();
            }),
        ),
    ];
    for (reason, curve, edit) in cases {
        restore();
        std::fs::write(&eval, curve).unwrap();
        if let Some(edit) = edit {
            edit_json(&summary, edit);
        }
        let (ok, text) = mmrl(&["report", s]);
        assert!(!ok && text.contains("no finished runs") && text.contains(reason), "{reason}: {text}");
        assert!(text.contains("seed-0: "), "{text}");
    }
    // A summary that names another seed, variant or condition than its directory is refused.
    for (edit, says) in [
        (
            &(|v: &mut serde_json::Value| v["seed"] = 7.into()) as &dyn Fn(&mut serde_json::Value),
            "says seed 7, its directory is `seed-0`",
        ),
        (&|v: &mut serde_json::Value| v["variant"] = "other".into(), "says variant `other`, its directory is `base`"),
        (&|v: &mut serde_json::Value| v["condition"] = "ClearNoon".into(), "says condition `ClearNoon`"),
    ] {
        restore();
        edit_json(&summary, edit);
        let (ok, text) = mmrl(&["report", s]);
        assert!(!ok && text.contains(says), "{says}: {text}");
    }
    restore();
    assert!(mmrl(&["report", s]).0);
}

#[test]
fn reuse_refuses_an_edited_source_and_names_a_symlink_loop() {
    let dir = tempfile::tempdir().unwrap();
    let (file, out, run) = trained_run(dir.path());
    let other = dir.path().join("other.toml");
    std::fs::write(
        &other,
        std::fs::read_to_string(&file).unwrap().replace("name = \"pendulum-tiny\"", "name = \"again\""),
    )
    .unwrap();
    edit_json(&run.join("summary.json"), |v| v["final_eval"]["mean_return"] = 5.0.into());
    let source = out.join("pendulum-tiny");
    let o = out.to_str().unwrap();
    let (ok, text) =
        mmrl(&["run", other.to_str().unwrap(), "--steps", "300", "--out", o, "--reuse", source.to_str().unwrap()]);
    assert!(!ok && text.contains("not adopted") && text.contains("is not the mean of its returns"), "{text}");
    assert!(!out.join("again/base/default/seed-0").exists(), "nothing adopted");
    let looped = dir.path().join("loop");
    std::os::unix::fs::symlink(&looped, &looped).unwrap();
    let (ok, text) =
        mmrl(&["run", other.to_str().unwrap(), "--steps", "300", "--out", o, "--reuse", looped.to_str().unwrap()]);
    assert!(!ok && text.contains("symbolic links") && !text.contains("not a directory"), "{text}");
}

#[test]
fn a_checkpoint_without_its_states_checksum_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (_, _, run) = trained_run(dir.path());
    let sum = run.join("checkpoint/state.json.sha256");
    std::fs::remove_file(&sum).unwrap();
    let (ok, text) = mmrl(&["eval", run.to_str().unwrap(), "--episodes", "1"]);
    assert!(!ok && text.contains("state.json.sha256") && text.contains("records per-file checksums"), "{text}");
    std::fs::create_dir(&sum).unwrap();
    let (ok, text) = mmrl(&["eval", run.to_str().unwrap(), "--episodes", "1"]);
    assert!(!ok && text.contains("state.json.sha256") && text.contains("refused"), "{text}");
}

#[test]
fn sensor_options_without_effect_are_refused_naming_them() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/quickstart.toml")).unwrap();
    let events = "kind = \"events\"\n";
    assert!(text.contains(events), "the quickstart's events table moved");
    for (table, says) in [
        (
            "kind = \"events\"\nrepresentation = \"polarity\"\nbins = 7\n",
            "bins: has no effect with representation = \"polarity\"",
        ),
        (
            "kind = \"events\"\nrepresentation = \"polarity\"\ntime_normalisation = \"window\"\n",
            "time_normalisation: has no effect",
        ),
        ("kind = \"depth\"\nencoding = \"log\"\nmax_range = 5.0\n", "max_range: has no effect with encoding = \"log\""),
    ] {
        let path = dir.path().join("s.toml");
        std::fs::write(&path, text.replace(events, table)).unwrap();
        let (ok, out) = mmrl(&["validate", path.to_str().unwrap()]);
        assert!(!ok && out.contains(says) && out.contains("modality"), "{table}: {out}");
    }
    // The same options where they do something are fine.
    let path = dir.path().join("ok.toml");
    std::fs::write(&path, text.replace(events, "kind = \"events\"\nbins = 7\n")).unwrap();
    let (ok, out) = mmrl(&["validate", path.to_str().unwrap()]);
    assert!(ok, "{out}");
}

#[test]
fn eval_status_and_run_say_what_is_true() {
    let dir = tempfile::tempdir().unwrap();
    let (file, out, run) = trained_run(dir.path());
    let (f, o) = (file.to_str().unwrap(), out.to_str().unwrap());
    // status of a `--steps 300` run without `--steps` named the wrong cause.
    let (ok, text) = mmrl(&["status", f, "--out", o]);
    assert!(ok && text.contains("trained with --steps 300") && !text.contains("from another config ("), "{text}");
    let (ok, text) = mmrl(&["run", f, "--out", o]);
    assert!(!ok && text.contains("trained with --steps 300: give --steps 300"), "{text}");
    // eval of a partial checkpoint gives the run's own budget (300), not the study's 1200.
    let state = run.join("checkpoint/state.json");
    let text = std::fs::read_to_string(&state).unwrap().replace("\"finished\":true", "\"finished\":false");
    std::fs::write(&state, &text).unwrap();
    std::fs::write(run.join("checkpoint/state.json.sha256"), mmrl::experiment::checkpoint::sha256_hex(text.as_bytes()))
        .unwrap();
    let (ok, msg) = mmrl(&["eval", run.to_str().unwrap(), "--episodes", "1"]);
    assert!(ok && msg.contains("checkpoint at step 300 of 300)"), "{msg}");
    // Without a checkpoint, eval no longer advises a `--resume` that then fails.
    std::fs::remove_dir_all(run.join("checkpoint")).unwrap();
    let (ok, msg) = mmrl(&["eval", run.to_str().unwrap(), "--episodes", "1"]);
    assert!(!ok && msg.contains("no checkpoint yet") && msg.contains("mmrl run STUDY.toml"), "{msg}");
    assert!(!msg.contains("resume it with"), "{msg}");
}

#[test]
fn run_fails_when_its_report_cannot_be_written_and_refuses_a_damaged_summary() {
    let dir = tempfile::tempdir().unwrap();
    let (file, out, run) = trained_run(dir.path());
    let (f, o) = (file.to_str().unwrap(), out.to_str().unwrap());
    let study = out.join("pendulum-tiny");
    assert!(study.join("report.md").is_file());
    // A copy of seed 0 outside the matrix makes the report refuse (a duplicate).
    let copy = Command::new("cp").arg("-r").arg(&run).arg(run.with_file_name("seed-5")).status().unwrap();
    assert!(copy.success());
    let (ok, text) = mmrl(&["run", f, "--steps", "300", "--out", o]);
    assert!(!ok && text.contains("no report was written") && text.contains("both hold"), "{text}");
    assert!(!study.join("report.md").exists() && study.join("report.md.stale").is_file(), "{text}");
    std::fs::remove_dir_all(run.with_file_name("seed-5")).unwrap();
    // A damaged summary.json was counted as "1 already done".
    std::fs::write(run.join("summary.json"), "{\"dir\": ").unwrap();
    let (ok, text) = mmrl(&["run", f, "--steps", "300", "--out", o]);
    assert!(!ok && text.contains("summary.json is damaged") && !text.contains("already done"), "{text}");
    let (ok, text) = mmrl(&["status", f, "--steps", "300", "--out", o]);
    assert!(ok && text.contains("damaged"), "{text}");
}
