//! `mmrl train`: one run of a study into its run directory, refusing to overwrite a finished or
//! checkpointed run without `--resume`.

use super::args::TrainArgs;
use super::request::StudyRequest;
use super::study::pick_variant;
use crate::experiment::train;
use anyhow::{Result, bail};
use std::path::{Path, PathBuf};

/// Run `mmrl train`.
pub(super) fn train_command(args: TrainArgs) -> Result<()> {
    let TrainArgs { file, variant, condition, seed, placement, resume, resume_if_any, any_seed, progress_file } = args;
    let request = StudyRequest::check(&file, &placement)?;
    let study = &request.study;
    let v = pick_variant(study, variant.as_deref())?;
    let condition = match condition {
        Some(c) if v.conditions.contains(&c) => c,
        Some(c) => {
            bail!("variant `{}` has no condition `{c}`; its conditions are {}", v.name, v.conditions.join(", "))
        }
        None => v.conditions[0].clone(),
    };
    let (first, count) = (study.settings.first_seed, study.settings.seeds as u64);
    let seed = seed.unwrap_or(first);
    // Into the study's own output a foreign seed would join the study's runs (and its
    // report); elsewhere (an explicit --out) it stands alone.
    // `--out` naming the study's own output (`--out runs`) is the study's output too.
    let into_study_output = !request.out_given || same_directory(&request.out_root, Path::new(&study.settings.output));
    if !any_seed && into_study_output && !(first..first + count).contains(&seed) {
        bail!(
            "--seed {seed} is outside the study's seeds {first}..={} (study.seeds = {count}, first_seed = {first}); \
             pass --any-seed to train it into the study's output anyway, or --out for a separate directory",
            first + count - 1
        );
    }
    let dir = crate::experiment::run_dir(&request.out_root, &study.settings.name, &v.name, &condition, seed);
    let checkpointed = crate::experiment::checkpoint::has_checkpoint(&dir);
    if !resume && !resume_if_any {
        if dir.join("summary.json").is_file() {
            bail!(
                "{} holds a finished run (summary.json); pass --resume to keep it (a finished run is not \
                 rerun), or choose another --out",
                dir.display()
            );
        }
        if checkpointed {
            bail!(
                "{} holds a partial run with a checkpoint; pass --resume to continue it, or choose another --out",
                dir.display()
            );
        }
    }
    if resume && !checkpointed {
        let stale = if dir.join("checkpoint.new").exists() {
            " (checkpoint.new/ is an unfinished write, not a checkpoint)"
        } else {
            ""
        };
        bail!("--resume: {} has no checkpoint to resume{stale}; run without --resume to start it", dir.display());
    }
    let resume = resume || resume_if_any;
    let summary = train(study, v, &condition, seed, &request.train_options(resume, progress_file))?;
    println!(
        "{}: final eval return {:.2} +- {:.2} over {} episodes ({} steps, {:.0} s)",
        summary.dir.display(),
        summary.final_eval.mean_return,
        summary.final_eval.std_return,
        summary.final_eval.returns.len(),
        summary.steps,
        summary.seconds
    );
    Ok(())
}

/// Whether `a` and `b` name the same directory (resolved through links where they exist, else
/// made absolute and normalised lexically).
fn same_directory(a: &Path, b: &Path) -> bool {
    let resolve = |p: &Path| {
        std::fs::canonicalize(p).unwrap_or_else(|_| {
            let abs = std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
            abs.components().fold(PathBuf::new(), |mut acc, c| {
                match c {
                    std::path::Component::ParentDir => {
                        acc.pop();
                    }
                    std::path::Component::CurDir => {}
                    other => acc.push(other),
                }
                acc
            })
        })
    };
    resolve(a) == resolve(b)
}
