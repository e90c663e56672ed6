//! `mmrl run FILE --until-decided`: add seeds in stages until every compared pair is told apart
//! or the last stage is reached. At each stage the study runs with that many seeds per arm (only
//! the arms of pairs still open; finished runs are skipped, so the command resumes), then the
//! looks are retaken from the run directories (`experiment::report::sequential`), the record is
//! written to `sequential.json`, and the report says at which look each pair was decided.

use super::args::Placement;
use super::request::StudyRequest;
use super::run::{RunSelection, run_study};
use crate::engine::checkpoint::write_atomically;
use crate::experiment::report::sequential::{self, SequentialRecord};
use crate::experiment::report::{ReportOptions, collect, write_report_with};
use crate::stats::{SequentialPlan, Spending};
use anyhow::{Context, Result, bail};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// Parse `--stages 3,5,7,10`.
fn parse_stages(text: &str) -> Result<Vec<usize>> {
    text.split(',')
        .map(|s| s.trim().parse::<usize>().with_context(|| format!("--stages `{text}`: `{s}` is not a seed count")))
        .collect()
}

/// `file`'s study with `seeds` seeds, written beside the runs (the parallel runner snapshots it).
fn with_seeds(file: &Path, seeds: usize, study_dir: &Path) -> Result<PathBuf> {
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

/// Run `mmrl run --until-decided`.
pub(super) fn run_until_decided(
    file: &Path,
    selection: &RunSelection,
    placement: &Placement,
    max_seeds: usize,
    stages: Option<&str>,
    spending: Spending,
) -> Result<()> {
    // Every override checked against the file before the first look (each look's derived file is
    // checked again by `run_study`).
    let request = StudyRequest::check(file, placement)?;
    let study = &request.study;
    let stages = match stages {
        Some(text) => parse_stages(text)?,
        None => SequentialPlan::default_stages(study.settings.seeds, max_seeds),
    };
    if stages.last().is_some_and(|&n| n > max_seeds) {
        bail!("--stages {stages:?} go beyond --max-seeds {max_seeds}");
    }
    let plan = SequentialPlan::new(stages, 0.05, spending).map_err(|e| anyhow::anyhow!("--stages: {e}"))?;
    let study_dir = request.study_dir();
    let first_seed = study.settings.first_seed;
    eprintln!(
        "until decided: looks at {:?} seeds per arm, {} spending of alpha {}",
        plan.stages,
        plan.spending.name(),
        plan.alpha
    );
    let mut record: Option<SequentialRecord> = None;
    for (k, &n) in plan.stages.iter().enumerate() {
        // The arms of the pairs still open (every arm before the first look).
        let arms: BTreeSet<String> = match &record {
            Some(r) if r.looks.len() == k => r.open().iter().flat_map(|p| [p.x.clone(), p.y.clone()]).collect(),
            _ => study.variants.iter().map(|v| v.name.clone()).collect(),
        };
        if arms.is_empty() {
            break;
        }
        let only: Vec<String> = arms.iter().map(|v| format!("variant={v}")).collect();
        let only = only.join(",");
        let derived = with_seeds(file, n, &study_dir)?;
        eprintln!("until decided: look {} of {}: {n} seeds per arm ({})", k + 1, plan.stages.len(), arms.len());
        run_study(&derived, &RunSelection { only: Some(&only), index: None, ..*selection }, placement, false)?;
        let (runs, _) = collect(&study_dir).with_context(|| study_dir.display().to_string())?;
        let taken = sequential::take_looks(&runs, &plan, &study.report, first_seed);
        let path = study_dir.join(sequential::FILE);
        write_atomically(&path, serde_json::to_string_pretty(&taken)?.as_bytes())
            .with_context(|| path.display().to_string())?;
        if taken.looks.len() <= k {
            eprintln!(
                "until decided: the runs of look {} are not all finished (see above); the same command goes on",
                k + 1
            );
            record = Some(taken);
            break;
        }
        let open = if taken.all_looks_taken() { "not told apart (the last look)" } else { "open" };
        for p in &taken.looks[k] {
            let what = if p.decided.is_empty() { open.to_string() } else { format!("decided: {}", p.decided) };
            eprintln!(
                "  {} {} vs {}: Welch p {:.4} at level {:.4} (n = {} vs {}): {what}",
                p.condition, p.x, p.y, p.p, p.level, p.n.0, p.n.1
            );
        }
        let done = taken.open().is_empty();
        record = Some(taken);
        if done {
            break;
        }
    }
    let options = ReportOptions { settings: study.report.clone(), ..Default::default() };
    match write_report_with(&study_dir, &options) {
        Ok(_) => eprintln!("report: {}", study_dir.join("report.md").display()),
        Err(e) => eprintln!("no report written: {e}"),
    }
    if let Some(r) = record {
        let open = if r.all_looks_taken() { "not told apart after the last of" } else { "open after" };
        eprintln!(
            "until decided: {} pair(s) decided, {} {open} {} look(s)",
            r.decisions().len(),
            r.open().len(),
            r.looks.len()
        );
    }
    Ok(())
}
