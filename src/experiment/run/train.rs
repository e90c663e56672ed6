//! One training run: env + agent + replay, the SAC schedule, periodic evaluation, metrics and
//! checkpoints (resumable), all in the run's directory. [`train`] is the loop; its phases and the
//! run's state are `run.rs`'s [`Run`]; this file also holds the run's options, summary, errors,
//! directory layout and progress file.

use crate::config::{ResolvedVariant, Study};
use crate::experiment::evaluate::EvalResult;
use crate::experiment::run::phases::{Run, Started};
use burn::tensor::Device;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// How to run.
#[derive(Clone, Debug)]
pub struct TrainOptions {
    /// Override of the study's step budget.
    pub steps: Option<usize>,
    /// Root of run directories (the study's `output` unless overridden).
    pub out_root: PathBuf,
    /// Device for the networks.
    pub device: Device,
    /// Print progress to stderr.
    pub progress: bool,
    /// Continue from the run directory's checkpoint if it has one.
    pub resume: bool,
    /// Keep `<run dir>/progress.txt` (`<step> <steps>`) current, about twice a second, for a
    /// parent process's live display (`mmrl run --jobs`).
    pub progress_file: bool,
}

impl TrainOptions {
    /// A run on the CPU into `out_root` with the study's budget, no terminal output, no resume and
    /// no progress file: what a library caller or a test wants.
    pub fn quiet(out_root: impl Into<PathBuf>) -> Self {
        Self {
            steps: None,
            out_root: out_root.into(),
            device: crate::engine::device::cpu(),
            progress: false,
            resume: false,
            progress_file: false,
        }
    }
}

/// Write `<step> <steps>` to `dir/progress.txt` (atomically; a reader never sees half a line).
pub fn write_progress(dir: &std::path::Path, step: usize, steps: usize) -> std::io::Result<()> {
    crate::engine::checkpoint::write_atomically(&dir.join("progress.txt"), format!("{step} {steps}\n").as_bytes())
}

/// Read a run's `progress.txt`: `(step, steps)`, or `None` if it has none yet.
pub fn read_progress(dir: &std::path::Path) -> Option<(usize, usize)> {
    let text = std::fs::read_to_string(dir.join("progress.txt")).ok()?;
    let mut it = text.split_whitespace().map(|t| t.parse::<usize>().ok());
    Some((it.next()??, it.next()??))
}

/// What a finished run reports (also written to `summary.json`).
#[derive(Clone, Debug, Serialize, serde::Deserialize)]
pub struct RunSummary {
    /// The run directory.
    pub dir: PathBuf,
    /// Variant, condition, seed.
    pub variant: String,
    /// Condition.
    pub condition: String,
    /// Seed.
    pub seed: u64,
    /// Environment steps taken.
    pub steps: usize,
    /// Gradient updates done.
    pub updates: u64,
    /// Wall-clock seconds.
    pub seconds: f64,
    /// The final evaluation.
    pub final_eval: EvalResult,
    /// Worker threads the run trained with (`RAYON_NUM_THREADS`; `seconds x threads` is its
    /// core time); absent in summaries written before it was recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub threads: Option<usize>,
    /// Where the numbers came from (build, machine, instruction sets, times) of the process that
    /// finished the run; absent in summaries written before it was recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub provenance: Option<crate::experiment::provenance::Provenance>,
}

/// Why a run stopped.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// Building the env or the networks failed.
    #[error("cannot build the run: {0}")]
    Build(String),
    /// A loss became NaN or infinite.
    #[error("loss `{loss}` is {value} at step {step}; the run is stopped (the last checkpoint, if any, is intact)")]
    NonFinite {
        /// Metric name.
        loss: String,
        /// Its value.
        value: f64,
        /// Env step.
        step: usize,
    },
    /// A checkpoint could not be written or resumed from.
    #[error("checkpoint: {0}")]
    Checkpoint(String),
    /// Another process trains this run directory, or its lock could not be taken.
    #[error(transparent)]
    Locked(#[from] crate::experiment::run_lock::LockError),
    /// Writing results failed.
    #[error("{path}: {error}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        error: std::io::Error,
    },
}

/// The fully resolved config of one run, as its `config.toml` holds it (its hash identifies the
/// run's config in checkpoints and studies).
pub fn resolved_config(variant: &ResolvedVariant, condition: &str, seed: u64, steps: usize) -> String {
    format!(
        "# run: variant {} / condition {condition} / seed {seed} / {steps} steps\n{}",
        variant.name,
        variant.to_toml()
    )
}

/// The step budget a run's `config.toml` (a [`resolved_config`]) names in its header line
/// (`... / 20000 steps`), which is the budget it trained for (`--steps` included).
pub fn config_steps(config_text: &str) -> Option<usize> {
    let header = config_text.lines().next()?.strip_prefix("# run: ")?;
    header.rsplit(" / ").next()?.strip_suffix(" steps")?.parse().ok()
}

/// `<root>/<study>/<variant>/<condition>/seed-<n>`.
pub fn run_dir(root: &Path, study: &str, variant: &str, condition: &str, seed: u64) -> PathBuf {
    root.join(study).join(variant).join(condition).join(format!("seed-{seed}"))
}

/// Train `variant` under `condition` with `seed`; see the module docs for what it writes. With
/// `resume`, a run directory holding a checkpoint continues from it (a finished run returns its
/// summary), ending with the same results as an uninterrupted run.
///
/// The loop is SAC's (the phases are [`Run`]'s methods): act (uniformly during the warm-up),
/// step the env into replay, update on a replay batch as the schedule says, and around it
/// evaluate, checkpoint and report progress. The loop runs on a thread of rayon's pool
/// (`engine::pool::on_pool`), so the kernels' parallel loops inside it are not handed over one
/// by one.
pub fn train(
    study: &Study,
    variant: &ResolvedVariant,
    condition: &str,
    seed: u64,
    opts: &TrainOptions,
) -> Result<RunSummary, TrainError> {
    crate::engine::pool::on_pool(|| train_here(study, variant, condition, seed, opts))
}

/// [`train`] on the calling thread.
fn train_here(
    study: &Study,
    variant: &ResolvedVariant,
    condition: &str,
    seed: u64,
    opts: &TrainOptions,
) -> Result<RunSummary, TrainError> {
    let mut run = match Run::start(&study.settings, variant, condition, seed, opts)? {
        Started::Finished(summary) => return Ok(*summary),
        Started::Running(run) => run,
    };
    for step in run.first_step..=run.steps {
        let action = run.choose_action(step);
        let episode_ended = run.collect(step, &action);
        run.update(step)?;
        if run.evaluation_due(step) {
            run.evaluate(step)?;
        }
        if run.checkpoint_due(step, episode_ended) {
            run.checkpoint(step)?;
        }
        run.report_progress(step)?;
    }
    run.finish()
}

/// `1h05m` or `3m07s`.
pub fn format_eta(seconds: f64) -> String {
    let s = seconds.max(0.0) as u64;
    if s >= 3600 { format!("{}h{:02}m", s / 3600, (s % 3600) / 60) } else { format!("{}m{:02}s", s / 60, s % 60) }
}
