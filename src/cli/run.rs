//! `mmrl run`: every run of a study's matrix (skipping finished ones, resuming partial ones),
//! one after another or as parallel processes, then the report.

use super::args::Placement;
use super::request::StudyRequest;
use crate::experiment::study_runner::{PlannedRun, RunState, at_index, filter, plan};
use crate::experiment::{resolved_config, reuse, train};
use anyhow::{Result, bail};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// Which runs `mmrl run` trains, and how many at a time.
pub(super) struct RunSelection<'a> {
    /// Parallel runs (processes).
    pub jobs: usize,
    /// `--only key=value,...`.
    pub only: Option<&'a str>,
    /// `--index I`.
    pub index: Option<usize>,
    /// `--reuse DIR` directories.
    pub reuse: &'a [PathBuf],
    /// `--no-start-after`: no run starts later than this after launch.
    pub no_start_after: Option<Duration>,
}

/// Run `mmrl run`.
pub(super) fn run_study(
    file: &std::path::Path,
    &RunSelection { jobs, only, index, reuse, no_start_after }: &RunSelection,
    placement: &Placement,
    report: bool,
) -> Result<()> {
    let launched = Instant::now();
    // A window too long for the clock to represent is no deadline at all.
    let start_before = no_start_after.and_then(|d| launched.checked_add(d));
    if jobs == 0 {
        bail!("--jobs must be at least 1");
    }
    let request = StudyRequest::check(file, placement)?;
    let (study, steps, root) = (&request.study, request.steps, &request.out_root);
    let mut runs = study.matrix();
    if let Some(i) = index {
        runs = at_index(runs, i)?;
    }
    if let Some(o) = only {
        runs = filter(runs, o)?;
    }
    for source in reuse {
        match std::fs::metadata(source) {
            Ok(m) if m.is_dir() => {}
            Ok(_) => bail!(
                "--reuse {}: not a directory (give another study's directory, e.g. runs/mini-main)",
                source.display()
            ),
            Err(e) => bail!("--reuse {}: {e} (give another study's directory, e.g. runs/mini-main)", source.display()),
        }
    }
    let mut planned = plan(study, runs, root, steps)?;
    adopt_reusable(study, &mut planned, reuse, steps)?;
    let total = planned.len();
    let todo: Vec<_> = planned.into_iter().filter(|p| p.state != RunState::Done).collect();
    eprintln!(
        "study `{}`: {total} run(s), {} already done, {} to run",
        study.settings.name,
        total - todo.len(),
        todo.len()
    );
    let mut failures = Vec::new();
    let mut not_started = Vec::new();
    let mut elsewhere: Vec<(PathBuf, String)> = Vec::new();
    let skipped = |p: &PlannedRun, k: usize, holder: &dyn std::fmt::Display| {
        eprintln!("[run {}/{}] {}: SKIPPED, being trained by {holder}", k + 1, todo.len(), p.dir.display());
        (p.dir.clone(), holder.to_string())
    };
    if jobs <= 1 {
        for (k, p) in todo.iter().enumerate() {
            if start_before.is_some_and(|t| Instant::now() >= t) {
                not_started.extend(todo[k..].iter().map(|p| p.dir.display().to_string()));
                break;
            }
            if let Some(holder) = crate::experiment::run_lock::live_holder(&p.dir) {
                elsewhere.push(skipped(p, k, &holder));
                continue;
            }
            let v = study.variant(&p.spec.variant).expect("matrix variants exist");
            eprintln!(
                "[run {}/{}] {} / {} / seed {}",
                k + 1,
                todo.len(),
                p.spec.variant,
                p.spec.condition,
                p.spec.seed
            );
            match train(study, v, &p.spec.condition, p.spec.seed, &request.train_options(true, false)) {
                Ok(_) => {}
                // Taken by another runner between the check above and the lock.
                Err(crate::experiment::train::TrainError::Locked(crate::experiment::run_lock::LockError::Busy {
                    holder,
                    ..
                })) => elsewhere.push(skipped(p, k, &holder)),
                Err(e) => {
                    eprintln!("error: {}/{}/seed-{}: {e}", p.spec.variant, p.spec.condition, p.spec.seed);
                    failures.push(p.dir.display().to_string());
                }
            }
        }
    } else {
        let exe = std::env::current_exe()?;
        let snapshot = crate::experiment::parallel::StudySnapshot::write(file, &root.join(&study.settings.name))?;
        let settings = crate::experiment::parallel::ChildSettings {
            exe: &exe,
            study_file: snapshot.path(),
            root,
            steps,
            device: &request.device_name,
            steps_per_run: request.steps_per_run(),
        };
        let outcome = crate::experiment::parallel::run_parallel(&todo, jobs, &settings, start_before)?;
        (failures, not_started, elsewhere) = (outcome.failures, outcome.not_started, outcome.elsewhere);
    }
    if let Some(window) = no_start_after.filter(|_| !not_started.is_empty()) {
        eprintln!(
            "{} run(s) not started (--no-start-after {}); the same command trains them later:\n  {}",
            not_started.len(),
            super::duration::format_duration(window),
            not_started.join("\n  ")
        );
    }
    if !failures.is_empty() {
        bail!("{} run(s) failed:\n  {}", failures.len(), failures.join("\n  "));
    }
    // Runs another runner was training are not failures. Whichever runner ends last finds them
    // all finished (each writes its summaries before it checks) and writes the report.
    let unfinished: Vec<String> = elsewhere
        .iter()
        .filter(|(dir, _)| !dir.join("summary.json").is_file())
        .map(|(dir, holder)| format!("{} (being trained by {holder})", dir.display()))
        .collect();
    if !unfinished.is_empty() {
        eprintln!(
            "{} run(s) being trained by another process, which finishes them and writes the report:\n  {}",
            unfinished.len(),
            unfinished.join("\n  ")
        );
        return Ok(());
    }
    if !report {
        return Ok(());
    }
    let study_dir = request.study_dir();
    let options = crate::experiment::report::ReportOptions { settings: study.report.clone(), ..Default::default() };
    write_report_or_fail(&study_dir, &options)
}

/// The report files a failed report moves aside (`report.md` -> `report.md.stale`), so that no
/// report of an earlier set of runs stands beside runs it does not describe.
const REPORT_FILES: [&str; 3] = ["report.md", "report.csv", "comparisons.csv"];

/// Write the study's report after its runs; when it cannot be written, the earlier report files
/// are moved aside (`.stale`) and the error says why, so the command fails instead of leaving an
/// out-of-date report in place.
pub(super) fn write_report_or_fail(
    study_dir: &std::path::Path,
    options: &crate::experiment::report::ReportOptions,
) -> Result<()> {
    match crate::experiment::report::write_report_with(study_dir, options) {
        Ok(_) => {
            eprintln!("report: {}", study_dir.join("report.md").display());
            Ok(())
        }
        Err(e) => {
            let mut moved = Vec::new();
            for name in REPORT_FILES {
                let from = study_dir.join(name);
                let to = study_dir.join(format!("{name}.stale"));
                if from.is_file() && std::fs::rename(&from, &to).is_ok() {
                    moved.push(to.display().to_string());
                }
            }
            let note = if moved.is_empty() {
                String::new()
            } else {
                format!(
                    "\nthe earlier report, which does not describe these runs, is moved aside: {}",
                    moved.join(", ")
                )
            };
            bail!("the runs are done, but no report was written: {e}{note}")
        }
    }
}

/// Runs not yet started that adopt an identical finished run of a `--reuse` directory
/// ([`reuse`]); they are marked done.
fn adopt_reusable(
    study: &crate::config::Study,
    planned: &mut [PlannedRun],
    sources: &[PathBuf],
    steps: Option<usize>,
) -> Result<()> {
    let steps = steps.unwrap_or(study.settings.steps);
    let mut adopted = 0;
    for p in planned.iter_mut().filter(|p| p.state == RunState::Fresh) {
        let v = study.variant(&p.spec.variant).expect("matrix variants exist");
        let config = resolved_config(v, &p.spec.condition, p.spec.seed, steps);
        let Some(source) =
            sources.iter().find_map(|s| reuse::find_reusable(s, &p.spec.condition, p.spec.seed, &config))
        else {
            continue;
        };
        reuse::adopt(&source, &p.dir, &p.spec.variant, &config)?;
        eprintln!("reused {} for {}/{}/seed-{}", source.display(), p.spec.variant, p.spec.condition, p.spec.seed);
        p.state = RunState::Done;
        adopted += 1;
    }
    if !sources.is_empty() {
        eprintln!("--reuse: {adopted} run(s) adopted, the others train");
    }
    Ok(())
}
