//! Provenance for every run's `summary.json` (`src/experiment/run/provenance.rs`): the git commit
//! and whether the tree had uncommitted changes, and the compiler's version, as compile-time
//! environment variables (`MMRL_GIT_COMMIT`, `MMRL_GIT_DIRTY`, `MMRL_RUSTC`; "unknown" outside
//! a git checkout).
//!
//! With the `mujoco` feature: link mmrl's binaries with an rpath to the MuJoCo library, so they
//! find it at run time (the `mmrl-dmc` crate's build script records the directory for the env).

use std::process::Command;

fn output(cmd: &str, args: &[&str]) -> Option<String> {
    let out = Command::new(cmd).args(args).output().ok()?;
    out.status.success().then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn provenance() {
    // Rebuilt when a commit is made, the index or the sources change (the dirty flag follows).
    for path in [".git/HEAD", ".git/index", "src", "plugins", "Cargo.toml", "Cargo.lock", "build.rs"] {
        println!("cargo::rerun-if-changed={path}");
    }
    let commit = output("git", &["rev-parse", "HEAD"]).unwrap_or_else(|| "unknown".into());
    // Tracked files only: untracked run outputs and scratch files do not make a build dirty;
    // `--no-optional-locks` so that asking does not rewrite the index (which would rerun this).
    let dirty = match output("git", &["--no-optional-locks", "status", "--porcelain", "--untracked-files=no"]) {
        Some(s) => if s.is_empty() { "false" } else { "true" }.to_string(),
        None => "unknown".into(),
    };
    let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into());
    let version = output(&rustc, &["--version"]).unwrap_or_else(|| "unknown".into());
    println!("cargo::rustc-env=MMRL_GIT_COMMIT={commit}");
    println!("cargo::rustc-env=MMRL_GIT_DIRTY={dirty}");
    println!("cargo::rustc-env=MMRL_RUSTC={version}");
}

fn main() {
    provenance();
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if std::env::var_os("CARGO_FEATURE_MUJOCO").is_none() {
        return;
    }
    match std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        Ok(dir) if !dir.is_empty() => {
            println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
        }
        _ => println!(
            "cargo::warning=feature `mujoco` without MUJOCO_DYNAMIC_LINK_DIR: run scripts/setup-mujoco.sh and export the directory it prints"
        ),
    }
}
