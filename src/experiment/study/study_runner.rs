//! `mmrl run`: every run of a study's matrix, skipping finished runs, resuming partial ones,
//! refusing a study directory whose runs came from another config, optionally as parallel
//! processes with the cores split between them.

use crate::config::{RunSpec, Study};
use crate::experiment::train::{resolved_config, run_dir};
use std::path::{Path, PathBuf};

/// What a run of the matrix needs doing.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum RunState {
    /// Not started.
    Fresh,
    /// Started, with a checkpoint or not: train with `--resume`.
    Partial,
    /// `summary.json` exists.
    Done,
}

/// One run of the matrix with its directory and state.
#[derive(Clone, Debug)]
pub struct PlannedRun {
    /// The run.
    pub spec: RunSpec,
    /// Its directory.
    pub dir: PathBuf,
    /// What is left to do.
    pub state: RunState,
}

/// Why a study cannot run.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// `--only` names an unknown key or value.
    #[error("--only: {0}")]
    Filter(String),
    /// `--index` out of range.
    #[error("--index {index}: the matrix has {len} runs (0..{len})")]
    Index {
        /// Asked for.
        index: usize,
        /// Matrix size.
        len: usize,
    },
    /// Run directories of the matrix whose `summary.json` cannot be read.
    #[error(
        "{0}\nA damaged summary is neither a finished run nor one to resume: restore the file, or remove \
         the run directory to train the run again"
    )]
    Damaged(String),
    /// Existing run directories hold results of another config.
    #[error(
        "{root} holds runs from a different config; refusing to mix results. Differing runs:\n{runs}\n\
         Use another output directory (--out) or remove them."
    )]
    ConfigMismatch {
        /// The study directory.
        root: String,
        /// One line per differing run.
        runs: String,
    },
}

/// Keep the runs matching every `key=value` of `only` (`variant`, `condition`, `seed`; a key
/// given twice matches either value).
pub fn filter(matrix: Vec<RunSpec>, only: &str) -> Result<Vec<RunSpec>, StudyError> {
    let mut wanted: Vec<(String, Vec<String>)> = Vec::new();
    for pair in only.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let Some((k, v)) = pair.split_once('=') else {
            return Err(StudyError::Filter(format!("`{pair}` is not key=value")));
        };
        if !["variant", "condition", "seed"].contains(&k) {
            return Err(StudyError::Filter(format!("unknown key `{k}`; expected variant, condition or seed")));
        }
        match wanted.iter_mut().find(|(key, _)| key == k) {
            Some((_, vals)) => vals.push(v.to_string()),
            None => wanted.push((k.to_string(), vec![v.to_string()])),
        }
    }
    if wanted.is_empty() {
        return Err(StudyError::Filter(format!(
            "`{only}` names no key=value (an unset shell variable?); give variant=, condition= or seed="
        )));
    }
    let value = |r: &RunSpec, k: &str| match k {
        "variant" => r.variant.clone(),
        "condition" => r.condition.clone(),
        _ => r.seed.to_string(),
    };
    let kept: Vec<RunSpec> =
        matrix.into_iter().filter(|r| wanted.iter().all(|(k, vals)| vals.contains(&value(r, k)))).collect();
    if kept.is_empty() {
        return Err(StudyError::Filter(format!("`{only}` matches no run of the matrix")));
    }
    Ok(kept)
}

/// The run at `index` of the full matrix (for array jobs).
pub fn at_index(matrix: Vec<RunSpec>, index: usize) -> Result<Vec<RunSpec>, StudyError> {
    let len = matrix.len();
    matrix.into_iter().nth(index).map(|r| vec![r]).ok_or(StudyError::Index { index, len })
}

/// Directories and states of `runs`; refuses if any existing run directory of the whole matrix
/// has a `config.toml` other than the one this study would write, or if a run of `runs` has a
/// `summary.json` that cannot be read (neither done nor resumable).
pub fn plan(
    study: &Study,
    runs: Vec<RunSpec>,
    root: &Path,
    steps: Option<usize>,
) -> Result<Vec<PlannedRun>, StudyError> {
    let steps = steps.unwrap_or(study.settings.steps);
    let mut differing = Vec::new();
    for r in study.matrix() {
        let dir = run_dir(root, &study.settings.name, &r.variant, &r.condition, r.seed);
        if let Ok(existing) = std::fs::read_to_string(dir.join("config.toml")) {
            let v = study.variant(&r.variant).expect("matrix variants exist");
            // The same training, names and matrix-only `[study]` keys aside (reuse.rs): a study
            // may grow its seed count or conditions over runs it already has.
            let expected = resolved_config(v, &r.condition, r.seed, steps);
            if !crate::experiment::reuse::same_training(&existing, &expected) {
                let budget = match crate::experiment::status::other_budget(&existing, &expected) {
                    Some(n) => format!(" (this study's run, trained with --steps {n}: give --steps {n})"),
                    None => String::new(),
                };
                differing.push(format!("  {}/{}/seed-{}{budget}", r.variant, r.condition, r.seed));
            }
        }
    }
    if !differing.is_empty() {
        return Err(StudyError::ConfigMismatch {
            root: root.join(&study.settings.name).display().to_string(),
            runs: differing.join("\n"),
        });
    }
    let damaged: Vec<String> = runs
        .iter()
        .filter_map(|spec| {
            let dir = run_dir(root, &study.settings.name, &spec.variant, &spec.condition, spec.seed);
            let text = std::fs::read_to_string(dir.join("summary.json")).ok()?;
            let e = serde_json::from_str::<crate::experiment::train::RunSummary>(&text).err()?;
            Some(format!("  {}: summary.json is damaged: {e}", dir.display()))
        })
        .collect();
    if !damaged.is_empty() {
        return Err(StudyError::Damaged(damaged.join("\n")));
    }
    Ok(runs
        .into_iter()
        .map(|spec| {
            let dir = run_dir(root, &study.settings.name, &spec.variant, &spec.condition, spec.seed);
            let state = if dir.join("summary.json").is_file() {
                RunState::Done
            } else if dir.exists() {
                RunState::Partial
            } else {
                RunState::Fresh
            };
            PlannedRun { spec, dir, state }
        })
        .collect())
}
