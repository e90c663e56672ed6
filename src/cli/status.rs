//! `mmrl status`: one line per run of a study and the totals (reads run directories only).

use crate::config::load_study;
use crate::experiment::status::study_status;
use anyhow::Result;
use std::path::{Path, PathBuf};

/// Run `mmrl status`.
pub(super) fn status_command(file: &Path, out: Option<PathBuf>, steps: Option<usize>) -> Result<()> {
    let study = load_study(file)?;
    super::study::check_steps(&study, steps)?;
    let root = out.unwrap_or_else(|| PathBuf::from(&study.settings.output));
    if root.exists() && !root.is_dir() {
        anyhow::bail!("--out {}: not a directory (give the runs' root, e.g. runs)", root.display());
    }
    println!("study `{}` under {}", study.settings.name, root.join(&study.settings.name).display());
    print!("{}", study_status(&study, &root, steps, std::time::SystemTime::now()).render());
    Ok(())
}
