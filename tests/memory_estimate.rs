//! The memory estimate (`experiment::memory::estimate`, what `mmrl validate` prints and every
//! command checks against the machine) is an upper bound: for every fusion and value kind, both
//! image encoders and the vector one, at 32 and 64 px with batch 64, the peak resident memory of a
//! short `mmrl train` (a few updates after the warm-up; the kernel's `ru_maxrss` of the child)
//! stays under the estimate. Transfuser at 64 px used to peak at twice its estimate.

use std::path::Path;
use std::process::{Command, Stdio};

/// A highway study of RGB + events at `side` px, batch 64, six updates after 100 warm-up steps.
fn study(side: usize, encoder: &str, fusion: &str, value: &str) -> String {
    format!(
        "[study]\nname = \"mem\"\nseeds = 1\nsteps = 106\neval_every = 106\neval_episodes = 1\n\
         final_eval_episodes = 1\ncheckpoint_every = 106\n[env]\nkind = \"highway\"\nepisode_length = 50\n\
         [[modality]]\nkind = \"rgb\"\nheight = {side}\nwidth = {side}\n\
         [[modality]]\nkind = \"events\"\nheight = {side}\nwidth = {side}\n\
         [encoder]\nkind = \"{encoder}\"\n[fusion]\nkind = \"{fusion}\"\n[value]\nkind = \"{value}\"\n\
         [sac]\nbatch_size = 64\ninit_steps = 100\nreplay_capacity = 1000\nstart_burst = false\n"
    )
}

/// The estimate's total for the study file's first variant, in bytes.
fn estimate(file: &Path) -> u64 {
    let study = mmrl::config::load_study(file).unwrap();
    mmrl::experiment::memory::estimate(&study.variants[0]).iter().map(|i| i.bytes).sum()
}

/// Train `file` in a child process; its peak resident memory in bytes.
fn peak_rss(file: &Path, out: &Path, extra: &[&str]) -> u64 {
    let log = out.with_extension("log");
    let child = Command::new(env!("CARGO_BIN_EXE_mmrl"))
        .args(["train", file.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .args(extra)
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&log).unwrap())
        .spawn()
        .unwrap();
    let pid = child.id() as libc::pid_t;
    let mut status = 0;
    // SAFETY: an all-zero rusage is a valid value of the plain C struct wait4 fills in.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: wait4 writes the status and the child's resource usage into the two locals; the
    // child is ours and not yet waited for (std's `Child` is dropped without waiting).
    let reaped = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    assert_eq!(reaped, pid, "wait4 failed");
    let ok = libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0;
    assert!(ok, "{} failed: {}", file.display(), std::fs::read_to_string(&log).unwrap_or_default());
    drop(child);
    // Linux reports ru_maxrss in KiB.
    usage.ru_maxrss as u64 * 1024
}

#[test]
fn the_estimate_is_an_upper_bound_of_the_peak_memory_for_every_plugin_kind() {
    let dir = tempfile::tempdir().unwrap();
    let cases: &[(usize, &str, &str, &str)] = &[
        (64, "conv4", "concat", "have"),
        (64, "conv4", "fc-concat", "have"),
        (64, "conv4", "transfuser", "have"),
        (64, "conv4", "efnet", "have"),
        (64, "sac-ae", "transfuser", "gve"),
        (64, "sac-ae", "concat", "gve"),
        (64, "sac-ae", "concat", "lve"),
        (64, "sac-ae", "concat", "direct-mean"),
        (64, "sac-ae", "concat", "uni-level"),
        (32, "sac-ae", "transfuser", "have"),
        (32, "sac-ae", "efnet", "lve"),
    ];
    let mut table = Vec::new();
    for (k, &(side, encoder, fusion, value)) in cases.iter().enumerate() {
        let file = dir.path().join(format!("case-{k}.toml"));
        std::fs::write(&file, study(side, encoder, fusion, value)).unwrap();
        let (bound, peak) = (estimate(&file), peak_rss(&file, &dir.path().join(format!("runs-{k}")), &[]));
        table.push((format!("{side} px {encoder} {fusion} {value}"), peak, bound));
    }
    // The vector encoder (mlp) on the tiny pendulum study.
    let tiny = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/pendulum-tiny.toml");
    let peak = peak_rss(&tiny, &dir.path().join("runs-tiny"), &["--steps", "300"]);
    table.push(("pendulum-tiny mlp concat gve".into(), peak, estimate(&tiny)));
    let mib = |b: u64| b as f64 / f64::from(1u32 << 20);
    for (name, peak, bound) in &table {
        eprintln!(
            "{name:40} peak {:7.1} MiB  estimate {:7.1} MiB  ({:.2})",
            mib(*peak),
            mib(*bound),
            *peak as f64 / *bound as f64
        );
    }
    let over: Vec<&(String, u64, u64)> = table.iter().filter(|(_, peak, bound)| peak > bound).collect();
    assert!(over.is_empty(), "the peak exceeds the estimate: {over:?}");
}
