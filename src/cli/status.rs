//! `mmrl status`: one line per run of a study and the totals (reads run directories only); for a
//! study decided with `--until-decided`, the plan and the looks taken (`sequential.json`), and
//! on a cluster the jobs submitted with their states in the queue (`slurm/until-decided.json`,
//! `squeue`).

use crate::config::load_study;
use crate::experiment::report::sequential::{self, SequentialRecord};
use crate::experiment::slurm_jobs::{self, SlurmJobs};
use crate::experiment::status::study_status;
use anyhow::Result;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Run `mmrl status`.
pub(super) fn status_command(file: &Path, out: Option<PathBuf>, steps: Option<usize>) -> Result<()> {
    let study = load_study(file)?;
    super::study::check_steps(&study, steps)?;
    let root = out.unwrap_or_else(|| PathBuf::from(&study.settings.output));
    if root.exists() && !root.is_dir() {
        anyhow::bail!("--out {}: not a directory (give the runs' root, e.g. runs)", root.display());
    }
    let study_dir = root.join(&study.settings.name);
    println!("study `{}` under {}", study.settings.name, study_dir.display());
    print!("{}", study_status(&study, &root, steps, std::time::SystemTime::now()).render());
    print!("{}", sequential_status(&study_dir)?);
    Ok(())
}

/// The plan and its looks, and the cluster jobs where there are any; empty for a study without
/// `sequential.json`.
fn sequential_status(study_dir: &Path) -> Result<String> {
    let mut s = String::new();
    let path = study_dir.join(sequential::FILE);
    let Ok(text) = std::fs::read_to_string(&path) else { return Ok(s) };
    let record: SequentialRecord = serde_json::from_str(&text)
        .map_err(|e| anyhow::anyhow!("{}: not a sequential record ({e})", path.display()))?;
    let _ = writeln!(
        s,
        "\nuntil decided: {}; {} of {} look(s) taken",
        record.plan_text(),
        record.looks.len(),
        record.stages.len()
    );
    for (k, look) in record.looks.iter().enumerate() {
        let decided: Vec<String> = look
            .iter()
            .filter(|p| !p.decided.is_empty())
            .map(|p| format!("{} {} vs {} {} (p {:.4})", p.condition, p.x, p.y, p.decided, p.p))
            .collect();
        let open = look.iter().filter(|p| p.decided.is_empty()).count();
        let open = if k + 1 == record.stages.len() { format!("{open} not told apart") } else { format!("{open} open") };
        let _ = writeln!(
            s,
            "  look {} ({} seeds per arm): {} decided{}, {open}",
            k + 1,
            record.stages[k],
            decided.len(),
            if decided.is_empty() { String::new() } else { format!(": {}", decided.join("; ")) }
        );
    }
    let jobs = SlurmJobs::load(study_dir).map_err(anyhow::Error::msg)?;
    if jobs.submissions.is_empty() {
        return Ok(s);
    }
    let live = slurm_jobs::live_jobs(&jobs.job_ids());
    let state = |id: &str| match &live {
        Ok(states) => states.get(id).cloned().unwrap_or_else(|| "ended".to_string()),
        Err(_) => "state unknown".to_string(),
    };
    let _ = writeln!(s, "cluster jobs ({}):", slurm_jobs::path(study_dir).display());
    for sub in &jobs.submissions {
        let _ = writeln!(
            s,
            "  look {} ({} seeds per arm, submitted {}): array job {} with {} run(s) {}, look job {} {}",
            sub.look,
            sub.seeds,
            sub.submitted,
            sub.array_job,
            sub.runs.len(),
            state(&sub.array_job),
            sub.look_job,
            state(&sub.look_job)
        );
    }
    if let Err(e) = &live {
        let _ = writeln!(s, "  (the queue could not be read: {e})");
    }
    let pending = live.as_ref().map(|l| l.len()).unwrap_or(0);
    if pending > 0 {
        let _ = writeln!(s, "  {pending} job(s) pending or running");
    }
    if !jobs.failed.is_empty() {
        let _ = writeln!(
            s,
            "  {} run(s) did not finish; the same `mmrl slurm --until-decided` command resubmits them:\n    {}",
            jobs.failed.len(),
            jobs.failed.join("\n    ")
        );
    }
    if !jobs.stopped.is_empty() {
        let _ = writeln!(s, "  stopped: {}", jobs.stopped);
    }
    if !jobs.finished.is_empty() {
        let _ = writeln!(s, "  finished: {}", jobs.finished);
    }
    Ok(s)
}
