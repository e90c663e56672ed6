//! The jobs `mmrl slurm --until-decided` submitted for a study, recorded in
//! `<study>/slurm/until-decided.json`, and the two Slurm commands it uses: `sbatch --parsable`
//! (submit, optionally after another job) and `squeue` (which recorded jobs are still pending
//! or running). Slurm's binaries are found on `PATH`; their errors are passed on with the
//! command that failed.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The record's file name, under `<study>/slurm/`.
pub const FILE: &str = "until-decided.json";

/// One stage submitted: its array of runs and the look job that follows it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Submission {
    /// The look (1-based) the stage's runs are for.
    pub look: usize,
    /// Seeds per arm at that look.
    pub seeds: usize,
    /// The array job's id.
    pub array_job: String,
    /// The look job's id.
    pub look_job: String,
    /// The run directories the array trains.
    pub runs: Vec<String>,
    /// When it was submitted (UTC, RFC 3339).
    pub submitted: String,
}

/// Everything submitted for a study, and why it stopped where it did.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SlurmJobs {
    /// Every submission, oldest first.
    pub submissions: Vec<Submission>,
    /// Runs a look job found missing after their array had ended (failed, cancelled or lost);
    /// running the same `mmrl slurm --until-decided` again resubmits them.
    #[serde(default)]
    pub failed: Vec<String>,
    /// Why the last look job stopped the study (mixed CPU kinds, say); empty while it goes on.
    #[serde(default)]
    pub stopped: String,
    /// The plan's outcome once it ended (every pair decided, or the last look taken).
    #[serde(default)]
    pub finished: String,
}

impl SlurmJobs {
    /// The record in `study_dir` (empty when there is none); a damaged record is an error naming
    /// the file.
    pub fn load(study_dir: &Path) -> Result<SlurmJobs, String> {
        let path = path(study_dir);
        match std::fs::read_to_string(&path) {
            Ok(text) => serde_json::from_str(&text).map_err(|e| {
                format!("{}: not a job record ({e}); move it away to start the cluster plan afresh", path.display())
            }),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(SlurmJobs::default()),
            Err(e) => Err(format!("{}: {e}", path.display())),
        }
    }

    /// Write the record (atomically) into `study_dir`.
    pub fn save(&self, study_dir: &Path) -> Result<(), String> {
        let path = path(study_dir);
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        }
        let text = serde_json::to_string_pretty(self).map_err(|e| e.to_string())?;
        crate::engine::checkpoint::write_atomically(&path, text.as_bytes())
            .map_err(|e| format!("{}: {e}", path.display()))
    }

    /// Every job id recorded (arrays and look jobs).
    pub fn job_ids(&self) -> Vec<String> {
        self.submissions.iter().flat_map(|s| [s.array_job.clone(), s.look_job.clone()]).collect()
    }
}

/// `<study_dir>/slurm/until-decided.json`.
pub fn path(study_dir: &Path) -> PathBuf {
    study_dir.join("slurm").join(FILE)
}

/// A Slurm command that could not be run or failed.
#[derive(Debug, thiserror::Error)]
#[error("{command}: {message}")]
pub struct SlurmCommandError {
    /// The command line.
    pub command: String,
    /// What went wrong (the command's own error output where it ran).
    pub message: String,
}

fn run(program: &str, args: &[String]) -> Result<String, SlurmCommandError> {
    let command = format!("{program} {}", args.join(" "));
    let out = Command::new(program).args(args).output().map_err(|e| SlurmCommandError {
        command: command.clone(),
        message: if e.kind() == std::io::ErrorKind::NotFound {
            format!(
                "`{program}` is not on PATH: `mmrl slurm --until-decided` submits its jobs itself, so run it where \
                 Slurm's commands are (a cluster's login node)"
            )
        } else {
            e.to_string()
        },
    })?;
    if !out.status.success() {
        return Err(SlurmCommandError {
            command,
            message: format!("{} ({})", String::from_utf8_lossy(&out.stderr).trim(), out.status),
        });
    }
    Ok(String::from_utf8_lossy(&out.stdout).to_string())
}

/// Submit `script` with `sbatch --parsable` (after `after` has ended in any state, when given);
/// returns the job id.
pub fn submit(script: &Path, after: Option<&str>) -> Result<String, SlurmCommandError> {
    let mut args = vec!["--parsable".to_string()];
    if let Some(id) = after {
        args.push(format!("--dependency=afterany:{id}"));
    }
    args.push(script.display().to_string());
    let out = run("sbatch", &args)?;
    parse_job_id(&out).ok_or_else(|| SlurmCommandError {
        command: format!("sbatch {}", args.join(" ")),
        message: format!("no job id in its output `{}`", out.trim()),
    })
}

/// The job id in `sbatch --parsable`'s output (`1234` or `1234;cluster`).
pub fn parse_job_id(out: &str) -> Option<String> {
    let id = out.trim().split(';').next()?.trim();
    (!id.is_empty() && id.chars().all(|c| c.is_ascii_digit())).then(|| id.to_string())
}

/// The states (`PENDING`, `RUNNING`, ...) of the jobs among `ids` that Slurm still lists: an
/// array is listed while any of its tasks is. A job that has ended is absent.
pub fn live_jobs(ids: &[String]) -> Result<BTreeMap<String, String>, SlurmCommandError> {
    if ids.is_empty() {
        return Ok(BTreeMap::new());
    }
    // Every job of every user and partition, filtered here: `squeue -j` fails outright once one
    // of the ids has been purged.
    let out = run("squeue", &["-h".into(), "-a".into(), "-o".into(), "%F|%i|%T".into()])?;
    Ok(parse_squeue(&out, ids))
}

/// `squeue -o '%F|%i|%T'` lines reduced to `ids`: id -> the states seen (`RUNNING`, or
/// `PENDING, RUNNING` for an array with tasks in both).
pub fn parse_squeue(out: &str, ids: &[String]) -> BTreeMap<String, String> {
    let mut states: BTreeMap<String, std::collections::BTreeSet<String>> = BTreeMap::new();
    for line in out.lines() {
        let fields: Vec<&str> = line.trim().split('|').collect();
        let [array, job, state] = fields[..] else { continue };
        let base = job.split('_').next().unwrap_or(job);
        for id in [array, base] {
            if ids.iter().any(|i| i == id) {
                states.entry(id.to_string()).or_default().insert(state.to_string());
            }
        }
    }
    states.into_iter().map(|(id, s)| (id, s.into_iter().collect::<Vec<_>>().join(", "))).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn job_ids_parse_from_sbatch_and_squeue() {
        assert_eq!(parse_job_id("1234\n"), Some("1234".into()));
        assert_eq!(parse_job_id("77;mycluster\n"), Some("77".into()));
        assert_eq!(parse_job_id("Submitted batch job 5"), None);
        assert_eq!(parse_job_id(""), None);
        let out = "12|12_[2-3]|PENDING\n12|12_1|RUNNING\n13|13|PENDING\n99|99|RUNNING\n";
        let live = parse_squeue(out, &["12".into(), "13".into(), "14".into()]);
        assert_eq!(live.get("12").map(String::as_str), Some("PENDING, RUNNING"));
        assert_eq!(live.get("13").map(String::as_str), Some("PENDING"));
        assert!(!live.contains_key("14") && !live.contains_key("99"));
    }

    #[test]
    fn the_record_round_trips_and_a_damaged_one_is_named() {
        let dir = tempfile::tempdir().unwrap();
        assert_eq!(SlurmJobs::load(dir.path()).unwrap(), SlurmJobs::default());
        let jobs = SlurmJobs {
            submissions: vec![Submission {
                look: 1,
                seeds: 3,
                array_job: "10".into(),
                look_job: "11".into(),
                runs: vec!["a/default/seed-0".into()],
                submitted: "2026-12-25T00:00:00Z".into(),
            }],
            ..Default::default()
        };
        jobs.save(dir.path()).unwrap();
        assert_eq!(SlurmJobs::load(dir.path()).unwrap(), jobs);
        assert_eq!(jobs.job_ids(), vec!["10".to_string(), "11".to_string()]);
        std::fs::write(path(dir.path()), "{ not json").unwrap();
        let err = SlurmJobs::load(dir.path()).unwrap_err();
        assert!(err.contains("until-decided.json: not a job record"), "{err}");
    }
}
