//! Bad input and damaged state, met the way a user meets them (through the binary): each case
//! fails cleanly, with a message that names the place, a non-zero exit, and nothing overwritten.

use mmrl::engine::{load_safetensors, save_safetensors};
use mmrl::experiment::checkpoint::{STATE_CHECKSUM_FILE, sha256_hex};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn mmrl(args: &[&str]) -> (bool, String, String) {
    let out =
        Command::new(env!("CARGO_BIN_EXE_mmrl")).args(args).current_dir(env!("CARGO_MANIFEST_DIR")).output().unwrap();
    (out.status.success(), String::from_utf8_lossy(&out.stdout).into(), String::from_utf8_lossy(&out.stderr).into())
}

/// A copy of the tiny pendulum study with `edit` applied, in `dir`.
fn study(dir: &Path, edit: impl Fn(String) -> String) -> PathBuf {
    let text =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/pendulum-tiny.toml")).unwrap();
    let path = dir.join("study.toml");
    std::fs::write(&path, edit(text)).unwrap();
    path
}

fn run_dir(out: &Path) -> PathBuf {
    out.join("pendulum-tiny/base/default/seed-0")
}

/// Every file under `dir` with its bytes, to show that nothing changed.
fn snapshot(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() { stack.push(p) } else { out.push((p.clone(), std::fs::read(&p).unwrap())) }
        }
    }
    out.sort();
    out
}

/// Train the tiny study (600 steps) into `out`; with `kill`, SIGKILL it once a checkpoint with a
/// replay buffer exists (a partial run).
fn train(file: &Path, out: &Path, kill: bool) {
    let args = ["train", file.to_str().unwrap(), "--steps", "600", "--out", out.to_str().unwrap()];
    let mut child = Command::new(env!("CARGO_BIN_EXE_mmrl")).args(args).stderr(Stdio::null()).spawn().unwrap();
    let mut killed = false;
    let t0 = Instant::now();
    while kill && t0.elapsed() < Duration::from_secs(300) && child.try_wait().unwrap().is_none() {
        if run_dir(out).join("checkpoint/replay.bin").is_file() {
            child.kill().unwrap();
            killed = true;
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let status = child.wait().unwrap();
    if kill {
        assert!(killed, "no checkpoint appeared before the run ended");
    } else {
        assert!(status.success());
    }
}

fn resume(file: &Path, out: &Path) -> (bool, String) {
    let (ok, _, err) =
        mmrl(&["train", file.to_str().unwrap(), "--steps", "600", "--out", out.to_str().unwrap(), "--resume"]);
    (ok, err)
}

#[test]
fn a_device_or_huge_file_is_refused_before_it_is_read() {
    // 1: /dev/zero used to be read whole, forever.
    let t0 = Instant::now();
    let (ok, _, err) = mmrl(&["validate", "/dev/zero"]);
    assert!(!ok && err.contains("/dev/zero") && err.contains("not a regular file"), "{err}");
    assert!(t0.elapsed() < Duration::from_secs(20));
    let dir = tempfile::tempdir().unwrap();
    let big = dir.path().join("big.toml");
    std::fs::write(&big, vec![b'#'; (16 << 20) + 1]).unwrap();
    let (ok, _, err) = mmrl(&["validate", big.to_str().unwrap()]);
    assert!(!ok && err.contains("limited to 16777216 bytes"), "{err}");
}

#[test]
fn os_errors_are_printed_once_with_the_path() {
    // 14: `(os error 2): No such file or directory (os error 2)`.
    let (ok, _, err) = mmrl(&["validate", "no/such/study.toml"]);
    assert!(!ok && err.contains("no/such/study.toml"), "{err}");
    assert_eq!(err.matches("os error 2").count(), 1, "{err}");
}

#[test]
fn command_line_overrides_are_validated_like_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let file = study(dir.path(), |t| t);
    let f = file.to_str().unwrap();
    let out = dir.path().join("runs");
    let o = out.to_str().unwrap();
    // 3: --steps 0 used to panic.
    let (ok, _, err) = mmrl(&["train", f, "--steps", "0", "--out", o]);
    assert!(!ok && err.contains("--steps must be at least 1") && !err.contains("panicked"), "{err}");
    // A --steps inside the random warm-up is refused once, before any run starts, by the check
    // the file's steps passed (SacConfig::check_budget), for train, run and status alike.
    for command in ["train", "run", "status"] {
        let (ok, _, err) = mmrl(&[command, f, "--steps", "150", "--out", o]);
        assert!(!ok && err.contains("--steps 150: variant `base` takes 200 random steps first"), "{command}: {err}");
    }
    assert!(!out.exists(), "nothing was written for a refused budget");
    // 11: --jobs 0, a seed outside the study's range into its own output.
    let (ok, _, err) = mmrl(&["run", f, "--jobs", "0", "--out", o]);
    assert!(!ok && err.contains("--jobs must be at least 1"), "{err}");
    let (ok, _, err) = mmrl(&["train", f, "--seed", "7"]);
    assert!(!ok && err.contains("outside the study's seeds 0..=0") && err.contains("--any-seed"), "{err}");
    // 9: eval with no episodes.
    let (ok, _, err) = mmrl(&["eval", o, "--episodes", "0"]);
    assert!(!ok && err.contains("--episodes must be at least 1"), "{err}");
    assert!(!out.exists(), "no refused command wrote anything");
}

#[test]
fn values_that_make_no_sense_are_refused_at_validation() {
    // 11: no upper bounds; a run that never updates.
    let dir = tempfile::tempdir().unwrap();
    for (edit, expect) in [
        (("seeds = 1", "seeds = 100000000"), "study.seeds: must be at most 10000"),
        (("init_steps = 200", "init_steps = 1200"), "sac.init_steps: 1200 random steps leave no update"),
        (("hidden = [64]", "hidden = [100000]"), "hidden[0]: must be in 1..=16384"),
        (("kind = \"state\"", "kind = \"state\"\nstack = 1000"), "stack: must be in 1..=16"),
    ] {
        let file = study(dir.path(), |t| t.replacen(edit.0, edit.1, 1));
        let (ok, _, err) = mmrl(&["validate", file.to_str().unwrap()]);
        assert!(!ok && err.contains(expect), "{edit:?}: {err}");
    }
    let file = study(dir.path(), |t| t.replace("kind = \"pendulum\"", "kind = \"highway\"\nspeed_limit = 1000000.0"));
    let (ok, _, err) = mmrl(&["validate", file.to_str().unwrap()]);
    assert!(!ok && err.contains("speed_limit: must be a speed in (0, 100] m/s"), "{err}");
}

#[cfg(not(feature = "mujoco"))]
#[test]
fn a_dmc_study_is_refused_at_validation_in_a_build_without_mujoco() {
    // 12: it used to validate and fail only when training started.
    let (ok, _, err) = mmrl(&["validate", "examples/dmc-tiny.toml"]);
    assert!(!ok && err.contains("--features mujoco"), "{err}");
}

#[test]
fn a_finished_run_is_never_silently_replaced_and_resume_needs_a_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let file = study(dir.path(), |t| t);
    let out = dir.path().join("runs");
    let (f, o) = (file.to_str().unwrap(), out.to_str().unwrap());
    // 10: --resume with nothing to resume.
    let (ok, err) = resume(&file, &out);
    assert!(!ok && err.contains("no checkpoint to resume"), "{err}");
    std::fs::create_dir_all(run_dir(&out).join("checkpoint")).unwrap();
    let (ok, err) = resume(&file, &out);
    assert!(!ok && err.contains("no checkpoint to resume"), "an empty checkpoint/: {err}");
    std::fs::create_dir_all(run_dir(&out).join("checkpoint.new")).unwrap();
    let (ok, err) = resume(&file, &out);
    assert!(!ok && err.contains("checkpoint.new/ is an unfinished write"), "{err}");
    std::fs::remove_dir_all(&out).unwrap();
    train(&file, &out, false);
    let before = snapshot(&out);
    // 7: training again without --resume, even with another config, used to replace it.
    let other = study(dir.path(), |t| t.replace("latent = 32", "latent = 16"));
    for f in [f, other.to_str().unwrap()] {
        let (ok, _, err) = mmrl(&["train", f, "--steps", "600", "--out", o]);
        assert!(!ok && err.contains("holds a finished run") && err.contains("--resume"), "{err}");
    }
    assert_eq!(snapshot(&out), before, "the finished run is untouched");
    // 15: another config is not "corrupt", it is another run's.
    let (ok, _, err) = mmrl(&["train", other.to_str().unwrap(), "--steps", "600", "--out", o, "--resume"]);
    assert!(!ok && err.contains("belongs to another run") && !err.contains("corrupt"), "{err}");
}

#[test]
fn damaged_or_edited_checkpoints_are_refused_by_name_and_left_as_they_are() {
    let dir = tempfile::tempdir().unwrap();
    let file = study(dir.path(), |t| t);
    let pristine = dir.path().join("pristine");
    train(&file, &pristine, true);
    let ckpt = run_dir(&pristine).join("checkpoint");
    let copy = |name: &str| {
        let out = dir.path().join(name);
        let _ = std::fs::remove_dir_all(&out);
        std::fs::create_dir_all(run_dir(&out)).unwrap();
        let status = Command::new("cp").arg("-r").arg(&ckpt).arg(run_dir(&out)).status().unwrap();
        assert!(status.success());
        std::fs::copy(run_dir(&pristine).join("config.toml"), run_dir(&out).join("config.toml")).unwrap();
        out
    };
    // 5: one flipped bit in any file; 4: a zeroed replay buffer of the same size.
    for (name, damage) in
        [("params.safetensors", "flip"), ("optimizer.bin", "flip"), ("replay.bin", "flip"), ("replay.bin", "zero")]
    {
        let out = copy(&format!("{name}-{damage}"));
        let p = run_dir(&out).join("checkpoint").join(name);
        let mut bytes = std::fs::read(&p).unwrap();
        if damage == "flip" {
            let at = bytes.len() * 2 / 3;
            bytes[at] ^= 0x10;
        } else {
            bytes.iter_mut().for_each(|b| *b = 0);
        }
        std::fs::write(&p, &bytes).unwrap();
        let before = snapshot(&out);
        let (ok, err) = resume(&file, &out);
        assert!(
            !ok && err.contains(name) && err.contains("SHA-256") && !err.contains("panicked"),
            "{name} {damage}: {err}"
        );
        assert_eq!(snapshot(&out), before, "{name} {damage}: the checkpoint is left as it was");
    }
    // 6: counters edited in state.json.
    let out = copy("step-edited");
    let state = run_dir(&out).join("checkpoint/state.json");
    // Resealed with its own checksum, so the counter check itself is what refuses it (an edit
    // left unsealed is refused by the checksum: tests/reliability_round_two.rs).
    let mut v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&state).unwrap()).unwrap();
    v["step"] = serde_json::json!(99999);
    std::fs::write(&state, v.to_string()).unwrap();
    std::fs::write(state.with_file_name(STATE_CHECKSUM_FILE), sha256_hex(v.to_string().as_bytes())).unwrap();
    let (ok, err) = resume(&file, &out);
    assert!(!ok && err.contains("state.json") && err.contains("step 99999"), "{err}");
    // The untouched copy still resumes and finishes.
    let (ok, err) = resume(&file, &pristine);
    assert!(ok, "{err}");
}

#[test]
fn eval_says_when_a_run_is_partial_and_refuses_non_finite_parameters() {
    let dir = tempfile::tempdir().unwrap();
    let file = study(dir.path(), |t| t);
    let out = dir.path().join("runs");
    train(&file, &out, true);
    let run = run_dir(&out);
    // 13: evaluating a killed run's checkpoint without saying so.
    let (ok, _, err) = mmrl(&["eval", run.to_str().unwrap(), "--episodes", "1"]);
    assert!(ok, "{err}");
    assert!(err.contains("is a partial run (checkpoint at step"), "{err}");
    // ... and report leaving it out without a word.
    let (ok, _, err) = mmrl(&["report", out.join("pendulum-tiny").to_str().unwrap()]);
    assert!(!ok && err.contains("no finished runs") && err.contains("partial"), "{err}");
    // 9: NaN parameters (with a checksum that matches, so only the values are wrong).
    let params = run.join("checkpoint/params.safetensors");
    let mut tensors = load_safetensors(&params).unwrap();
    tensors[0].values[0] = f32::NAN;
    save_safetensors(&params, &tensors).unwrap();
    let state = run.join("checkpoint/state.json");
    let mut v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&state).unwrap()).unwrap();
    v["checksums"]["params.safetensors"] = serde_json::json!(sha256_hex(&std::fs::read(&params).unwrap()));
    std::fs::write(&state, v.to_string()).unwrap();
    std::fs::write(state.with_file_name(STATE_CHECKSUM_FILE), sha256_hex(v.to_string().as_bytes())).unwrap();
    let (ok, _, err) = mmrl(&["eval", run.to_str().unwrap(), "--episodes", "1"]);
    assert!(!ok && err.contains(&tensors[0].name) && err.contains("NaN"), "{err}");
}

fn fabricate(study: &Path, seed: u64, steps: usize) {
    let dir = study.join("GVE/default").join(format!("seed-{seed}"));
    std::fs::create_dir_all(&dir).unwrap();
    let summary = serde_json::json!({
        "dir": dir, "variant": "GVE", "condition": "default", "seed": seed, "steps": steps, "updates": 1,
        "seconds": 1.0,
        "final_eval": { "step": steps, "returns": [1.0], "mean_return": 1.0, "std_return": 0.0,
                        "distances": [], "collisions": [] }
    });
    std::fs::write(dir.join("summary.json"), summary.to_string()).unwrap();
    // The whole curve: one evaluation, the final one (a header-only curve is left out).
    std::fs::write(
        dir.join("eval.csv"),
        format!("step,mean_return,std_return,mean_distance,mean_collisions,episodes\n{steps},1,0,,,1\n"),
    )
    .unwrap();
}

#[test]
fn report_refuses_mixed_budgets_lists_what_it_left_out_and_keeps_the_old_report_on_failure() {
    let dir = tempfile::tempdir().unwrap();
    let study = dir.path().join("demo");
    fabricate(&study, 0, 300);
    fabricate(&study, 1, 300);
    // A damaged summary and a partial run are listed, not silently dropped (13).
    std::fs::create_dir_all(study.join("GVE/default/seed-2")).unwrap();
    std::fs::write(study.join("GVE/default/seed-2/summary.json"), "{\"dir\": ").unwrap();
    std::fs::create_dir_all(study.join("GVE/default/seed-3")).unwrap();
    let s = study.to_str().unwrap();
    let (ok, _, err) = mmrl(&["report", s]);
    assert!(ok, "{err}");
    let md = std::fs::read_to_string(study.join("report.md")).unwrap();
    assert!(
        md.contains("## Left out")
            && md.contains("seed-2`: summary.json is damaged")
            && md.contains("seed-3`: partial"),
        "{md}"
    );
    let before = snapshot(&study);
    // 8: a 10-step run beside 300-step runs of the same cell is not averaged in.
    fabricate(&study, 4, 10);
    let (ok, _, err) = mmrl(&["report", s]);
    assert!(!ok && err.contains("different step budgets") && err.contains("10 steps"), "{err}");
    let mut after = snapshot(&study);
    after.retain(|(p, _)| !p.starts_with(study.join("GVE/default/seed-4")));
    assert_eq!(after, before, "the failed report left the previous one as it was");
}

#[test]
fn impossible_sizes_are_refused_by_the_memory_estimate_before_anything_is_allocated() {
    // 2: `height = width = 100000` validated and `train` aborted in allocation.
    let dir = tempfile::tempdir().unwrap();
    let huge = dir.path().join("huge.toml");
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/quickstart.toml")).unwrap();
    std::fs::write(&huge, text.replace("height = 32\nwidth = 32", "height = 100000\nwidth = 100000")).unwrap();
    let out = dir.path().join("runs");
    for args in [
        vec!["validate", huge.to_str().unwrap()],
        vec!["train", huge.to_str().unwrap(), "--variant", "GVE", "--out", out.to_str().unwrap()],
    ] {
        let (ok, _, err) = mmrl(&args);
        assert!(!ok && err.contains("needs about") && err.contains("the biggest item is the"), "{err}");
        assert!(!err.contains("memory allocation") && !err.contains("panicked"), "{err}");
    }
    assert!(!out.exists(), "no run directory was left behind");
    let big_replay = dir.path().join("replay.toml");
    let text =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/pendulum-tiny.toml")).unwrap();
    std::fs::write(&big_replay, text.replace("replay_capacity = 5000", "replay_capacity = 1000000000000")).unwrap();
    let (ok, _, err) = mmrl(&["validate", big_replay.to_str().unwrap()]);
    assert!(!ok && err.contains("the biggest item is the replay buffer (1000000000000 transitions)"), "{err}");
    let (ok, _, err) = mmrl(&["render", "--env", "highway", "--size", "100000", "--out", out.to_str().unwrap()]);
    assert!(!ok && err.contains("--size 100000") && err.contains("render buffers"), "{err}");
    // A budget of one's own: the shipped quickstart fits 24 GiB but not 0.01 GiB.
    let (ok, out_text, err) = mmrl(&["validate", "examples/quickstart.toml"]);
    assert!(ok && out_text.contains("memory: about"), "{err}");
    let (ok, _, err) = mmrl(&["validate", "examples/quickstart.toml", "--max-memory", "0.01"]);
    assert!(!ok && err.contains("--max-memory"), "{err}");
}

#[test]
fn write_errors_name_their_path_and_a_failed_report_leaves_the_last_one_whole() {
    // 14: a write error used to name no path; a failed report left plots/ without report.csv.
    let dir = tempfile::tempdir().unwrap();
    let file = study(dir.path(), |t| t);
    let blocker = dir.path().join("not-a-dir");
    std::fs::write(&blocker, "a file where the output root should be").unwrap();
    // A file as the output root is refused before anything starts; below it, creating the run
    // directory fails, and the error names the path.
    let (ok, _, err) = mmrl(&["train", file.to_str().unwrap(), "--steps", "300", "--out", blocker.to_str().unwrap()]);
    assert!(!ok && err.contains("--out") && err.contains("not-a-dir: not a directory"), "{err}");
    let below = blocker.join("runs");
    let (ok, _, err) = mmrl(&["train", file.to_str().unwrap(), "--steps", "300", "--out", below.to_str().unwrap()]);
    assert!(!ok && err.contains("not-a-dir"), "{err}");
    assert_eq!(err.matches("os error").count(), 1, "{err}");

    let study_dir = dir.path().join("demo");
    fabricate(&study_dir, 0, 300);
    let s = study_dir.to_str().unwrap();
    assert!(mmrl(&["report", s]).0);
    let report = std::fs::read(study_dir.join("report.md")).unwrap();
    // The swap of plots/ fails (a file stands where the directory was): nothing else changes.
    std::fs::remove_dir_all(study_dir.join("plots")).unwrap();
    std::fs::write(study_dir.join("plots"), "not a directory").unwrap();
    fabricate(&study_dir, 1, 300);
    let (ok, _, err) = mmrl(&["report", s]);
    assert!(!ok && err.contains("plots"), "{err}");
    assert_eq!(std::fs::read(study_dir.join("report.md")).unwrap(), report, "the last report is whole");
    let leftovers: Vec<_> = std::fs::read_dir(&study_dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with(".report-new"))
        .collect();
    assert!(leftovers.is_empty(), "the staging directory is removed");
}
