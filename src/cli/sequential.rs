//! `mmrl run FILE --until-decided`: add seeds in stages until every compared pair is told apart
//! or the last stage is reached. At each stage the study runs with that many seeds per arm (only
//! the arms of pairs still open; finished runs are skipped, so the command resumes), then the
//! looks are retaken from the run directories (`experiment::report::sequential`), the record is
//! written to `sequential.json`, and the report says at which look each pair was decided.

use super::args::Placement;
use super::request::StudyRequest;
use super::run::{RunSelection, run_study};
use crate::engine::checkpoint::write_atomically;
use crate::experiment::report::comparisons::pairs;
use crate::experiment::report::sequential::{self, SequentialRecord};
use crate::experiment::report::{ReportOptions, collect};
use crate::experiment::run_lock::{LockError, RunLock};
use crate::stats::sequential::MAX_STAGE_SEEDS;
use crate::stats::{SequentialPlan, Spending};
use anyhow::{Context, Result, bail};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// The directory under the study directory whose lock one `--until-decided` runner holds.
const LOCK_DIR: &str = ".until-decided";

/// Parse `--stages 3,5,7,10`.
fn parse_stages(text: &str) -> Result<Vec<usize>> {
    text.split(',')
        .map(|s| s.trim().parse::<usize>().with_context(|| format!("--stages `{text}`: `{s}` is not a seed count")))
        .collect()
}

/// What `--until-decided` was asked for on the command line.
pub(super) struct UntilDecided<'a> {
    /// `--max-seeds` (default [`DEFAULT_MAX_SEEDS`]).
    pub max_seeds: Option<usize>,
    /// `--stages`.
    pub stages: Option<&'a str>,
    /// `--spending`.
    pub spending: Spending,
    /// `--new-plan`: replace a recorded plan (kept as `sequential.superseded-<k>.json`).
    pub new_plan: bool,
}

/// `--max-seeds` when not given.
pub(super) const DEFAULT_MAX_SEEDS: usize = 10;

/// The plan's stages from the command line and the study's seeds, every bound checked with a
/// message naming the flag (or the study key) at fault.
pub(super) fn stages_of(asked: &UntilDecided, study_seeds: usize) -> Result<Vec<usize>> {
    if let Some(m) = asked.max_seeds {
        if m < 2 {
            bail!("--max-seeds must be at least 2 (a look compares at least 2 seeds per arm), got {m}");
        }
        if m > MAX_STAGE_SEEDS {
            bail!("--max-seeds must be at most {MAX_STAGE_SEEDS} (a study's seeds bound), got {m}");
        }
    }
    match asked.stages {
        Some(text) => {
            // Each look's bound (at most MAX_STAGE_SEEDS) is `SequentialPlan::new`'s.
            let stages = parse_stages(text)?;
            if let Some(m) = asked.max_seeds
                && stages.last().is_some_and(|&n| n > m)
            {
                bail!("--stages {stages:?} go beyond --max-seeds {m}");
            }
            Ok(stages)
        }
        None => {
            let max = asked.max_seeds.unwrap_or(DEFAULT_MAX_SEEDS);
            if study_seeds < 2 {
                bail!(
                    "the first look is at the study's seeds = {study_seeds}, and a look needs at least 2 seeds per arm: \
                     set [study] seeds >= 2 or give --stages"
                );
            }
            if study_seeds > max {
                bail!(
                    "--max-seeds {max}{} is below the study's seeds = {study_seeds}, where the first look is: \
                     raise --max-seeds, lower [study] seeds, or give --stages",
                    if asked.max_seeds.is_none() { " (the default)" } else { "" }
                );
            }
            SequentialPlan::default_stages(study_seeds, max).map_err(|e| anyhow::anyhow!("--max-seeds {max}: {e}"))
        }
    }
}

/// Fix the plan in `study_dir` before any run: a recorded plan must be this one (else refused,
/// naming both, unless `new_plan`, which keeps the old record as `sequential.superseded-<k>.json`);
/// finished seeds beyond the plan's last look are refused (the looks would leave them out); then
/// the plan is written with no looks. Returns `plan` under the rule for looks that cannot decide
/// that the study's record holds (a plan recorded before that rule keeps spending at every look).
pub(super) fn fix_plan(
    study_dir: &Path,
    plan: &SequentialPlan,
    settings: &crate::config::ReportSettings,
    first_seed: u64,
    new_plan: bool,
) -> Result<SequentialPlan> {
    let planned = &SequentialRecord::planned(plan, settings);
    let path = study_dir.join(sequential::FILE);
    // The record `--new-plan` replaces; moved aside only once every check below has passed, so a
    // refused command leaves the study directory as it was.
    let mut replaced: Option<SequentialRecord> = None;
    if let Ok(text) = std::fs::read_to_string(&path) {
        let recorded: SequentialRecord = serde_json::from_str(&text).with_context(|| {
            format!("{}: not a sequential record (move it away to start a new plan)", path.display())
        })?;
        if !recorded.same_plan(planned) {
            if !new_plan {
                bail!(
                    "{} holds this study's plan, fixed before its runs: {} ({} look(s) taken).\n\
                     This command asks for another: {}.\n\
                     A plan changed after its results are seen is not the plan: rerun with the recorded plan \
                     (--stages {}{}, and the study file's [report] as it was), or start a new plan with --new-plan \
                     (the old record is kept beside it and named in the report) or under a new [study] name",
                    path.display(),
                    recorded.plan_text(),
                    recorded.looks.len(),
                    planned.plan_text(),
                    recorded.stages.iter().map(usize::to_string).collect::<Vec<_>>().join(","),
                    if recorded.spending == "pocock" {
                        String::new()
                    } else {
                        format!(" --spending {}", recorded.spending)
                    },
                );
            }
            replaced = Some(recorded);
        }
    }
    let last = *planned.stages.last().expect("a plan has stages");
    let (runs, _) = collect(study_dir).unwrap_or_default();
    let beyond: BTreeSet<String> = runs
        .iter()
        .filter(|r| r.seed >= first_seed + last as u64)
        .map(|r| format!("{} / {} seed {}", r.variant, r.condition, r.seed))
        .collect();
    if !beyond.is_empty() {
        bail!(
            "{} holds {} finished run(s) beyond this plan's last look ({last} seeds per arm, seeds {first_seed}..{}): \
             {}. The looks would leave them out. Plan looks that end at or above the seeds already trained, or \
             start the plan under a new [study] name",
            study_dir.display(),
            beyond.len(),
            first_seed + last as u64 - 1,
            beyond.into_iter().take(5).collect::<Vec<_>>().join(", ")
        );
    }
    if let Some(recorded) = replaced {
        let kept = (1..).map(sequential::superseded_file).find(|f| !study_dir.join(f).exists()).expect("a free name");
        std::fs::rename(&path, study_dir.join(&kept)).with_context(|| path.display().to_string())?;
        eprintln!("until decided: --new-plan: the recorded plan ({}) is kept as {kept}", recorded.plan_text());
    }
    if !path.is_file() {
        write_atomically(&path, serde_json::to_string_pretty(planned)?.as_bytes())
            .with_context(|| path.display().to_string())?;
        return Ok(plan.clone());
    }
    let text = std::fs::read_to_string(&path).with_context(|| path.display().to_string())?;
    let recorded: SequentialRecord =
        serde_json::from_str(&text).with_context(|| format!("{}: not a sequential record", path.display()))?;
    let rule = recorded.impossible_rule().map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    Ok(plan.clone().with_impossible(rule))
}

/// `file`'s study with `seeds` seeds, written beside the runs (the parallel runner snapshots it).
pub(super) fn with_seeds(file: &Path, seeds: usize, study_dir: &Path) -> Result<PathBuf> {
    let text = std::fs::read_to_string(file).with_context(|| file.display().to_string())?;
    let mut raw: toml::Table = text.parse().with_context(|| file.display().to_string())?;
    let study = raw.get_mut("study").and_then(toml::Value::as_table_mut).context("the study file has no [study]")?;
    study.insert("seeds".into(), toml::Value::Integer(seeds as i64));
    std::fs::create_dir_all(study_dir).with_context(|| study_dir.display().to_string())?;
    let path = study_dir.join(format!(".until-decided-{seeds}-seeds.toml"));
    let body = format!(
        "# written by `mmrl run --until-decided` from {} with seeds = {seeds}\n{}",
        file.display(),
        toml::to_string(&raw)?
    );
    write_atomically(&path, body.as_bytes()).with_context(|| path.display().to_string())?;
    Ok(path)
}

/// The study's variants, after checking that `--until-decided` has pairs to decide: the
/// `[report] focus` names a variant, and there are at least two.
pub(super) fn decidable_variants(study: &crate::config::Study) -> Result<Vec<String>> {
    let variants: Vec<String> = study.variants.iter().map(|v| v.name.clone()).collect();
    if let Some(focus) = &study.report.focus
        && !variants.contains(focus)
    {
        bail!("[report] focus `{focus}` is not a variant of this study; variants are {}", variants.join(", "));
    }
    if pairs(&variants, study.report.focus.as_deref()).is_empty() {
        bail!(
            "--until-decided decides pairs of variants, and study `{}` has one variant ({}): add a [[variant]] to \
             compare it with, or use `mmrl run` without --until-decided",
            study.settings.name,
            variants.join(", ")
        );
    }
    Ok(variants)
}

/// The plan `asked` for on `study`: its stages, alpha 0.05 and the spending function.
pub(super) fn plan_of(asked: &UntilDecided, study: &crate::config::Study) -> Result<SequentialPlan> {
    let stages = stages_of(asked, study.settings.seeds)?;
    SequentialPlan::new(stages, 0.05, asked.spending).map_err(|e| anyhow::anyhow!("--stages: {e}"))
}

/// Take the study's one sequential lock (`<study>/.until-decided/lock`): one runner (or one
/// cluster look at a time) per study directory; `who` names the command for the message.
pub(super) fn lock_study(study_dir: &Path, who: &str) -> Result<RunLock> {
    let lock_dir = study_dir.join(LOCK_DIR);
    std::fs::create_dir_all(&lock_dir).with_context(|| lock_dir.display().to_string())?;
    RunLock::acquire(&lock_dir).map_err(|e| match e {
        LockError::Busy { holder, lock, .. } => anyhow::anyhow!(
            "{} is being decided by another {who} ({holder}); two would judge looks \
             while the other trains them. Wait for it; if no such process runs, delete {lock}",
            study_dir.display()
        ),
        other => anyhow::anyhow!(other),
    })
}

/// The arms look `k` (0-based) trains: those of the pairs still open after look k-1 (every
/// variant at the first look).
pub(super) fn open_arms(record: Option<&SequentialRecord>, k: usize, variants: &[String]) -> BTreeSet<String> {
    match record {
        Some(r) if k > 0 && r.looks.len() >= k => {
            r.looks[k - 1].iter().filter(|p| p.decided.is_empty()).flat_map(|p| [p.x.clone(), p.y.clone()]).collect()
        }
        _ => variants.iter().cloned().collect(),
    }
}

/// Retake the looks from the study's finished runs and write them to `sequential.json`, after
/// checking that every run comes from one CPU kind (the study stops otherwise).
pub(super) fn retake_looks(
    study_dir: &Path,
    plan: &SequentialPlan,
    settings: &crate::config::ReportSettings,
    first_seed: u64,
) -> Result<SequentialRecord> {
    let (runs, _) = collect(study_dir).with_context(|| study_dir.display().to_string())?;
    crate::experiment::report::provenance::check_one_cpu_kind(&runs).map_err(anyhow::Error::msg)?;
    let taken = sequential::take_looks(&runs, plan, settings, first_seed);
    let path = study_dir.join(sequential::FILE);
    write_atomically(&path, serde_json::to_string_pretty(&taken)?.as_bytes())
        .with_context(|| path.display().to_string())?;
    Ok(taken)
}

/// Print look `k` (0-based) of `taken`: each pair's p, level and verdict.
pub(super) fn print_look(taken: &SequentialRecord, k: usize) {
    let open = if k + 1 == taken.stages.len() { "not told apart (the last look)" } else { "open" };
    for p in &taken.looks[k] {
        let what = if p.decided.is_empty() { open.to_string() } else { format!("decided: {}", p.decided) };
        eprintln!(
            "  {} {} vs {}: Welch p {:.4} at level {:.4} (n = {} vs {}): {what}",
            p.condition, p.x, p.y, p.p, p.level, p.n.0, p.n.1
        );
    }
}

/// Print the plan as fixed: its words and each look's level (or that it cannot decide).
pub(super) fn announce_plan(study_dir: &Path, plan: &SequentialPlan, settings: &crate::config::ReportSettings) {
    let planned = SequentialRecord::planned(plan, settings);
    eprintln!("until decided: {} (recorded in {})", planned.plan_text(), study_dir.join(sequential::FILE).display());
    eprintln!("until decided: looks (seeds per arm): {}", plan.looks_text());
    if !(0..plan.stages.len()).any(|k| plan.can_decide(k)) {
        eprintln!(
            "warning: no look of this plan can decide a difference (its seeds cannot reach any look's level); \
             plan more seeds (--max-seeds / --stages)"
        );
    }
}

/// The closing line: how many pairs were decided, how many are open, after how many looks.
pub(super) fn outcome_text(r: &SequentialRecord) -> String {
    let open = if r.all_looks_taken() { "not told apart after the last of" } else { "open after" };
    format!("{} pair(s) decided, {} {open} {} look(s)", r.decisions().len(), r.open().len(), r.looks.len())
}

/// Run `mmrl run --until-decided`.
pub(super) fn run_until_decided(
    file: &Path,
    selection: &RunSelection,
    placement: &Placement,
    asked: &UntilDecided,
) -> Result<()> {
    // Every override checked against the file before the first look (each look's derived file is
    // checked again by `run_study`).
    let request = StudyRequest::check(file, placement)?;
    let study = &request.study;
    let variants = decidable_variants(study)?;
    let plan = plan_of(asked, study)?;
    let study_dir = request.study_dir();
    let first_seed = study.settings.first_seed;
    // One sequential runner per study directory: a second would judge looks while the first
    // still trains them, and overwrite its record and report.
    let _lock = lock_study(&study_dir, "`mmrl run --until-decided`")?;
    let plan = fix_plan(&study_dir, &plan, &study.report, first_seed, asked.new_plan)?;
    announce_plan(&study_dir, &plan, &study.report);
    let mut record: Option<SequentialRecord> = None;
    let last_look = plan.stages.len();
    for (k, &n) in plan.stages.iter().enumerate() {
        let arms = open_arms(record.as_ref(), k, &variants);
        if arms.is_empty() {
            break;
        }
        let only: Vec<String> = arms.iter().map(|v| format!("variant={v}")).collect();
        let only = only.join(",");
        let derived = with_seeds(file, n, &study_dir)?;
        eprintln!("until decided: look {} of {last_look}: {n} seeds per arm ({})", k + 1, arms.len());
        run_study(&derived, &RunSelection { only: Some(&only), index: None, ..*selection }, placement, false)?;
        let taken = retake_looks(&study_dir, &plan, &study.report, first_seed)?;
        if taken.looks.len() <= k {
            bail!(
                "until decided: look {} needs {n} finished seeds in every arm of the open pairs, and some are \
                 missing although their runs ended (see above); the same command goes on from here",
                k + 1
            );
        }
        print_look(&taken, k);
        let done = taken.looks[k].iter().all(|p| !p.decided.is_empty());
        record = Some(taken);
        if done {
            break;
        }
    }
    let options = ReportOptions { settings: study.report.clone(), ..Default::default() };
    super::run::write_report_or_fail(&study_dir, &options)?;
    if let Some(r) = record {
        eprintln!("until decided: {}", outcome_text(&r));
    }
    Ok(())
}
