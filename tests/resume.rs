//! Kill-and-resume: a run killed with SIGKILL and resumed ends with the same results as an
//! uninterrupted one; corrupt or foreign checkpoints are refused and left as they were.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const STEPS: &str = "2400";

fn mmrl() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_mmrl"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

fn train_args(out: &Path) -> Vec<String> {
    ["train", "examples/pendulum-tiny.toml", "--steps", STEPS, "--seed", "3", "--out"]
        .iter()
        .map(|s| s.to_string())
        .chain([out.display().to_string()])
        .collect()
}

fn run_dir(out: &Path) -> PathBuf {
    out.join("pendulum-tiny/base/default/seed-3")
}

/// eval.csv, metrics.csv without timing rows, and the final returns.
fn results(out: &Path) -> (String, Vec<String>, serde_json::Value) {
    let dir = run_dir(out);
    let eval = std::fs::read_to_string(dir.join("eval.csv")).unwrap();
    let metrics = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    let metrics = metrics.lines().filter(|l| !l.contains(",perf/")).map(String::from).collect();
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    (eval, metrics, summary["final_eval"]["returns"].clone())
}

fn checkpoint_step(out: &Path) -> Option<u64> {
    let text = std::fs::read_to_string(run_dir(out).join("checkpoint/state.json")).ok()?;
    serde_json::from_str::<serde_json::Value>(&text).ok()?["step"].as_u64()
}

#[test]
fn a_killed_and_resumed_run_matches_an_uninterrupted_one() {
    let whole = tempfile::tempdir().unwrap();
    let status = mmrl().args(train_args(whole.path())).stderr(Stdio::null()).status().unwrap();
    assert!(status.success());

    let broken = tempfile::tempdir().unwrap();
    let mut child = mmrl().args(train_args(broken.path())).stderr(Stdio::null()).spawn().unwrap();
    let t0 = Instant::now();
    let mut killed_at = None;
    while t0.elapsed() < Duration::from_secs(120) {
        if let Some(step) = checkpoint_step(broken.path()).filter(|&s| s >= 400) {
            child.kill().unwrap(); // SIGKILL
            killed_at = Some(step);
            break;
        }
        if child.try_wait().unwrap().is_some() {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let _ = child.wait();
    let killed_at = killed_at.expect("a checkpoint appeared before the run ended");
    assert!(killed_at < 2400, "killed mid-run (checkpoint at step {killed_at})");

    let out = mmrl().args(train_args(broken.path())).arg("--resume").output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("resuming at step"));
    let (a, b) = (results(whole.path()), results(broken.path()));
    assert_eq!(a.0, b.0, "eval.csv");
    assert_eq!(a.1, b.1, "metrics.csv");
    assert_eq!(a.2, b.2, "final returns");

    // Resuming a finished run does not rerun it.
    let out = mmrl().args(train_args(broken.path())).arg("--resume").output().unwrap();
    assert!(out.status.success());
    assert!(!String::from_utf8_lossy(&out.stderr).contains("step 1000/"));
}

#[test]
fn corrupt_and_foreign_checkpoints_are_refused_and_left_alone() {
    let out = tempfile::tempdir().unwrap();
    // A run stopped after its first checkpoint: train 400 steps of a 2400-step budget? Use the
    // full run and then damage its checkpoint.
    let status = mmrl().args(train_args(out.path())).stderr(Stdio::null()).status().unwrap();
    assert!(status.success());
    let ckpt = run_dir(out.path()).join("checkpoint/params.safetensors");
    let bytes = std::fs::read(&ckpt).unwrap();
    std::fs::write(&ckpt, &bytes[..bytes.len() / 2]).unwrap();
    let state = run_dir(out.path()).join("checkpoint/state.json");
    let text = std::fs::read_to_string(&state).unwrap().replace("\"finished\":true", "\"finished\":false");
    std::fs::write(&state, &text).unwrap();
    // Resealed, so the damaged parameters are what is refused.
    let sum = state.with_file_name(mmrl::experiment::checkpoint::STATE_CHECKSUM_FILE);
    std::fs::write(sum, mmrl::experiment::checkpoint::sha256_hex(text.as_bytes())).unwrap();
    let damaged = std::fs::read(&ckpt).unwrap();
    let res = mmrl().args(train_args(out.path())).arg("--resume").output().unwrap();
    assert!(!res.status.success());
    let err = String::from_utf8_lossy(&res.stderr);
    assert!(err.contains("params.safetensors") && err.contains("corrupt"), "{err}");
    assert_eq!(std::fs::read(&ckpt).unwrap(), damaged, "the failed attempt wrote nothing over it");

    // Another config (another step budget) is refused by its hash.
    let mut args = train_args(out.path());
    args[3] = "3000".into();
    let res = mmrl().args(&args).arg("--resume").output().unwrap();
    assert!(!res.status.success());
    assert!(
        String::from_utf8_lossy(&res.stderr).contains("different config"),
        "{}",
        String::from_utf8_lossy(&res.stderr)
    );
}

#[test]
fn a_run_directory_locked_by_a_live_process_is_refused_and_left_as_it_was() {
    let out = tempfile::tempdir().unwrap();
    let dir = run_dir(out.path());
    std::fs::create_dir_all(&dir).unwrap();
    let mut holder = Command::new("sleep").arg("60").spawn().unwrap();
    let host = mmrl::experiment::run_lock::host_name();
    let lock = format!("pid {}\nhost {host}\n", holder.id());
    std::fs::write(dir.join("lock"), &lock).unwrap();
    let output = mmrl().args(train_args(out.path())).output().unwrap();
    holder.kill().unwrap();
    holder.wait().unwrap();
    let err = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success(), "{err}");
    assert!(err.contains(&format!("is being trained by process {} on {host}", holder.id())), "{err}");
    assert!(err.contains("delete") && err.contains("lock"), "{err}");
    let mut names: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name()).collect();
    names.sort();
    assert_eq!(names, vec![std::ffi::OsString::from("lock")], "nothing else written");
    assert_eq!(std::fs::read_to_string(dir.join("lock")).unwrap(), lock, "the holder's lock untouched");
}
