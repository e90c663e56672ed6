//! `mmrl run --reuse DIR`: a study adopts another study's finished run only where the two train
//! the same numbers, and what it adopts is what training it again gives.

use mmrl::experiment::provenance::without_provenance;
use std::path::Path;
use std::process::{Command, Output};

fn mmrl(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mmrl")).args(args).output().unwrap()
}

/// A tiny pendulum study named `name` with conditions `default` and the given variants.
fn study(name: &str, variants: &str) -> String {
    format!(
        "[study]\nname = \"{name}\"\nseeds = 1\nsteps = 300\neval_every = 150\neval_episodes = 1\n\
         final_eval_episodes = 1\ncheckpoint_every = 150\n\
         [env]\nkind = \"pendulum\"\n[[modality]]\nkind = \"state\"\n\
         [encoder]\nkind = \"mlp\"\nhidden = [16]\nlatent = 8\n[value]\nkind = \"gve\"\nhidden = [16]\n\
         [sac]\nbatch_size = 16\ninit_steps = 100\nreplay_capacity = 1000\nactor_hidden = [16]\n\
         aux = {{ hidden = 16 }}\n{variants}"
    )
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn final_returns(run: &Path) -> serde_json::Value {
    let summary: serde_json::Value = serde_json::from_str(&read(&run.join("summary.json"))).unwrap();
    summary["final_eval"]["returns"].clone()
}

#[test]
fn an_identical_run_is_adopted_and_equals_training_it_again() {
    let dir = tempfile::tempdir().unwrap();
    let (source_file, file) = (dir.path().join("source.toml"), dir.path().join("ablation.toml"));
    std::fs::write(&source_file, study("source", "[[variant]]\nname = \"base\"\n")).unwrap();
    // `renamed` is `base` under another name; `faster` changes the critic's learning rate.
    let variants = "[[variant]]\nname = \"renamed\"\n[[variant]]\nname = \"faster\"\nsac = { critic_lr = 0.003 }\n";
    std::fs::write(&file, study("ablation", variants)).unwrap();
    let (out, fresh) = (dir.path().join("runs"), dir.path().join("fresh"));
    let (out_s, fresh_s) = (out.to_str().unwrap(), fresh.to_str().unwrap());

    let o = mmrl(&["run", source_file.to_str().unwrap(), "--out", out_s, "--no-report"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let source_dir = out.join("source").to_str().unwrap().to_string();
    let o = mmrl(&["run", file.to_str().unwrap(), "--out", out_s, "--no-report", "--reuse", &source_dir]);
    let log = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{log}");
    assert!(log.contains("--reuse: 1 run(s) adopted"), "{log}");

    let source = out.join("source/base/default/seed-0");
    // Every run records where its numbers came from.
    let summary: serde_json::Value = serde_json::from_str(&read(&source.join("summary.json"))).unwrap();
    let p = &summary["provenance"];
    for field in
        ["mmrl_version", "git_commit", "git_dirty", "binary_sha256", "rustc", "cpu_model", "cpu_id", "host", "started"]
    {
        assert!(p[field].as_str().is_some_and(|v| !v.is_empty()), "{field}: {summary}");
    }
    assert_eq!(p["binary_sha256"].as_str().unwrap().len(), 64, "{summary}");
    // The CPU as separate fields: vendor, family, model, stepping and cpu0's caches.
    for field in ["vendor", "family", "model", "stepping"] {
        assert!(p["cpu"][field].as_str().is_some_and(|v| !v.is_empty()), "cpu.{field}: {summary}");
    }
    assert!(p["cpu"]["caches"].is_array(), "{summary}");
    if std::path::Path::new("/proc/cpuinfo").is_file() && cfg!(target_arch = "x86_64") {
        assert_ne!(p["cpu"]["family"], "unknown", "{summary}");
    }
    assert!(p["finished"].as_str().unwrap() >= p["started"].as_str().unwrap());
    assert!(p["isa"]["gemm"].is_string() && p["isa"]["burn_simd"].is_string() && p["isa"]["conv"].is_string());
    assert!(p["threads"].as_u64().unwrap() >= 1 && p["first_step"] == 1);
    assert!(read(&source.join("config.toml")).contains("\n# provenance: mmrl 0.1.0 commit "));
    let adopted = out.join("ablation/renamed/default/seed-0");
    let trained = out.join("ablation/faster/default/seed-0");
    assert!(read(&adopted.join("reused-from.txt")).starts_with(source.to_str().unwrap()));
    assert!(!trained.join("reused-from.txt").exists(), "a changed config trains");
    assert!(trained.join("summary.json").is_file());
    assert!(!adopted.join("checkpoint").exists());
    // Byte for byte: the adopted files are the source's (the report takes the variant name from
    // the directory; reused-from.txt names it too).
    for file in ["summary.json", "eval.csv", "metrics.csv"] {
        assert_eq!(std::fs::read(adopted.join(file)).unwrap(), std::fs::read(source.join(file)).unwrap(), "{file}");
    }
    assert!(read(&adopted.join("reused-from.txt")).contains("variant here: renamed"));

    // Training the renamed arm from scratch gives what was adopted: the rule is sound.
    let o = mmrl(&["run", file.to_str().unwrap(), "--out", fresh_s, "--no-report", "--only", "variant=renamed"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let retrained = fresh.join("ablation/renamed/default/seed-0");
    assert_eq!(read(&retrained.join("eval.csv")), read(&adopted.join("eval.csv")));
    let config = |run: &Path| without_provenance(&read(&run.join("config.toml")));
    assert_eq!(config(&retrained), config(&adopted));
    assert_eq!(final_returns(&retrained), final_returns(&adopted));
    assert_ne!(final_returns(&trained), final_returns(&adopted), "the changed arm trained its own numbers");

    // The adopted run counts as this study's own finished run.
    let o = mmrl(&["status", file.to_str().unwrap(), "--out", out_s]);
    let text = String::from_utf8_lossy(&o.stdout).to_string() + &String::from_utf8_lossy(&o.stderr);
    assert!(text.contains("2 done"), "{text}");
}

#[test]
fn a_reuse_directory_that_does_not_exist_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("s.toml");
    std::fs::write(&file, study("s", "[[variant]]\nname = \"base\"\n")).unwrap();
    let missing = dir.path().join("nowhere");
    let out = dir.path().join("runs");
    let o =
        mmrl(&["run", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--reuse", missing.to_str().unwrap()]);
    assert!(!o.status.success());
    let log = String::from_utf8_lossy(&o.stderr);
    // The OS's own words (a symlink loop says so too, not "not a directory").
    assert!(log.contains("--reuse") && log.contains("nowhere") && log.contains("No such file or directory"), "{log}");
    assert!(!out.exists(), "nothing written");
}
