//! `mmrl slurm`: an sbatch array script for a study, one array task per run of its matrix, each
//! `mmrl run STUDY --index $SLURM_ARRAY_TASK_ID --no-report` into one shared output directory.
//! Paths are absolute and single-quoted for the shell; `#SBATCH` values (which sbatch does not
//! unquote) are refused unless they are plain tokens. Each task logs to
//! `<out>/<study>/slurm/task-<index>.log`.
//!
//! For `mmrl slurm --until-decided` (`cli::slurm_sequential`): [`stage_script`], an array over a
//! chosen list of a stage's matrix indices (task k trains index `indices[k]`), and
//! [`look_script`], the job that takes the look once the stage's array has ended.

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
    /// `--constraint` (node features, e.g. `avx512` or `epyc7763`): keeps a study on one CPU kind.
    pub constraint: Option<String>,
    /// `--nodelist` (e.g. `node[01-04]`).
    pub nodelist: Option<String>,
    /// `--steps` for every run (the study's `steps` when `None`).
    pub steps: Option<usize>,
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

impl SlurmOptions {
    /// Every value checked: counts at least 1, `#SBATCH` values plain tokens.
    pub fn check(&self) -> Result<(), SlurmError> {
        if self.cpus_per_task == 0 {
            return Err(SlurmError { flag: "cpus-per-task", message: "must be at least 1".into() });
        }
        if let Some(p) = &self.partition {
            plain_token("partition", p, &[','])?;
        }
        if let Some(t) = &self.time {
            plain_token("time", t, &[':'])?;
        }
        if let Some(c) = &self.constraint {
            // Slurm's feature expressions: `a&b`, `a|b`, `[a|b]`, `a*2`, `a,b`.
            plain_token("constraint", c, &['&', '|', '[', ']', '*', ',', ':'])?;
        }
        if let Some(n) = &self.nodelist {
            plain_token("nodelist", n, &['[', ']', ','])?;
        }
        if self.gpus_per_task == Some(0) {
            return Err(SlurmError {
                flag: "gpus-per-task",
                message: "must be at least 1 (leave it out for CPU runs)".into(),
            });
        }
        if self.steps == Some(0) {
            return Err(SlurmError { flag: "steps", message: "must be at least 1".into() });
        }
        Ok(())
    }

    /// The device the runs use: `cuda` with GPUs, else `cpu`.
    pub fn device(&self) -> &'static str {
        if self.gpus_per_task.is_some() { "cuda" } else { "cpu" }
    }

    /// The placement settings given (partition, time, constraint, nodelist), by sbatch flag name.
    fn placement(&self) -> impl Iterator<Item = (&'static str, &String)> {
        [
            ("partition", &self.partition),
            ("time", &self.time),
            ("constraint", &self.constraint),
            ("nodelist", &self.nodelist),
        ]
        .into_iter()
        .filter_map(|(flag, value)| value.as_ref().map(|v| (flag, v)))
    }

    /// The `#SBATCH` lines for placement, shared by every job of a study so that its runs and
    /// looks land on the same kind of node.
    fn placement_lines(&self) -> String {
        self.placement().map(|(flag, v)| format!("#SBATCH --{flag}={v}\n")).collect()
    }

    /// `mmrl run`'s flags for a run: `--no-report --device D [--steps N]`.
    fn run_flags(&self) -> String {
        let steps = self.steps.map(|n| format!(" --steps {n}")).unwrap_or_default();
        format!("--no-report --device {}{steps}", self.device())
    }

    /// The flags that give a later `mmrl slurm` the same placement (what a look job passes on).
    pub fn command_flags(&self) -> Vec<String> {
        let mut flags = vec!["--cpus-per-task".to_string(), self.cpus_per_task.to_string()];
        for (flag, v) in self.placement() {
            flags.extend([format!("--{flag}"), v.clone()]);
        }
        if let Some(g) = self.gpus_per_task {
            flags.extend(["--gpus-per-task".to_string(), g.to_string()]);
        }
        if let Some(n) = self.steps {
            flags.extend(["--steps".to_string(), n.to_string()]);
        }
        flags
    }
}

fn absolute(p: &Path) -> String {
    std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf()).display().to_string()
}

/// The lines every array script shares after its `#SBATCH --array`: cores, placement, GPUs, the
/// log per task under `log_dir`, the thread count.
fn array_body(opts: &SlurmOptions, log_dir: &str) -> String {
    let mut s = String::new();
    s.push_str(&format!("#SBATCH --cpus-per-task={}\n", opts.cpus_per_task));
    s.push_str(&opts.placement_lines());
    if let Some(g) = opts.gpus_per_task {
        s.push_str(&format!("#SBATCH --gpus-per-task={g}\n"));
    }
    s.push_str("#SBATCH --output=/dev/null\n");
    s.push_str("set -euo pipefail\n");
    s.push_str(&format!("log_dir={}\n", shell_quote(log_dir)));
    s.push_str("mkdir -p \"$log_dir\"\n");
    s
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
    opts.check()?;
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
    s.push_str(&array_body(opts, &format!("{study_dir}/slurm")));
    s.push_str("exec >>\"$log_dir/task-${SLURM_ARRAY_TASK_ID}.log\" 2>&1\n");
    s.push_str("export RAYON_NUM_THREADS=\"${SLURM_CPUS_PER_TASK:-1}\"\n");
    s.push_str(&format!(
        "exec {} run {} --index \"$SLURM_ARRAY_TASK_ID\" {} --out {}\n",
        shell_quote(&exe),
        shell_quote(&file),
        opts.run_flags(),
        shell_quote(&out)
    ));
    Ok(s)
}

/// One stage of `mmrl slurm --until-decided`: an array of `indices.len()` tasks, task k training
/// run `indices[k]` of `stage_file`'s matrix (the study with the stage's seeds), each logging to
/// `<study_dir>/slurm/look-<look>-index-<i>.log`.
pub fn stage_script(
    study_name: &str,
    look: usize,
    stage_file: &Path,
    out_root: &Path,
    exe: &Path,
    opts: &SlurmOptions,
    indices: &[usize],
) -> Result<String, SlurmError> {
    opts.check()?;
    if indices.is_empty() {
        return Err(SlurmError { flag: "until-decided", message: "a stage array needs at least one run".into() });
    }
    let (file, out, exe) = (absolute(stage_file), absolute(out_root), absolute(exe));
    let log_dir = format!("{out}/{study_name}/slurm");
    let list: Vec<String> = indices.iter().map(usize::to_string).collect();
    let mut s = String::new();
    s.push_str("#!/bin/bash\n");
    s.push_str(&format!(
        "# Written by `mmrl slurm --until-decided`: look {look} of study `{study_name}`, {} run(s) to train.\n",
        indices.len()
    ));
    s.push_str(&format!("#SBATCH --job-name=mmrl-{study_name}-look-{look}\n"));
    s.push_str(&format!("#SBATCH --array=0-{}\n", indices.len() - 1));
    s.push_str(&array_body(opts, &log_dir));
    s.push_str(&format!("indices=({})\n", list.join(" ")));
    s.push_str("index=\"${indices[$SLURM_ARRAY_TASK_ID]}\"\n");
    s.push_str(&format!("exec >>\"$log_dir/look-{look}-index-${{index}}.log\" 2>&1\n"));
    s.push_str("export RAYON_NUM_THREADS=\"${SLURM_CPUS_PER_TASK:-1}\"\n");
    s.push_str(&format!(
        "exec {} run {} --index \"$index\" {} --out {}\n",
        shell_quote(&exe),
        shell_quote(&file),
        opts.run_flags(),
        shell_quote(&out)
    ));
    Ok(s)
}

/// The look job after look `look`'s array: one task, on the same kind of node, that runs
/// `command` (the `mmrl slurm --until-decided` command line that takes the look and submits the
/// next stage), logging to `<study_dir>/slurm/look-<look>.log`.
pub fn look_script(
    study_name: &str,
    look: usize,
    out_root: &Path,
    opts: &SlurmOptions,
    command: &[String],
) -> Result<String, SlurmError> {
    opts.check()?;
    let out = absolute(out_root);
    let log_dir = format!("{out}/{study_name}/slurm");
    let mut s = String::new();
    s.push_str("#!/bin/bash\n");
    s.push_str(&format!(
        "# Written by `mmrl slurm --until-decided`: takes look {look} of study `{study_name}` once its runs ended.\n"
    ));
    s.push_str(&format!("#SBATCH --job-name=mmrl-{study_name}-decide-{look}\n"));
    s.push_str("#SBATCH --cpus-per-task=1\n");
    s.push_str(&opts.placement_lines());
    s.push_str("#SBATCH --output=/dev/null\n");
    s.push_str("set -euo pipefail\n");
    s.push_str(&format!("log_dir={}\n", shell_quote(&log_dir)));
    s.push_str("mkdir -p \"$log_dir\"\n");
    s.push_str(&format!("exec >>\"$log_dir/look-{look}.log\" 2>&1\n"));
    s.push_str("export RAYON_NUM_THREADS=1\n");
    let words: Vec<String> = command.iter().map(|w| shell_quote(w)).collect();
    s.push_str(&format!("exec {}\n", words.join(" ")));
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
    fn a_stage_array_maps_task_ids_to_its_matrix_indices_and_the_look_follows_on_the_same_nodes() {
        let opts = SlurmOptions {
            cpus_per_task: 2,
            constraint: Some("avx512".into()),
            partition: Some("cpu".into()),
            steps: Some(500),
            ..Default::default()
        };
        let (file, out, exe) = (Path::new("/s/stage.toml"), Path::new("/out"), Path::new("/bin/mmrl"));
        let s = stage_script("seq", 2, file, out, exe, &opts, &[4, 5, 9]).unwrap();
        for line in [
            "#SBATCH --array=0-2",
            "#SBATCH --constraint=avx512",
            "#SBATCH --partition=cpu",
            "#SBATCH --cpus-per-task=2",
            "indices=(4 5 9)",
            "index=\"${indices[$SLURM_ARRAY_TASK_ID]}\"",
            "exec >>\"$log_dir/look-2-index-${index}.log\" 2>&1",
            "exec '/bin/mmrl' run '/s/stage.toml' --index \"$index\" --no-report --device cpu --steps 500 --out '/out'",
        ] {
            assert!(s.lines().any(|l| l == line), "missing `{line}` in\n{s}");
        }
        assert!(stage_script("seq", 2, file, out, exe, &opts, &[]).is_err());
        let command: Vec<String> = ["/bin/mmrl", "slurm", "/s/it's.toml", "--look-job"].map(String::from).to_vec();
        let look = look_script("seq", 2, out, &opts, &command).unwrap();
        for line in [
            "#SBATCH --constraint=avx512",
            "#SBATCH --partition=cpu",
            "#SBATCH --cpus-per-task=1",
            "exec >>\"$log_dir/look-2.log\" 2>&1",
            r"exec '/bin/mmrl' 'slurm' '/s/it'\''s.toml' '--look-job'",
        ] {
            assert!(look.lines().any(|l| l == line), "missing `{line}` in\n{look}");
        }
        // The look job's command carries the placement, so the next stage lands on the same kind.
        let flags = opts.command_flags().join(" ");
        assert_eq!(flags, "--cpus-per-task 2 --partition cpu --constraint avx512 --steps 500");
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
