//! `mmrl slurm`: an sbatch array script for a study (`experiment::slurm`), or, with
//! `--until-decided`, the group-sequential rule on a cluster.
//!
//! With `--until-decided` the command fixes the plan (`sequential.json`, as `mmrl run
//! --until-decided` does), submits the first stage's runs as an array job and a look job that
//! depends on it (`afterany`), and returns. The look job runs this same command with
//! `--look-job`: it retakes the looks from the run directories (the local rule's code), checks
//! that every run came from one CPU kind, and submits the next stage's array and look for the
//! pairs still open only, or writes the report when the plan has ended. Runs a look job finds
//! missing after their array ended are recorded and reported, and running the same command again
//! resubmits them; while any recorded job is pending or running, the command only says so. What
//! was submitted is recorded in `<study>/slurm/until-decided.json` (`experiment::slurm_jobs`),
//! and `mmrl status` shows it.

use super::args::Placement;
use super::request::StudyRequest;
use super::sequential::{
    UntilDecided, announce_plan, decidable_variants, fix_plan, lock_study, open_arms, outcome_text, plan_of,
    print_look, retake_looks, with_seeds,
};
use crate::experiment::provenance::utc_now;
use crate::experiment::report::ReportOptions;
use crate::experiment::slurm::{SlurmOptions, look_script, sbatch_script, shell_quote, stage_script};
use crate::experiment::slurm_jobs::{self, SlurmJobs, Submission};
use crate::experiment::study_runner::{self, RunState};
use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};

/// `mmrl slurm`'s request.
pub(super) struct SlurmRequest<'a> {
    /// The study file.
    pub file: &'a Path,
    /// `--out`: the shared output root (default: the study's `output`).
    pub out: Option<PathBuf>,
    /// `--script`: where the array script goes (without `--until-decided`).
    pub script: Option<PathBuf>,
    /// The `#SBATCH` settings and `--steps`.
    pub opts: SlurmOptions,
    /// `--max-memory`: the memory budget (GiB) the study's runs are checked against.
    pub max_memory: Option<f64>,
}

/// `mmrl slurm FILE` without `--until-decided`: write the array script, say how to submit it.
pub(super) fn write_array_script(request: &SlurmRequest) -> Result<()> {
    let checked = check(request)?;
    let study = &checked.study;
    let root = &checked.out_root;
    let exe = std::env::current_exe()?;
    let text = sbatch_script(study, request.file, root, &exe, &request.opts)?;
    let path =
        request.script.clone().unwrap_or_else(|| root.join(&study.settings.name).join("slurm").join("array.sbatch"));
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    crate::engine::checkpoint::write_atomically(&path, text.as_bytes())
        .with_context(|| format!("cannot write {}", path.display()))?;
    let study_dir = std::path::absolute(root.join(&study.settings.name))?;
    println!("wrote {} ({} array tasks)", path.display(), study.matrix().len());
    println!("submit it:        sbatch {}", shell_quote(&std::path::absolute(&path)?.display().to_string()));
    println!("when it finishes: mmrl report {}", shell_quote(&study_dir.display().to_string()));
    Ok(())
}

/// The study and the command line's overrides checked as `mmrl run` checks them (the runs are
/// the CPU runs' or, with GPUs, checked for the CPU here and run on `cuda` there).
fn check(request: &SlurmRequest) -> Result<StudyRequest> {
    request.opts.check()?;
    let placement = Placement {
        steps: request.opts.steps,
        out: request.out.clone(),
        device: "cpu".into(),
        max_memory: request.max_memory,
    };
    StudyRequest::check(request.file, &placement)
}

/// `mmrl slurm FILE --until-decided`: take the looks the finished runs allow and submit the next
/// stage (or end the plan); `look_job` when a look job of the study runs it.
pub(super) fn decide_on_cluster(request: &SlurmRequest, asked: &UntilDecided, look_job: bool) -> Result<()> {
    let checked = check(request)?;
    let study = &checked.study;
    let variants = decidable_variants(study)?;
    let plan = plan_of(asked, study)?;
    let root = std::path::absolute(&checked.out_root)?;
    let study_dir = root.join(&study.settings.name);
    let first_seed = study.settings.first_seed;
    std::fs::create_dir_all(&study_dir).with_context(|| study_dir.display().to_string())?;
    let _lock = lock_study(&study_dir, "`mmrl slurm --until-decided` command")?;
    let plan = fix_plan(&study_dir, &plan, &study.report, first_seed, asked.new_plan)?;
    announce_plan(&study_dir, &plan, &study.report);
    let mut jobs = SlurmJobs::load(&study_dir).map_err(anyhow::Error::msg)?;
    let own = if look_job { std::env::var("SLURM_JOB_ID").ok() } else { None };
    let others: Vec<String> = jobs.job_ids().into_iter().filter(|id| Some(id) != own.as_ref()).collect();
    let live = slurm_jobs::live_jobs(&others)?;
    if !live.is_empty() {
        let listed: Vec<String> = live.iter().map(|(id, state)| format!("{id} ({state})")).collect();
        eprintln!(
            "until decided: this study's jobs are still in the queue: {}; nothing submitted (their look job goes \
             on from there; `mmrl status {}` shows the looks)",
            listed.join(", "),
            request.file.display()
        );
        return Ok(());
    }
    let taken = match retake_looks(&study_dir, &plan, &study.report, first_seed) {
        Ok(t) => t,
        Err(e) => {
            jobs.stopped = format!("{e:#}");
            jobs.save(&study_dir).map_err(anyhow::Error::msg)?;
            return Err(e);
        }
    };
    jobs.stopped.clear();
    for k in 0..taken.looks.len() {
        eprintln!("look {} of {} ({} seeds per arm):", k + 1, plan.stages.len(), plan.stages[k]);
        print_look(&taken, k);
    }
    let all_decided = taken.looks.last().is_some_and(|l| l.iter().all(|p| !p.decided.is_empty()));
    if taken.all_looks_taken() || all_decided {
        let options = ReportOptions { settings: study.report.clone(), ..Default::default() };
        super::run::write_report_or_fail(&study_dir, &options)?;
        jobs.failed.clear();
        jobs.finished = outcome_text(&taken);
        jobs.save(&study_dir).map_err(anyhow::Error::msg)?;
        eprintln!("until decided: {}", jobs.finished);
        return Ok(());
    }
    let k = taken.looks.len();
    let n = plan.stages[k];
    let arms = open_arms(Some(&taken), k, &variants);
    let stage_file = with_seeds(request.file, n, &study_dir)?;
    let stage_study = crate::config::load_study(&stage_file)?;
    let matrix = stage_study.matrix();
    let (indices, specs): (Vec<usize>, Vec<_>) =
        matrix.into_iter().enumerate().filter(|(_, r)| arms.contains(&r.variant)).unzip();
    let planned_runs = study_runner::plan(&stage_study, specs, &root, request.opts.steps)?;
    let (indices, missing): (Vec<usize>, Vec<String>) = indices
        .into_iter()
        .zip(&planned_runs)
        .filter(|(_, p)| p.state != RunState::Done)
        .map(|(i, p)| (i, p.dir.display().to_string()))
        .unzip();
    if missing.is_empty() {
        bail!(
            "look {} of {}: every run of its arms is finished, yet the look cannot be taken (a run without the \
             claim measure?): see `mmrl report {}`",
            k + 1,
            plan.stages.len(),
            study_dir.display()
        );
    }
    if look_job && jobs.submissions.last().is_some_and(|s| s.look == k + 1) {
        jobs.failed = missing.clone();
        jobs.save(&study_dir).map_err(anyhow::Error::msg)?;
        bail!(
            "look {} of {}: {} run(s) did not finish although their array job ended (failed, cancelled or lost; \
             see {}/slurm/look-{}-index-*.log):\n  {}\nRun the same `mmrl slurm ... --until-decided` command again \
             to resubmit them",
            k + 1,
            plan.stages.len(),
            missing.len(),
            study_dir.display(),
            k + 1,
            missing.join("\n  ")
        );
    }
    jobs.failed.clear();
    let stage = Stage { look: k + 1, seeds: n, file: &stage_file, indices: &indices, runs: &missing };
    let submission = submit_stage(request, &plan, &root, &study_dir, &stage)?;
    eprintln!(
        "until decided: look {} of {}: {} run(s) submitted as array job {}, the look as job {} after it",
        k + 1,
        plan.stages.len(),
        missing.len(),
        submission.array_job,
        submission.look_job
    );
    jobs.submissions.push(submission);
    jobs.save(&study_dir).map_err(anyhow::Error::msg)?;
    Ok(())
}

/// The runs one look still needs.
struct Stage<'a> {
    /// The look (1-based).
    look: usize,
    /// Seeds per arm at it.
    seeds: usize,
    /// The study with that many seeds (`with_seeds`).
    file: &'a Path,
    /// The runs' indices in its matrix.
    indices: &'a [usize],
    /// Their run directories.
    runs: &'a [String],
}

/// Write and submit `stage`'s array and the look job after it, whose command fixes the same
/// `plan` (its stages and spending given explicitly).
fn submit_stage(
    request: &SlurmRequest,
    plan: &crate::stats::SequentialPlan,
    root: &Path,
    study_dir: &Path,
    stage: &Stage,
) -> Result<Submission> {
    let look = stage.look;
    let name = study_dir.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default();
    let exe = std::env::current_exe()?;
    let slurm_dir = study_dir.join("slurm");
    std::fs::create_dir_all(&slurm_dir).with_context(|| slurm_dir.display().to_string())?;
    let write = |file: &str, text: String| -> Result<PathBuf> {
        let path = slurm_dir.join(file);
        crate::engine::checkpoint::write_atomically(&path, text.as_bytes())
            .with_context(|| path.display().to_string())?;
        Ok(path)
    };
    let array = write(
        &format!("look-{look}.sbatch"),
        stage_script(&name, look, stage.file, root, &exe, &request.opts, stage.indices)?,
    )?;
    let array_job = slurm_jobs::submit(&array, None)?;
    let stages: Vec<String> = plan.stages.iter().map(usize::to_string).collect();
    let mut command = vec![
        exe.display().to_string(),
        "slurm".to_string(),
        std::path::absolute(request.file)?.display().to_string(),
        "--until-decided".to_string(),
        "--look-job".to_string(),
        "--stages".to_string(),
        stages.join(","),
        "--spending".to_string(),
        plan.spending.name().to_string(),
        "--out".to_string(),
        root.display().to_string(),
    ];
    command.extend(request.opts.command_flags());
    if let Some(m) = request.max_memory {
        command.extend(["--max-memory".to_string(), m.to_string()]);
    }
    let decide = write(&format!("decide-{look}.sbatch"), look_script(&name, look, root, &request.opts, &command)?)?;
    let look_job = slurm_jobs::submit(&decide, Some(&array_job)).with_context(|| {
        format!(
            "array job {array_job} was submitted, its look job was not: cancel it (scancel {array_job}) or let it \
             finish, then run the same command again"
        )
    })?;
    Ok(Submission { look, seeds: stage.seeds, array_job, look_job, runs: stage.runs.to_vec(), submitted: utc_now() })
}
