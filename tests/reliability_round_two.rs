//! Bad input, round two (issue "Reliability, round two"), met through the binary: numeric
//! arguments that used to panic or wrap, an empty `--only`, `status --out` on a file, `eval` of a
//! run without a checkpoint, and the temporary files a killed trainer leaves behind.

use std::path::{Path, PathBuf};
use std::process::Command;

fn mmrl_env(args: &[&str], env: &[(&str, &str)]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_mmrl"))
        .args(args)
        .envs(env.iter().copied())
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    (out.status.success(), text)
}

fn mmrl(args: &[&str]) -> (bool, String) {
    mmrl_env(args, &[])
}

/// The tiny pendulum study, shortened, in `dir`.
fn study(dir: &Path) -> PathBuf {
    let text =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/pendulum-tiny.toml")).unwrap();
    let path = dir.join("study.toml");
    std::fs::write(&path, text).unwrap();
    path
}

/// The tiny study trained for 300 steps under `dir/runs`: (study file, runs root, run directory).
fn trained_run(dir: &Path) -> (PathBuf, PathBuf, PathBuf) {
    let file = study(dir);
    let out = dir.join("runs");
    let (ok, text) = mmrl(&["train", file.to_str().unwrap(), "--steps", "300", "--out", out.to_str().unwrap()]);
    assert!(ok, "{text}");
    let run = out.join("pendulum-tiny/base/default/seed-0");
    (file, out, run)
}

#[test]
fn numeric_arguments_beyond_their_range_are_refused_or_harmless_never_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let file = study(dir.path());
    let (f, out) = (file.to_str().unwrap(), dir.path().join("runs"));
    let out = out.to_str().unwrap();
    // 19: --steps above study.steps' bound.
    let (ok, text) = mmrl(&["train", f, "--steps", "2000000000", "--out", out]);
    assert!(!ok && text.contains("--steps must be at most 1000000000"), "{text}");
    // 19: --gif-steps that would wrap.
    let (ok, text) = mmrl(&["eval", out, "--gif", "x.gif", "--gif-steps", "18446744073709551615"]);
    assert!(!ok && text.contains("--gif-steps must be at most") && !text.contains("panicked"), "{text}");
    // 4: a --no-start-after window the clock cannot hold is no deadline (and no panic); a
    // validation error elsewhere (here --jobs 0) is what ends it, so nothing trains.
    for window in ["18446744073709551615s", "9223372036854775807s"] {
        let (ok, text) = mmrl(&["run", f, "--out", out, "--no-start-after", window, "--jobs", "0"]);
        assert!(!ok && !text.contains("panicked") && text.contains("--jobs must be at least 1"), "{window}: {text}");
    }
}

#[test]
fn an_absurd_thread_count_is_capped_with_a_warning() {
    // 5: RAYON_NUM_THREADS=100000 used to spawn threads for a minute, then panic.
    let (ok, text) = mmrl_env(&["validate", "examples/pendulum-tiny.toml"], &[("RAYON_NUM_THREADS", "100000")]);
    assert!(ok, "{text}");
    assert!(text.contains("warning: RAYON_NUM_THREADS=100000 is more than") && text.contains("; using "), "{text}");
}

#[test]
fn an_empty_only_and_a_file_as_out_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let file = study(dir.path());
    let f = file.to_str().unwrap();
    // 17: `--only "$UNSET"` used to train the whole matrix.
    let (ok, text) = mmrl(&["run", f, "--out", dir.path().join("runs").to_str().unwrap(), "--only", ""]);
    assert!(!ok && text.contains("names no key=value"), "{text}");
    assert!(!dir.path().join("runs").exists(), "nothing trained");
    // 16: `status --out <a regular file>` used to list every run as missing, exit 0.
    let (ok, text) = mmrl(&["status", f, "--out", f]);
    assert!(!ok && text.contains("not a directory"), "{text}");
    // The same check for the commands that train, in the one request they all build, before
    // anything starts (--until-decided included).
    for args in [&["train", f][..], &["run", f][..], &["run", f, "--until-decided"][..]] {
        let (ok, text) = mmrl(&[args, &["--out", f]].concat());
        assert!(!ok && text.contains("--out") && text.contains("not a directory"), "{args:?}: {text}");
        let (ok, text) = mmrl(&[args, &["--out", dir.path().join("runs").to_str().unwrap(), "--steps", "0"]].concat());
        assert!(!ok && text.contains("--steps must be at least 1"), "{args:?}: {text}");
    }
    assert!(!dir.path().join("runs").exists(), "nothing trained");
}

#[test]
fn eval_of_a_run_without_a_checkpoint_says_so_and_a_rerun_clears_stale_temporaries() {
    let dir = tempfile::tempdir().unwrap();
    let (file, out, run) = trained_run(dir.path());
    let (f, o) = (file.to_str().unwrap(), out.to_str().unwrap());
    // 12: what a trainer killed mid-write leaves: rerunning (here a resume of the finished run)
    // removes it.
    for stale in [run.join(".progress.txt.tmp-4242"), run.join("checkpoint/.state.json.tmp-4242")] {
        std::fs::write(&stale, "half written").unwrap();
    }
    let (ok, text) = mmrl(&["train", f, "--steps", "300", "--out", o, "--resume"]);
    assert!(ok, "{text}");
    assert!(!run.join(".progress.txt.tmp-4242").exists() && !run.join("checkpoint/.state.json.tmp-4242").exists());
    // 9: a run stopped before its first checkpoint: the directory has a config, no checkpoint.
    std::fs::remove_dir_all(run.join("checkpoint")).unwrap();
    let _ = std::fs::remove_dir_all(run.join("checkpoint.old"));
    let (ok, text) = mmrl(&["eval", run.to_str().unwrap(), "--episodes", "1"]);
    assert!(!ok && text.contains("no checkpoint yet"), "{text}");
    assert!(!text.contains("No such file"), "{text}");
}

#[test]
fn a_copied_run_directory_is_not_counted_as_a_second_seed() {
    let dir = tempfile::tempdir().unwrap();
    let (_, out, _) = trained_run(dir.path());
    // 6: `seed-1` holding seed 0's run used to report as "(2)" seeds.
    let seeds = out.join("pendulum-tiny/base/default");
    let copy = Command::new("cp").arg("-r").arg(seeds.join("seed-0")).arg(seeds.join("seed-1")).status().unwrap();
    assert!(copy.success());
    let (ok, text) = mmrl(&["report", out.join("pendulum-tiny").to_str().unwrap()]);
    assert!(!ok && text.contains("both hold base / default seed 0") && text.contains("seed-1"), "{text}");
    assert!(text.contains("the same config: a copy"), "{text}");
    assert!(!out.join("pendulum-tiny/report.md").exists(), "nothing written");
    // The copy relabelled as seed 1 (summary and config header) counts as a second seed of the
    // same config; with a config that trains otherwise it is refused, naming both configs.
    let relabel = |config_edit: &dyn Fn(&str) -> String| {
        let summary_path = seeds.join("seed-1/summary.json");
        let mut summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&summary_path).unwrap()).unwrap();
        summary["seed"] = serde_json::json!(1);
        std::fs::write(&summary_path, serde_json::to_string_pretty(&summary).unwrap()).unwrap();
        let config_path = seeds.join("seed-1/config.toml");
        let config = std::fs::read_to_string(&config_path).unwrap().replace("/ seed 0 /", "/ seed 1 /");
        std::fs::write(&config_path, config_edit(&config)).unwrap();
    };
    relabel(&|c: &str| c.to_string());
    let (ok, text) = mmrl(&["report", out.join("pendulum-tiny").to_str().unwrap()]);
    assert!(ok, "{text}");
    relabel(&|c: &str| c.replacen("batch_size = 64", "batch_size = 32", 1));
    let (ok, text) = mmrl(&["report", out.join("pendulum-tiny").to_str().unwrap()]);
    assert!(!ok && text.contains("base / default: its seeds were trained from different configs"), "{text}");
}

#[test]
fn the_seed_guard_sees_the_study_s_own_output_however_it_is_spelled() {
    let dir = tempfile::tempdir().unwrap();
    let text =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/pendulum-tiny.toml")).unwrap();
    let out = dir.path().join("runs");
    let file = dir.path().join("study.toml");
    std::fs::write(&file, text.replace("[study]", &format!("[study]\noutput = \"{}\"", out.display()))).unwrap();
    // 8: `--out` spelling out the study's own output (here with a `.` in it) used to pass the guard,
    // and report then averaged seed 7 with seed 0.
    let spelled = format!("{}/./runs", dir.path().display());
    let (ok, text) = mmrl(&["train", file.to_str().unwrap(), "--seed", "7", "--steps", "300", "--out", &spelled]);
    assert!(!ok && text.contains("--seed 7 is outside the study's seeds"), "{text}");
    // Another directory stands alone and is allowed.
    let other = dir.path().join("elsewhere");
    let (ok, text) =
        mmrl(&["train", file.to_str().unwrap(), "--seed", "7", "--steps", "300", "--out", other.to_str().unwrap()]);
    assert!(ok, "{text}");
}

#[test]
fn status_calls_a_checkpoint_damaged_where_run_would_refuse_it() {
    let dir = tempfile::tempdir().unwrap();
    let (file, out, run) = trained_run(dir.path());
    let (f, o) = (file.to_str().unwrap(), out.to_str().unwrap());
    // A partial run (no summary) stopped long ago (no fresh progress) whose checkpoint state is
    // cut short.
    std::fs::remove_file(run.join("summary.json")).unwrap();
    let _ = std::fs::remove_file(run.join("progress.txt"));
    let state = run.join("checkpoint/state.json");
    let text = std::fs::read_to_string(&state).unwrap();
    std::fs::write(&state, &text[..text.len() / 2]).unwrap();
    let (_, status) = mmrl(&["status", f, "--out", o, "--steps", "300"]);
    // 13: it used to say "partial: no checkpoint yet" and count 0 damaged.
    assert!(status.contains("damaged") && status.contains("checkpoint"), "{status}");
    assert!(status.contains("1 from another config or damaged"), "{status}");
    let (ok, run_text) = mmrl(&["run", f, "--out", o, "--steps", "300"]);
    assert!(!ok, "run refuses it too: {run_text}");
}

#[test]
fn written_variants_are_capped_as_grids_are() {
    // 15: 10,001 written [[variant]]s used to be accepted (and validation grew quadratically).
    let dir = tempfile::tempdir().unwrap();
    let mut text =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/pendulum-tiny.toml")).unwrap();
    for i in 0..10_001 {
        text.push_str(&format!("\n[[variant]]\nname = \"v{i}\"\n"));
    }
    let file = dir.path().join("many.toml");
    std::fs::write(&file, text).unwrap();
    let t0 = std::time::Instant::now();
    let (ok, out) = mmrl(&["validate", file.to_str().unwrap()]);
    assert!(!ok && out.contains("10001 [[variant]]s, more than 10000"), "{out}");
    eprintln!("refused in {:?}", t0.elapsed());
}

#[test]
fn widths_are_bounded_and_the_memory_estimate_counts_parameters() {
    let dir = tempfile::tempdir().unwrap();
    let base = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/mini/main.toml")).unwrap();
    let check = |edit: &dyn Fn(&str) -> String, args: &[&str]| {
        let file = dir.path().join("s.toml");
        std::fs::write(&file, edit(&base)).unwrap();
        let mut a = vec!["validate", file.to_str().unwrap()];
        a.extend_from_slice(args);
        mmrl(&a)
    };
    // 1, 2: widths that validated and then aborted in allocation.
    for (edit, place) in [
        ("[sac]\naux = { hidden = 100000000 }\n", "sac.aux.hidden: must be in 1..=16384"),
        ("[encoder]\nkind = \"sac-ae\"\nlatent = 100000\n", "encoder.latent: must be in 1..=16384"),
        ("[fusion]\nkind = \"fc-concat\"\nlatent = 1000000\n", "fusion.latent: must be in 1..=16384"),
        ("[fusion]\nkind = \"transfuser\"\nlayers = 1000000\n", "fusion.layers: must be in 1..=64"),
        ("[fusion]\nkind = \"transfuser\"\nexpansion = 1000000\n", "fusion.expansion: must be in 1..=64"),
        ("[fusion]\nkind = \"efnet\"\nexpansion = 1000000\n", "fusion.expansion: must be in 1..=64"),
        ("[fusion]\nkind = \"efnet\"\nlatent = 1000000\n", "fusion.latent: must be in 1..=16384"),
    ] {
        let section = edit.lines().next().unwrap();
        let replace = |t: &str| {
            let start = t.find(&format!("{section}\n")).unwrap();
            let end = t[start + section.len() + 1..].find("\n\n").map_or(t.len(), |e| start + section.len() + 1 + e);
            format!("{}{}{}", &t[..start], edit, &t[end..])
        };
        let (ok, text) = check(&replace, &[]);
        assert!(!ok && text.contains(place), "{edit}: {text}");
    }
    // Legal but wide: the parameters (weight, gradient, Adam's moments, target copies) are counted
    // and can be what the budget refuses.
    let wide = |t: &str| t.replace("[encoder]\nkind = \"sac-ae\"\n", "[encoder]\nkind = \"sac-ae\"\nlatent = 16384\n");
    let (ok, text) = check(&wide, &["--max-memory", "2"]);
    assert!(!ok && text.contains("the biggest item is the parameters ("), "{text}");
    // The fusion's and the value estimator's layers count too: 16384-wide critics (about 2.2e9
    // parameters) used to print "about 0.0 GiB".
    let wide_value = |t: &str| {
        t.replace("[fusion]\nkind = \"fc-concat\"\n", "[fusion]\nkind = \"fc-concat\"\nlatent = 16384\n")
            .replace("[value]\nkind = \"have\"\n", "[value]\nkind = \"have\"\nhidden = [16384, 16384]\n")
    };
    let (ok, text) = check(&wide_value, &["--max-memory", "1000"]);
    assert!(ok, "{text}");
    let gib: f64 = text
        .split("memory: about ")
        .nth(1)
        .and_then(|t| t.split(" GiB").next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no memory line: {text}"));
    assert!(gib > 30.0, "2.2e9 parameters at 20 bytes each are over 40 GiB, estimated {gib} GiB: {text}");
    let (ok, text) = check(&wide_value, &["--max-memory", "16"]);
    assert!(!ok && text.contains("the biggest item is the parameters ("), "{text}");
}

#[test]
fn the_memory_budget_is_the_process_limit_where_that_is_smaller() {
    // 18: under `ulimit -v` a replay of several GiB used to pass the check against the machine's
    // memory and then abort in allocation.
    let dir = tempfile::tempdir().unwrap();
    let base = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/mini/main.toml")).unwrap();
    let file = dir.path().join("s.toml");
    std::fs::write(&file, base.replace("replay_capacity = 10000", "replay_capacity = 3000000")).unwrap();
    let machine = mmrl(&["validate", file.to_str().unwrap()]);
    let limited = Command::new("sh")
        .arg("-c")
        .arg(format!("ulimit -v 4194304 && exec '{}' validate '{}'", env!("CARGO_BIN_EXE_mmrl"), file.display()))
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&limited.stderr);
    assert!(machine.0, "the machine (24 GiB) holds it: {}", machine.1);
    assert!(!limited.status.success(), "{text}");
    assert!(text.contains("more than the 4.0 GiB available (the process's address-space limit (ulimit -v))"), "{text}");
    assert!(text.contains("replay buffer (3000000 transitions)"), "{text}");
}

#[test]
fn an_edited_state_json_is_refused_by_its_own_checksum() {
    // 7: editing only the episode count (or the generator's position) used to resume, with
    // silently different numbers.
    let dir = tempfile::tempdir().unwrap();
    let (file, out, run) = trained_run(dir.path());
    std::fs::remove_file(run.join("summary.json")).unwrap();
    let state = run.join("checkpoint/state.json");
    assert_eq!(std::fs::read_to_string(run.join("checkpoint/state.json.sha256")).unwrap().len(), 64);
    let mut v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&state).unwrap()).unwrap();
    v["episode"] = serde_json::json!(v["episode"].as_u64().unwrap() + 1);
    v["finished"] = serde_json::json!(false);
    std::fs::write(&state, v.to_string()).unwrap();
    let (ok, text) =
        mmrl(&["train", file.to_str().unwrap(), "--steps", "300", "--out", out.to_str().unwrap(), "--resume"]);
    assert!(!ok && text.contains("state.json") && text.contains("its own SHA-256 does not match"), "{text}");
}

#[test]
fn output_paths_write_through_devices_and_symlinks() {
    // 3: `eval --trace /dev/full` used to exit 0 and replace the device node with a regular file;
    // `--trace` onto a symlink replaced the link.
    let dir = tempfile::tempdir().unwrap();
    let (_, _, run) = trained_run(dir.path());
    let r = run.to_str().unwrap();
    let (ok, text) = mmrl(&["eval", r, "--episodes", "1", "--trace", "/dev/full"]);
    assert!(!ok && text.contains("cannot write /dev/full") && text.contains("No space left"), "{text}");
    use std::os::unix::fs::FileTypeExt;
    assert!(std::fs::metadata("/dev/full").unwrap().file_type().is_char_device(), "the device is still a device");
    let (target, link) = (dir.path().join("trace.csv"), dir.path().join("link.csv"));
    std::fs::write(&target, "old").unwrap();
    std::os::unix::fs::symlink(&target, &link).unwrap();
    let (ok, text) = mmrl(&["eval", r, "--episodes", "1", "--trace", link.to_str().unwrap()]);
    assert!(ok, "{text}");
    assert!(std::fs::symlink_metadata(&link).unwrap().file_type().is_symlink(), "the link stays a link");
    assert!(
        std::fs::read_to_string(&target).unwrap().starts_with("episode,step,"),
        "the trace went to the link's target"
    );
    // A FIFO is written through (read by a thread here).
    let fifo = dir.path().join("fifo");
    assert!(Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    let reader = {
        let fifo = fifo.clone();
        std::thread::spawn(move || std::fs::read_to_string(fifo).unwrap())
    };
    let (ok, text) = mmrl(&["eval", r, "--episodes", "1", "--trace", fifo.to_str().unwrap()]);
    assert!(ok, "{text}");
    assert!(reader.join().unwrap().starts_with("episode,step,"));
    assert!(std::fs::metadata(&fifo).unwrap().file_type().is_fifo(), "the FIFO is still a FIFO");
}
