//! `mmrl run --reuse DIR`: adopt a finished run of another study directory instead of training
//! the same run again.
//!
//! Two runs train the same numbers when their resolved configs (`config.toml`) agree in
//! everything that reaches training: a run's randomness comes from its seed alone, so the
//! variant's *name* does not count, and neither do the `[study]` keys that only shape the matrix
//! or place its files (`name`, `conditions`, `seeds`, `first_seed`, `output`). Everything else
//! must be equal: every table of the variant, the condition, the seed, the step budget and the
//! other `[study]` keys (evaluation schedule and checkpointing included, to be safe). So an
//! ablation whose `HAVE` arm is the main comparison's `HAVE` (`examples/mini/refusion.toml` and
//! `examples/mini/main.toml`) need not train it twice.
//!
//! An adopted run directory holds the source's results byte for byte (`summary.json`, which
//! still names the source's variant and directory, `eval.csv`, `metrics.csv`, the TensorBoard
//! file, `train.log`), this study's `config.toml` (with the source's provenance lines) and
//! `reused-from.txt` naming the source and this study's variant; `mmrl report` takes the variant
//! from the directory for such a run. No checkpoint (`mmrl eval` the source for that). It is assembled in a temporary sibling directory and renamed into place, so
//! a killed adoption leaves no half-written run.

use crate::experiment::train::RunSummary;
use std::path::{Path, PathBuf};

/// The `[study]` keys that do not reach a run's training: they shape the matrix or place its
/// files (a sequential look's derived study file differs from its study file in `seeds` alone).
pub const MATRIX_ONLY_STUDY_KEYS: [&str; 5] = ["name", "conditions", "seeds", "first_seed", "output"];

/// The files of a finished run that an adoption copies as they are (`config.toml` is this
/// study's).
const COPIED_FILES: [&str; 6] =
    ["summary.json", "eval.csv", "metrics.csv", "events.out.tfevents.0.mmrl", "train.log", "progress.txt"];

/// The file that marks an adopted run (see the module docs).
pub const REUSED_FROM: &str = "reused-from.txt";

/// The part of a resolved config that decides what a run trains: the header line without the
/// variant's name, and the TOML without the matrix-only `[study]` keys. `None` when `text` is not
/// a resolved run config.
fn training_identity(text: &str) -> Option<(String, toml::Value)> {
    let (header, body) = text.split_once('\n')?;
    let rest = header.strip_prefix("# run: variant ")?;
    let (_, after_name) = rest.rsplit_once(" / condition ")?;
    let mut value: toml::Value = toml::from_str(body).ok()?;
    if let Some(study) = value.get_mut("study").and_then(toml::Value::as_table_mut) {
        for key in MATRIX_ONLY_STUDY_KEYS {
            study.remove(key);
        }
    }
    Some((after_name.to_string(), value))
}

/// A digest (16 hex digits of SHA-256) of what a resolved run config trains apart from its seed:
/// the training identity with the seed taken out of its header. Two seeds of one cell with
/// different digests were not trained alike. `None` when `text` is not a resolved run config.
pub fn config_digest(text: &str) -> Option<String> {
    use sha2::Digest;
    let (header, value) = training_identity(text)?;
    let header: Vec<&str> = header.split(" / ").filter(|part| !part.starts_with("seed ")).collect();
    let canonical = format!("{}\n{}", header.join(" / "), toml::to_string(&value).ok()?);
    Some(sha2::Sha256::digest(canonical.as_bytes()).iter().take(8).map(|b| format!("{b:02x}")).collect())
}

/// Whether runs with resolved configs `a` and `b` train the same numbers (see the module docs).
pub fn same_training(a: &str, b: &str) -> bool {
    match (training_identity(a), training_identity(b)) {
        (Some(a), Some(b)) => a == b,
        _ => false,
    }
}

/// A finished run under `source` (a study directory: `<variant>/<condition>/seed-<n>/`) that
/// trains what `config` trains, for `condition` and `seed`; the first by variant name.
pub fn find_reusable(source: &Path, condition: &str, seed: u64, config: &str) -> Option<PathBuf> {
    let mut variants: Vec<PathBuf> = std::fs::read_dir(source).ok()?.flatten().map(|e| e.path()).collect();
    variants.sort();
    variants.into_iter().map(|v| v.join(condition).join(format!("seed-{seed}"))).find(|dir| {
        dir.join("summary.json").is_file()
            && std::fs::read_to_string(dir.join("config.toml")).is_ok_and(|existing| same_training(&existing, config))
    })
}

/// Why an adoption failed.
#[derive(Debug, thiserror::Error)]
pub enum ReuseError {
    /// Reading the source or writing the destination failed.
    #[error("{path}: {error}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The error.
        error: std::io::Error,
    },
    /// The source's summary.json cannot be read.
    #[error("{path}: not a run summary: {error}")]
    Summary {
        /// The file.
        path: PathBuf,
        /// The parse error.
        error: serde_json::Error,
    },
    /// The source's files disagree with each other (an edited or damaged run).
    #[error("{dir}: not adopted: {reason}")]
    Inconsistent {
        /// The source run directory.
        dir: PathBuf,
        /// What disagrees.
        reason: String,
    },
    /// The destination already exists (only runs not yet started are adopted).
    #[error("{0} already exists; only a run not yet started can adopt another study's run")]
    Exists(PathBuf),
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> ReuseError + '_ {
    move |error| ReuseError::Io { path: path.to_path_buf(), error }
}

/// Make `dest` (a run directory not yet started) the finished run `source`, as variant
/// `variant` with resolved config `config` (see the module docs for what it holds).
pub fn adopt(source: &Path, dest: &Path, variant: &str, config: &str) -> Result<(), ReuseError> {
    if dest.exists() {
        return Err(ReuseError::Exists(dest.to_path_buf()));
    }
    let summary_path = source.join("summary.json");
    let text = std::fs::read_to_string(&summary_path).map_err(io(&summary_path))?;
    let summary = serde_json::from_str::<RunSummary>(&text)
        .map_err(|error| ReuseError::Summary { path: summary_path.clone(), error })?;
    crate::experiment::report::run_check::check_run(source, &summary)
        .map_err(|reason| ReuseError::Inconsistent { dir: source.to_path_buf(), reason })?;
    let source_provenance: String = std::fs::read_to_string(source.join("config.toml"))
        .unwrap_or_default()
        .split_inclusive('\n')
        .filter(|l| l.starts_with(crate::experiment::provenance::CONFIG_MARKER))
        .collect();
    let parent = dest.parent().expect("a run directory has a parent");
    std::fs::create_dir_all(parent).map_err(io(parent))?;
    let name = dest.file_name().expect("a run directory has a name").to_string_lossy();
    let staging = parent.join(format!(".{name}.reuse-{}", std::process::id()));
    if staging.exists() {
        std::fs::remove_dir_all(&staging).map_err(io(&staging))?;
    }
    std::fs::create_dir(&staging).map_err(io(&staging))?;
    for file in COPIED_FILES {
        let from = source.join(file);
        if from.is_file() {
            std::fs::copy(&from, staging.join(file)).map_err(io(&from))?;
        }
    }
    let write = |file: &str, contents: &str| {
        let path = staging.join(file);
        std::fs::write(&path, contents).map_err(io(&path))
    };
    write("config.toml", &format!("{config}{source_provenance}"))?;
    write(
        REUSED_FROM,
        &format!(
            "{}\nvariant here: {variant}\nThis run's results are that run's, copied byte for byte: the two \
             configs agree in everything that reaches training (src/experiment/study/reuse.rs). No checkpoint \
             here; `mmrl eval` the source.\n",
            source.display()
        ),
    )?;
    std::fs::rename(&staging, dest).map_err(io(dest))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config(variant: &str, study: &str, conditions: &str, lr: f64) -> String {
        format!(
            "# run: variant {variant} / condition ClearNoon / seed 1 / 100 steps\n\
             [sac]\nlr = {lr}\n\n[study]\nconditions = [{conditions}]\neval_every = 50\nname = \"{study}\"\n\
             output = \"runs\"\nseeds = 3\n"
        )
    }

    #[test]
    fn names_and_matrix_keys_do_not_count() {
        let a = config("HAVE", "mini-main", "\"ClearNoon\", \"ClearNight\"", 0.001);
        let b = config("HAVE-paper", "mini-schedule", "\"ClearNoon\"", 0.001);
        assert!(same_training(&a, &b));
    }

    #[test]
    fn the_config_digest_ignores_the_seed_and_the_names_but_not_the_training() {
        let a = config("HAVE", "main", "\"ClearNoon\"", 1e-3);
        assert!(a.contains("/ seed 1 /"), "{a}");
        let digest = config_digest(&a).unwrap();
        assert_eq!(digest.len(), 16);
        assert_eq!(config_digest(&a.replace("/ seed 1 /", "/ seed 4 /")).as_deref(), Some(digest.as_str()));
        let renamed = config("H", "refusion", "\"ClearNight\"", 1e-3);
        assert_eq!(config_digest(&renamed).as_deref(), Some(digest.as_str()));
        assert_ne!(config_digest(&config("HAVE", "main", "\"ClearNoon\"", 2e-3)).unwrap(), digest);
        assert_eq!(config_digest("not a run config"), None);
    }

    #[test]
    fn anything_that_reaches_training_counts() {
        let a = config("HAVE", "mini-main", "\"ClearNoon\"", 0.001);
        assert!(!same_training(&a, &config("HAVE", "mini-main", "\"ClearNoon\"", 0.0003)));
        assert!(!same_training(&a, &a.replace("seed 1", "seed 2")));
        assert!(!same_training(&a, &a.replace("condition ClearNoon", "condition ClearNight")));
        assert!(!same_training(&a, &a.replace("100 steps", "200 steps")));
        assert!(!same_training(&a, &a.replace("eval_every = 50", "eval_every = 25")));
        assert!(!same_training(&a, "not a run config"));
    }
}
