//! `mmrl run --jobs N`: N `mmrl train` child processes at a time, the cores split between them
//! (`RAYON_NUM_THREADS`), each logging to its run's `train.log`, with one live progress display
//! for all of them (runs done, each running run's step, an ETA from the study's throughput so
//! far); with a start deadline (`--no-start-after`) no child starts after it. Children write
//! their progress into `progress.txt`; on Linux each child is told to terminate if the parent
//! dies (`PR_SET_PDEATHSIG`), so killing `mmrl run` never leaves orphans training on (a killed
//! run resumes from its checkpoint next time).

use crate::experiment::run_lock;
use crate::experiment::study_runner::PlannedRun;
use crate::experiment::train::{format_eta, read_progress};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// A copy of the study file that the children of one `mmrl run` read, so that editing the
/// study file while a study runs changes none of its later runs (they were planned from the
/// file as it was). Written into the study's output directory as `.study-<pid>.toml`, its first
/// line a comment naming the process and host that wrote it; removed when dropped. A snapshot
/// left by a process killed by a signal (which skips the drop) is removed by the next `write`
/// into the same directory on the same host.
#[derive(Debug)]
pub struct StudySnapshot {
    path: std::path::PathBuf,
}

const SNAPSHOT_HEADER: &str = "# mmrl run snapshot:";

impl StudySnapshot {
    /// Copy `file` into `dir` (created if missing), after removing the snapshots there of
    /// processes of this host that no longer exist.
    pub fn write(file: &Path, dir: &Path) -> std::io::Result<Self> {
        let text = std::fs::read(file)?;
        std::fs::create_dir_all(dir)?;
        remove_stale_snapshots(dir);
        let path = dir.join(format!(".study-{}.toml", std::process::id()));
        let mut body =
            format!("{SNAPSHOT_HEADER} pid {} host {}\n", std::process::id(), run_lock::host_name()).into_bytes();
        body.extend_from_slice(&text);
        crate::engine::checkpoint::write_atomically(&path, &body)?;
        Ok(Self { path })
    }

    /// Where the copy is.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for StudySnapshot {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// Remove `dir`'s `.study-*.toml` snapshots written on this host by processes that are gone.
fn remove_stale_snapshots(dir: &Path) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    let host = run_lock::host_name();
    for path in entries.flatten().map(|e| e.path()) {
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or_default();
        if !(name.starts_with(".study-") && name.ends_with(".toml")) {
            continue;
        }
        let Ok(text) = std::fs::read_to_string(&path) else { continue };
        let Some((pid, from)) =
            text.lines().next().filter(|l| l.starts_with(SNAPSHOT_HEADER)).and_then(run_lock::parse_owner)
        else {
            continue;
        };
        if from == host && !run_lock::process_alive(pid) {
            let _ = std::fs::remove_file(&path);
        }
    }
}

/// How the children run.
#[derive(Clone, Debug)]
pub struct ChildSettings<'a> {
    /// The mmrl binary.
    pub exe: &'a Path,
    /// The study file the children read (a [`StudySnapshot`]'s copy).
    pub study_file: &'a Path,
    /// Output root.
    pub root: &'a Path,
    /// `--steps` override.
    pub steps: Option<usize>,
    /// `--device`.
    pub device: &'a str,
    /// Steps per run (for the display), the override or the study's.
    pub steps_per_run: usize,
}

fn spawn(p: &PlannedRun, s: &ChildSettings, threads: usize) -> std::io::Result<Child> {
    std::fs::create_dir_all(&p.dir)?;
    let log = std::fs::File::create(p.dir.join("train.log"))?;
    let mut cmd = Command::new(s.exe);
    cmd.arg("train").arg(s.study_file).args(["--variant", &p.spec.variant, "--condition", &p.spec.condition]);
    cmd.args(["--seed", &p.spec.seed.to_string(), "--device", s.device, "--resume-if-any", "--progress-file", "--out"]);
    cmd.arg(s.root);
    if let Some(n) = s.steps {
        cmd.args(["--steps", &n.to_string()]);
    }
    cmd.env("RAYON_NUM_THREADS", threads.to_string()).stdout(Stdio::null()).stderr(log);
    #[cfg(target_os = "linux")]
    {
        use std::os::unix::process::CommandExt;
        // SAFETY: prctl is async-signal-safe; the closure touches no memory of the parent.
        unsafe {
            cmd.pre_exec(|| {
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                Ok(())
            });
        }
    }
    cmd.spawn()
}

fn label(p: &PlannedRun) -> String {
    format!("{}/{}/{}", p.spec.variant, p.spec.condition, p.spec.seed)
}

/// What became of a [`run_parallel`]'s runs besides those that finished.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ParallelOutcome {
    /// Directories of the runs that failed.
    pub failures: Vec<String>,
    /// The runs another live process was training (directory, who): skipped, not failed; that
    /// process finishes them.
    pub elsewhere: Vec<(PathBuf, String)>,
    /// Directories of the runs not started because `start_before` had passed.
    pub not_started: Vec<String>,
}

/// Run `todo` with `jobs` children, starting none at or after `start_before` (the runs already
/// started finish).
pub fn run_parallel(
    todo: &[PlannedRun],
    jobs: usize,
    s: &ChildSettings,
    start_before: Option<Instant>,
) -> std::io::Result<ParallelOutcome> {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = (cores / jobs).max(1);
    let terminal = std::io::stderr().is_terminal();
    let mut queue = todo.iter();
    let mut running: Vec<(Child, &PlannedRun, usize)> = Vec::new();
    let mut failures = Vec::new();
    let mut elsewhere = Vec::new();
    let mut not_started = Vec::new();
    let (mut done, mut steps_done) = (0usize, 0usize);
    let start = Instant::now();
    let mut last_line = Instant::now() - Duration::from_secs(3600);
    loop {
        while running.len() < jobs {
            if start_before.is_some_and(|t| Instant::now() >= t) {
                not_started.extend(queue.by_ref().map(|p| p.dir.display().to_string()));
                break;
            }
            let Some(p) = queue.next() else { break };
            // A run another process is training is not started twice (its child would be
            // refused too, but only after truncating the holder's train.log).
            if let Some(holder) = run_lock::live_holder(&p.dir) {
                done += 1;
                eprintln!("[{done}/{}] {}: SKIPPED, being trained by {holder}", todo.len(), label(p));
                elsewhere.push((p.dir.clone(), holder.to_string()));
                continue;
            }
            let first = read_progress(&p.dir).map_or(0, |(step, _)| step);
            running.push((spawn(p, s, threads)?, p, first));
        }
        if running.is_empty() {
            break;
        }
        std::thread::sleep(Duration::from_millis(200));
        let mut i = 0;
        while i < running.len() {
            if let Some(status) = running[i].0.try_wait()? {
                let (_, p, first) = running.swap_remove(i);
                done += 1;
                steps_done += s.steps_per_run.saturating_sub(first);
                let what = if status.success() { "done" } else { "FAILED (see train.log)" };
                if terminal {
                    eprint!("\r\x1b[K");
                }
                eprintln!("[{done}/{}] {}: {what}", todo.len(), label(p));
                if !status.success() {
                    failures.push(p.dir.display().to_string());
                }
            } else {
                i += 1;
            }
        }
        let every = if terminal { Duration::from_millis(500) } else { Duration::from_secs(30) };
        if last_line.elapsed() >= every && !running.is_empty() {
            last_line = Instant::now();
            let mut now_steps = steps_done;
            let parts: Vec<String> = running
                .iter()
                .map(|(_, p, first)| {
                    let (step, total) = read_progress(&p.dir).unwrap_or((*first, s.steps_per_run));
                    now_steps += step.saturating_sub(*first);
                    format!("{} {step}/{total}", label(p))
                })
                .collect();
            let runs_left = todo.len() - done - not_started.len();
            let left = runs_left * s.steps_per_run - (now_steps - steps_done).min(runs_left * s.steps_per_run);
            let rate = now_steps as f64 / start.elapsed().as_secs_f64().max(1e-3);
            let eta = if now_steps > 0 { format_eta(left as f64 / rate) } else { "-".into() };
            let line = format!("runs {done}/{} done | {} | eta {eta}", todo.len(), parts.join(" | "));
            if terminal {
                eprint!("\r{line}\x1b[K");
            } else {
                eprintln!("{line}");
            }
        }
    }
    Ok(ParallelOutcome { failures, not_started, elsewhere })
}
