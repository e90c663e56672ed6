//! `mmrl status`: where each run of a study stands, read from its run directory alone (no run
//! is started or changed), with totals and the core time left.

use crate::config::Study;
use crate::experiment::train::{RunSummary, read_progress, resolved_config, run_dir};
use std::path::Path;
use std::time::{Duration, SystemTime};

/// A run whose `progress.txt` changed within this long is reported as running (as is one whose
/// lock a live trainer holds, [`crate::experiment::run_lock::live_holder`]).
pub const RUNNING_WITHIN: Duration = Duration::from_secs(30);

/// Where one run of the matrix stands.
#[derive(Clone, Debug, PartialEq)]
pub enum RunStatus {
    /// `summary.json` is there.
    Done {
        /// Final evaluation's mean return.
        final_return: f64,
        /// Wall-clock seconds of training.
        seconds: f64,
        /// Threads it trained with, where recorded.
        threads: Option<usize>,
    },
    /// Started, not finished.
    Partial {
        /// The checkpoint's step (what a resume starts from), if there is a checkpoint.
        checkpoint_step: Option<usize>,
        /// How long ago the checkpoint was written.
        checkpoint_age: Option<Duration>,
        /// The live step from `progress.txt`, if it has one.
        live_step: Option<usize>,
        /// Whether a live trainer holds the run's lock or `progress.txt` changed within
        /// [`RUNNING_WITHIN`] (a run trained in-process, by `mmrl train` or `mmrl run --index`,
        /// writes no progress file; its lock says it runs).
        running: bool,
    },
    /// No run directory yet.
    Missing,
    /// The directory's `config.toml` is another config's (`mmrl run` refuses to mix them).
    Foreign,
    /// The directory's run is this study's, trained for another step budget (`--steps N`).
    OtherSteps(usize),
    /// `summary.json` cannot be read.
    Damaged(String),
}

/// One run's line of the status.
#[derive(Clone, Debug)]
pub struct StatusRow {
    /// Variant, condition, seed.
    pub variant: String,
    /// Condition.
    pub condition: String,
    /// Seed.
    pub seed: u64,
    /// Where it stands.
    pub status: RunStatus,
}

/// The whole study's status.
#[derive(Clone, Debug)]
pub struct StudyStatus {
    /// One row per run of the matrix, in matrix order.
    pub rows: Vec<StatusRow>,
    /// Environment steps per run.
    pub steps: usize,
}

/// Read the status of every run of `study` under `root` (`steps`: the per-run budget when the
/// study was run with `--steps`).
pub fn study_status(study: &Study, root: &Path, steps: Option<usize>, now: SystemTime) -> StudyStatus {
    let steps = steps.unwrap_or(study.settings.steps);
    let rows = study
        .matrix()
        .into_iter()
        .map(|r| {
            let dir = run_dir(root, &study.settings.name, &r.variant, &r.condition, r.seed);
            let v = study.variant(&r.variant).expect("matrix variants exist");
            let status = run_status(&dir, &resolved_config(v, &r.condition, r.seed, steps), now);
            StatusRow { variant: r.variant, condition: r.condition, seed: r.seed, status }
        })
        .collect();
    StudyStatus { rows, steps }
}

fn run_status(dir: &Path, expected_config: &str, now: SystemTime) -> RunStatus {
    if !dir.exists() {
        return RunStatus::Missing;
    }
    if let Ok(existing) = std::fs::read_to_string(dir.join("config.toml"))
        && !crate::experiment::reuse::same_training(&existing, expected_config)
    {
        return match other_budget(&existing, expected_config) {
            Some(steps) => RunStatus::OtherSteps(steps),
            None => RunStatus::Foreign,
        };
    }
    if let Ok(text) = std::fs::read_to_string(dir.join("summary.json")) {
        return match serde_json::from_str::<RunSummary>(&text) {
            Ok(s) => RunStatus::Done { final_return: s.final_eval.mean_return, seconds: s.seconds, threads: s.threads },
            Err(e) => RunStatus::Damaged(format!("summary.json: {e}")),
        };
    }
    let age = |path: &Path| {
        std::fs::metadata(path).and_then(|m| m.modified()).ok().map(|t| now.duration_since(t).unwrap_or_default())
    };
    let running = age(&dir.join("progress.txt")).is_some_and(|a| a < RUNNING_WITHIN)
        || crate::experiment::run_lock::live_holder(dir).is_some();
    // A checkpoint that `run` would refuse (unreadable state, a file whose checksum does not
    // match) is damaged here too; not judged while the run looks alive (it may be writing).
    if !running
        && crate::experiment::checkpoint::has_checkpoint(dir)
        && let Err(e) = crate::experiment::checkpoint::load_verified_params(dir)
    {
        return RunStatus::Damaged(format!("checkpoint: {e}"));
    }
    let state = dir.join("checkpoint").join("state.json");
    let checkpoint_step = std::fs::read_to_string(&state)
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| v.get("step")?.as_u64())
        .map(|s| s as usize);
    let checkpoint_age = checkpoint_step.and(age(&state));
    let live_step = read_progress(dir).map(|(step, _)| step);
    RunStatus::Partial { checkpoint_step, checkpoint_age, live_step, running }
}

/// The step budget of `existing` when it is `expected` but for its budget (a study run with
/// `--steps N`): `Some(N)`.
pub fn other_budget(existing: &str, expected: &str) -> Option<usize> {
    let theirs = crate::experiment::train::config_steps(existing)?;
    let ours = crate::experiment::train::config_steps(expected)?;
    // `--steps` changes the header's budget only (the body keeps the study's `steps`).
    let retimed = expected.replacen(&format!("/ {ours} steps\n"), &format!("/ {theirs} steps\n"), 1);
    (theirs != ours && crate::experiment::reuse::same_training(existing, &retimed)).then_some(theirs)
}

impl StudyStatus {
    /// Runs per state: `(done, partial, missing, foreign or damaged)`.
    pub fn counts(&self) -> (usize, usize, usize, usize) {
        let mut c = (0, 0, 0, 0);
        for r in &self.rows {
            match r.status {
                RunStatus::Done { .. } => c.0 += 1,
                RunStatus::Partial { .. } => c.1 += 1,
                RunStatus::Missing => c.2 += 1,
                RunStatus::Foreign | RunStatus::OtherSteps(_) | RunStatus::Damaged(_) => c.3 += 1,
            }
        }
        c
    }

    /// Core-seconds left: the finished runs' mean core-seconds per step (wall seconds x
    /// threads, one thread where not recorded) times the steps left over partial (from their
    /// checkpoint) and missing runs. `None` without a finished run to measure from.
    pub fn core_seconds_left(&self) -> Option<f64> {
        let done: Vec<f64> = self
            .rows
            .iter()
            .filter_map(|r| match r.status {
                RunStatus::Done { seconds, threads, .. } => Some(seconds * threads.unwrap_or(1) as f64),
                _ => None,
            })
            .collect();
        if done.is_empty() {
            return None;
        }
        let per_step = done.iter().sum::<f64>() / done.len() as f64 / self.steps.max(1) as f64;
        let steps_left: usize = self
            .rows
            .iter()
            .map(|r| match r.status {
                RunStatus::Partial { checkpoint_step, .. } => self.steps.saturating_sub(checkpoint_step.unwrap_or(0)),
                RunStatus::Missing => self.steps,
                _ => 0,
            })
            .sum();
        Some(per_step * steps_left as f64)
    }

    /// The status as text: a line per run, then the totals.
    pub fn render(&self) -> String {
        use std::fmt::Write;
        let mut out = String::new();
        let width = self.rows.iter().map(|r| r.variant.len() + r.condition.len()).max().unwrap_or(0) + 14;
        for r in &self.rows {
            let name = format!("{} / {} / seed {}", r.variant, r.condition, r.seed);
            let what = match &r.status {
                RunStatus::Done { final_return, seconds, .. } => {
                    format!(
                        "done      final return {final_return:.2} ({})",
                        crate::experiment::train::format_eta(*seconds)
                    )
                }
                RunStatus::Partial { checkpoint_step, checkpoint_age, live_step, running } => {
                    let mut s = String::from(if *running { "running  " } else { "partial  " });
                    if let Some(step) = live_step.filter(|_| *running) {
                        let _ = write!(s, " step {step} / {}", self.steps);
                    }
                    match (checkpoint_step, checkpoint_age) {
                        (Some(c), Some(age)) => {
                            let _ = write!(
                                s,
                                " checkpoint at step {c} / {} ({} old)",
                                self.steps,
                                crate::experiment::train::format_eta(age.as_secs_f64())
                            );
                        }
                        _ => s.push_str(" no checkpoint yet (a resume starts over)"),
                    }
                    s
                }
                RunStatus::Missing => "missing".to_string(),
                RunStatus::Foreign => {
                    "from another config (mmrl run refuses to mix; use --out or remove it)".to_string()
                }
                RunStatus::OtherSteps(n) => {
                    format!("trained with --steps {n} (this status assumes {}): give `--steps {n}`", self.steps)
                }
                RunStatus::Damaged(why) => format!("damaged   {why}"),
            };
            let _ = writeln!(out, "{name:width$}  {what}");
        }
        let (done, partial, missing, other) = self.counts();
        let _ = write!(
            out,
            "{} run(s): {done} done, {partial} partial, {missing} missing, {other} from another config or damaged",
            self.rows.len()
        );
        match self.core_seconds_left() {
            Some(s) => {
                let _ = writeln!(out, "; about {:.1} core-hours left (from the finished runs' wall times)", s / 3600.0);
            }
            None => {
                let _ = writeln!(out, "; no finished run yet to estimate the time left from");
            }
        }
        out
    }
}
