//! `mmrl slurm`: an sbatch array script for a study, one array task per run of its matrix, each
//! `mmrl run STUDY --index $SLURM_ARRAY_TASK_ID --no-report` into one shared output directory.
//! Paths are absolute and single-quoted for the shell; `#SBATCH` values (which sbatch does not
//! unquote) are refused unless they are plain tokens. Each task logs to
//! `<out>/<study>/slurm/task-<index>.log`.

use crate::config::Study;
use std::path::Path;

/// The `#SBATCH` settings.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SlurmOptions {
    /// `--partition`.
    pub partition: Option<String>,
    /// `--time` (e.g. `12:00:00` or `1-00:00:00`).
    pub time: Option<String>,
    /// `--gpus-per-task`; given, runs use `--device cuda`.
    pub gpus_per_task: Option<usize>,
    /// `--cpus-per-task` (also each run's thread count).
    pub cpus_per_task: usize,
}

/// A setting the script cannot carry.
#[derive(Debug, PartialEq, thiserror::Error)]
#[error("--{flag}: {message}")]
pub struct SlurmError {
    /// The command-line flag.
    pub flag: &'static str,
    /// What is wrong and what is allowed.
    pub message: String,
}

/// `s` single-quoted for a POSIX shell (`'` becomes `'\''`).
pub fn shell_quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

fn plain_token(flag: &'static str, value: &str, extra: &[char]) -> Result<(), SlurmError> {
    let ok = !value.is_empty()
        && value.chars().all(|c| c.is_ascii_alphanumeric() || "_-.".contains(c) || extra.contains(&c));
    if ok {
        Ok(())
    } else {
        Err(SlurmError {
            flag,
            message: format!(
                "`{value}` is not allowed: use letters, digits, `_`, `-`, `.`{}",
                if extra.is_empty() { String::new() } else { format!(" and {extra:?}") }
            ),
        })
    }
}

/// The sbatch script for every run of `study`: `study_file` and `out_root` are made absolute,
/// `exe` is the mmrl binary the tasks run.
pub fn sbatch_script(
    study: &Study,
    study_file: &Path,
    out_root: &Path,
    exe: &Path,
    opts: &SlurmOptions,
) -> Result<String, SlurmError> {
    let runs = study.matrix().len();
    if opts.cpus_per_task == 0 {
        return Err(SlurmError { flag: "cpus-per-task", message: "must be at least 1".into() });
    }
    if let Some(p) = &opts.partition {
        plain_token("partition", p, &[','])?;
    }
    if let Some(t) = &opts.time {
        plain_token("time", t, &[':'])?;
    }
    if opts.gpus_per_task == Some(0) {
        return Err(SlurmError {
            flag: "gpus-per-task",
            message: "must be at least 1 (leave it out for CPU runs)".into(),
        });
    }
    let absolute = |p: &Path| std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf()).display().to_string();
    let (file, out, exe) = (absolute(study_file), absolute(out_root), absolute(exe));
    let name = &study.settings.name;
    let study_dir = format!("{out}/{name}");
    let script_path = format!("{study_dir}/slurm/array.sbatch");
    let mut s = String::new();
    s.push_str("#!/bin/bash\n");
    s.push_str(&format!("# Written by `mmrl slurm`: one array task per run of study `{name}` ({runs} runs).\n"));
    s.push_str(&format!("# Submit:     sbatch {}\n", shell_quote(&script_path)));
    s.push_str(&format!("# Afterwards: {} report {}\n", shell_quote(&exe), shell_quote(&study_dir)));
    s.push_str(&format!("#SBATCH --job-name=mmrl-{name}\n"));
    s.push_str(&format!("#SBATCH --array=0-{}\n", runs - 1));
    s.push_str(&format!("#SBATCH --cpus-per-task={}\n", opts.cpus_per_task));
    if let Some(p) = &opts.partition {
        s.push_str(&format!("#SBATCH --partition={p}\n"));
    }
    if let Some(t) = &opts.time {
        s.push_str(&format!("#SBATCH --time={t}\n"));
    }
    if let Some(g) = opts.gpus_per_task {
        s.push_str(&format!("#SBATCH --gpus-per-task={g}\n"));
    }
    s.push_str("#SBATCH --output=/dev/null\n");
    s.push_str("set -euo pipefail\n");
    s.push_str(&format!("log_dir={}\n", shell_quote(&format!("{study_dir}/slurm"))));
    s.push_str("mkdir -p \"$log_dir\"\n");
    s.push_str("exec >>\"$log_dir/task-${SLURM_ARRAY_TASK_ID}.log\" 2>&1\n");
    s.push_str("export RAYON_NUM_THREADS=\"${SLURM_CPUS_PER_TASK:-1}\"\n");
    let device = if opts.gpus_per_task.is_some() { "cuda" } else { "cpu" };
    s.push_str(&format!(
        "exec {} run {} --index \"$SLURM_ARRAY_TASK_ID\" --no-report --device {device} --out {}\n",
        shell_quote(&exe),
        shell_quote(&file),
        shell_quote(&out)
    ));
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quoting_survives_spaces_quotes_and_dollars() {
        assert_eq!(shell_quote("a b"), "'a b'");
        assert_eq!(shell_quote("it's $HOME"), r"'it'\''s $HOME'");
    }

    #[test]
    fn sbatch_values_must_be_plain_tokens() {
        assert!(plain_token("partition", "gpu,debug", &[',']).is_ok());
        let err = plain_token("partition", "gpu\n#SBATCH --x", &[',']).unwrap_err();
        assert!(err.to_string().starts_with("--partition: `gpu"), "{err}");
        assert!(plain_token("time", "1-00:00:00", &[':']).is_ok());
        assert!(plain_token("time", "12 h", &[':']).is_err());
    }
}
