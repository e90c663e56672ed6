//! `mmrl report`: a study directory's runs -> `report.md` (tables of conditions x variants in the
//! paper's Table A1 format, with the field's statistics: mean +- sample std, bootstrap intervals,
//! IQM; the final evaluation and the area under the evaluation curve), the comparisons of each
//! pair of variants (difference with its interval, Welch's p, probability of improvement,
//! verdict, seeds and core-hours still needed), provenance (commits, instruction sets, CPUs),
//! `report.csv`, `comparisons.csv`, learning curves per condition (mean with a 95 % bootstrap
//! band) and, for methods that log modality weights, the weights over training (one line per
//! seed) as PNG and SVG, with a table of each run's final weights; and every run's evaluation
//! curve as numbers.
//!
//! Everything is rebuilt from the run directories' `summary.json`, `eval.csv` and `metrics.csv`;
//! the bootstrap is seeded, so the same runs give the same report.

pub mod cells;
pub mod comparisons;
pub mod per_run_tables;
pub mod provenance;
pub mod sequential;

use super::metrics::mean_std;
use super::plot::{Series, band, plot};
use super::train::RunSummary;
use crate::config::ReportSettings;
use crate::engine::checkpoint::write_atomically;
use crate::stats::Bootstrap;
use cells::{FINAL_D, MEASURES};
use per_run_tables::{per_seed_section, weights_section};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// How a report is made: the study's `[report]` settings, whether runs of different
/// instruction-set levels may share a cell, and the bootstrap.
#[derive(Clone, Debug, Default)]
pub struct ReportOptions {
    /// The measure the comparisons decide on, and the focus variant.
    pub settings: ReportSettings,
    /// Average runs of different instruction-set levels in one cell (refused otherwise).
    pub allow_mixed: bool,
    /// The bootstrap of every interval.
    pub bootstrap: Bootstrap,
}

/// One finished run as the report sees it.
#[derive(Clone, Debug)]
pub struct RunRecord {
    /// Variant name.
    pub variant: String,
    /// Condition name.
    pub condition: String,
    /// Seed (as `summary.json` records it).
    pub seed: u64,
    /// The run directory.
    pub dir: PathBuf,
    /// The run's step budget.
    pub steps: usize,
    /// The run's values, in [`MEASURES`]' order: the final evaluation's mean episode return, mean
    /// distance, mean collision steps and share (%) of collision steps after the first 10 s (NaN
    /// without collisions); the mean over every evaluation of the return and of D (the areas
    /// under the curves; NaN where the env reports no distance).
    pub values: [f64; 6],
    /// Wall-clock seconds x threads.
    pub core_seconds: f64,
    /// The commit (`0123abcd`, `+dirty`), from the run's provenance.
    pub commit: Option<String>,
    /// The instruction-set key ([`crate::experiment::provenance::Isa::key`]).
    pub isa: Option<String>,
    /// The CPU model.
    pub cpu: Option<String>,
    /// What the run trained apart from its seed ([`super::reuse::config_digest`] of its
    /// `config.toml`); `None` where that file is missing or not a run config.
    pub config: Option<String>,
    /// (step, mean eval return) of every evaluation.
    pub curve: Vec<(f64, f64)>,
    /// (step, mean eval distance) of every evaluation (empty where the env reports none).
    pub distance_curve: Vec<(f64, f64)>,
    /// Modality name -> (step, batch-mean weight) over training.
    pub weights: BTreeMap<String, Vec<(f64, f64)>>,
    /// Modality name -> (step, batch std of the weight) over training (empty for runs trained
    /// before `fusion_spread/` was logged).
    pub weight_spread: BTreeMap<String, Vec<(f64, f64)>>,
}

/// The share (%) of `late` among `all` collision steps, NaN when there were none.
fn late_share(late: &[f64], all: &[f64]) -> f64 {
    let total: f64 = all.iter().sum();
    if late.is_empty() || total == 0.0 { f64::NAN } else { 100.0 * late.iter().sum::<f64>() / total }
}

/// A run directory the report left out, and why.
#[derive(Clone, Debug, PartialEq)]
pub struct LeftOut {
    /// The run directory.
    pub dir: PathBuf,
    /// Why (partial, unreadable summary).
    pub reason: String,
}

/// Read every finished run under `study_dir` (`<variant>/<condition>/seed-<n>/summary.json`);
/// also returns the run directories left out (partial runs, damaged summaries).
pub fn collect(study_dir: &Path) -> std::io::Result<(Vec<RunRecord>, Vec<LeftOut>)> {
    let mut out = Vec::new();
    let mut left_out = Vec::new();
    for variant in sorted_dirs(study_dir)? {
        for condition in sorted_dirs(&variant)? {
            for run in sorted_dirs(&condition)? {
                let path = run.join("summary.json");
                let text = match std::fs::read_to_string(&path) {
                    Ok(t) => t,
                    Err(_) => {
                        let reason = match super::train::read_progress(&run) {
                            Some((step, steps)) => format!("partial: step {step} of {steps}, no summary.json"),
                            None => "partial: no summary.json".to_string(),
                        };
                        left_out.push(LeftOut { dir: run.clone(), reason });
                        continue;
                    }
                };
                let s = match serde_json::from_str::<RunSummary>(&text) {
                    Ok(s) => s,
                    Err(e) => {
                        left_out.push(LeftOut { dir: run.clone(), reason: format!("summary.json is damaged: {e}") });
                        continue;
                    }
                };
                let steps = s.steps;
                let e = &s.final_eval;
                let curve = read_curve(&run.join("eval.csv"), 1);
                let distance_curve = read_curve(&run.join("eval.csv"), 3);
                let area = |c: &[(f64, f64)]| crate::stats::mean(&c.iter().map(|(_, y)| *y).collect::<Vec<_>>());
                let values = [
                    e.mean_return,
                    mean_std(&e.distances).0,
                    mean_std(&e.collisions).0,
                    late_share(&e.late_collisions, &e.collisions),
                    area(&curve),
                    area(&distance_curve),
                ];
                // An adopted run (`--reuse`) keeps the source's summary byte for byte; its variant
                // here is the directory's.
                let variant = if run.join(super::reuse::REUSED_FROM).is_file() {
                    variant.file_name().map_or(s.variant.clone(), |n| n.to_string_lossy().to_string())
                } else {
                    s.variant.clone()
                };
                let p = s.provenance.as_ref();
                out.push(RunRecord {
                    variant,
                    condition: s.condition.clone(),
                    seed: s.seed,
                    dir: run.clone(),
                    steps,
                    values,
                    core_seconds: s.seconds * s.threads.unwrap_or(1) as f64,
                    commit: p.map(|p| p.commit_label()),
                    isa: p.map(|p| p.isa.key()),
                    cpu: p.map(|p| p.cpu_model.clone()),
                    config: std::fs::read_to_string(run.join("config.toml"))
                        .ok()
                        .and_then(|t| super::reuse::config_digest(&t)),
                    curve,
                    distance_curve,
                    weights: read_named(&run.join("metrics.csv"), "fusion/weight_"),
                    weight_spread: read_named(&run.join("metrics.csv"), "fusion_spread/weight_"),
                });
            }
        }
    }
    Ok((out, left_out))
}

/// Refuse two run directories that hold the same run (variant, condition and the seed recorded
/// in `summary.json`), e.g. a copied `seed-1` holding seed 0's run: counting it twice would make
/// n = 2 of one run. The message names both directories, and whether their configs agree (a copy)
/// or not (two different runs claiming one seed).
pub fn check_duplicates(runs: &[RunRecord]) -> Result<(), String> {
    let mut seen: BTreeMap<(&str, &str, u64), &RunRecord> = BTreeMap::new();
    for r in runs {
        if let Some(first) = seen.insert((&r.variant, &r.condition, r.seed), r) {
            let what = match (&first.config, &r.config) {
                (Some(a), Some(b)) if a == b => "the same config: a copy",
                (Some(_), Some(_)) => "different configs: two runs claim one seed",
                _ => "a config.toml missing",
            };
            return Err(format!(
                "{} and {} both hold {} / {} seed {} (by their summary.json; {what}): a run is counted \
                 once; remove the copy",
                first.dir.display(),
                r.dir.display(),
                r.variant,
                r.condition,
                r.seed
            ));
        }
    }
    Ok(())
}

/// Refuse a cell whose seeds were trained from different configs (a study file edited between
/// its runs): they are not samples of one arm. The message names the seeds of each config.
pub fn check_configs(runs: &[RunRecord]) -> Result<(), String> {
    let mut cells: BTreeMap<(&str, &str), BTreeMap<&str, Vec<u64>>> = BTreeMap::new();
    for r in runs {
        if let Some(digest) = &r.config {
            cells.entry((&r.variant, &r.condition)).or_default().entry(digest).or_default().push(r.seed);
        }
    }
    for ((variant, condition), by_config) in cells {
        if by_config.len() > 1 {
            let found: Vec<String> =
                by_config.iter().map(|(digest, seeds)| format!("config {digest}: seeds {seeds:?}")).collect();
            return Err(format!(
                "{variant} / {condition}: its seeds were trained from different configs ({}); compare \
                 their config.toml files, and report them from separate output directories",
                found.join("; ")
            ));
        }
    }
    Ok(())
}

/// Refuse to average seeds trained for different step budgets: the message names the cell and
/// the budgets found.
pub fn check_budgets(runs: &[RunRecord]) -> Result<(), String> {
    let mut budgets: BTreeMap<(&str, &str), BTreeMap<usize, Vec<u64>>> = BTreeMap::new();
    for r in runs {
        budgets.entry((&r.variant, &r.condition)).or_default().entry(r.steps).or_default().push(r.seed);
    }
    for ((variant, condition), by_steps) in budgets {
        if by_steps.len() > 1 {
            let found: Vec<String> =
                by_steps.iter().map(|(steps, seeds)| format!("{steps} steps (seeds {seeds:?})")).collect();
            return Err(format!(
                "{variant} / {condition}: runs with different step budgets cannot be averaged: {}; \
                 report them from separate output directories",
                found.join(", ")
            ));
        }
    }
    Ok(())
}

fn sorted_dirs(dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir() && !p.file_name().is_some_and(|n| n.to_string_lossy().starts_with('.')))
        .filter(|p| p.file_name().is_some_and(|n| n != "plots"))
        .collect();
    v.sort();
    Ok(v)
}

/// (step, column `column`) of every row of eval.csv that has a number there.
fn read_curve(path: &Path, column: usize) -> Vec<(f64, f64)> {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    text.lines()
        .skip(1)
        .filter_map(|l| {
            let cells: Vec<&str> = l.split(',').collect();
            Some((cells.first()?.parse().ok()?, cells.get(column)?.parse().ok()?))
        })
        .collect()
}

/// Name -> (step, value) of every metrics.csv row whose metric is `<prefix><name>`.
fn read_named(path: &Path, prefix: &str) -> BTreeMap<String, Vec<(f64, f64)>> {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let mut out: BTreeMap<String, Vec<(f64, f64)>> = BTreeMap::new();
    for l in text.lines().skip(1) {
        let mut p = l.splitn(3, ',');
        let (Some(step), Some(name), Some(v)) = (p.next(), p.next(), p.next()) else { continue };
        if let (Some(m), Ok(step), Ok(v)) = (name.strip_prefix(prefix), step.parse(), v.parse()) {
            out.entry(m.to_string()).or_default().push((step, v));
        }
    }
    out
}

/// Curves of several seeds, by modality name.
type CurvesByName<'a> = BTreeMap<&'a str, Vec<&'a Vec<(f64, f64)>>>;

/// [`write_report_with`] with the default options.
pub fn write_report(study_dir: &Path) -> Result<Vec<PathBuf>, String> {
    write_report_with(study_dir, &ReportOptions::default())
}

/// Write `report.md`, `report.csv`, `comparisons.csv` and the plots for `study_dir`; returns the
/// files written. Everything is built in a staging directory first, so a failure leaves the
/// previous report as it was; runs left out (partial, damaged) are listed in the report and in
/// the error when none is usable; seeds of one cell with different step budgets are refused, and
/// so are runs of different instruction-set levels in one cell unless `options.allow_mixed`.
pub fn write_report_with(study_dir: &Path, options: &ReportOptions) -> Result<Vec<PathBuf>, String> {
    let (runs, left_out) = collect(study_dir).map_err(|e| format!("{}: {e}", study_dir.display()))?;
    let listed = |left: &[LeftOut]| -> String {
        left.iter().map(|l| format!("\n  {}: {}", l.dir.display(), l.reason)).collect()
    };
    if runs.is_empty() {
        return Err(format!(
            "{}: no finished runs (no <variant>/<condition>/seed-<n>/summary.json){}",
            study_dir.display(),
            if left_out.is_empty() { String::new() } else { format!("; left out:{}", listed(&left_out)) }
        ));
    }
    check_budgets(&runs).map_err(|e| format!("{}: {e}", study_dir.display()))?;
    check_duplicates(&runs).map_err(|e| format!("{}: {e}", study_dir.display()))?;
    check_configs(&runs).map_err(|e| format!("{}: {e}", study_dir.display()))?;
    if let Some(focus) = &options.settings.focus
        && !runs.iter().any(|r| &r.variant == focus)
    {
        let mut names: Vec<&str> = runs.iter().map(|r| r.variant.as_str()).collect();
        names.dedup();
        names.sort();
        names.dedup();
        return Err(format!(
            "{}: focus `{focus}` is not a variant here; variants are {}",
            study_dir.display(),
            names.join(", ")
        ));
    }
    if !options.allow_mixed {
        provenance::check_mixed_isa(&runs).map_err(|e| format!("{}: {e}", study_dir.display()))?;
    }
    let staging = study_dir.join(format!(".report-new-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&staging);
    let result = build_report(study_dir, &staging, &runs, &left_out, options);
    let outcome = result.and_then(|names| {
        let fail = |p: &Path, e: std::io::Error| format!("{}: {e}", p.display());
        let plots = study_dir.join("plots");
        if plots.exists() {
            std::fs::remove_dir_all(&plots).map_err(|e| fail(&plots, e))?;
        }
        std::fs::rename(staging.join("plots"), &plots).map_err(|e| fail(&plots, e))?;
        for name in ["report.csv", "comparisons.csv", "report.md"] {
            let to = study_dir.join(name);
            std::fs::rename(staging.join(name), &to).map_err(|e| fail(&to, e))?;
        }
        Ok(names.into_iter().map(|n| study_dir.join(n)).collect())
    });
    let _ = std::fs::remove_dir_all(&staging);
    if !left_out.is_empty() {
        eprintln!("report: left out {} run(s):{}", left_out.len(), listed(&left_out));
    }
    outcome
}

/// The comparison sections: first on the measure the claims use (`[report] metric`), then on the
/// other one for reference; D where the env reports distance, else the return.
fn comparisons_sections(table: &cells::Table, runs: &[RunRecord], options: &ReportOptions) -> (String, String) {
    let has = |m: usize| table[m].values().flat_map(|c| c.values()).any(|c| c.n() > 0);
    let order = cells::claim_order(options.settings.metric, has(FINAL_D));
    let mut md = String::new();
    let mut csv = String::from(comparisons::CSV_HEADER);
    for (m, role) in order.into_iter().zip(["the claims' measure", "for reference"]) {
        if !has(m) {
            continue;
        }
        let pairs = comparisons::compare_all(&table[m], runs, options.settings.focus.as_deref(), &options.bootstrap);
        if pairs.is_empty() {
            continue;
        }
        let name = MEASURES[m].0;
        let (section, rows) =
            comparisons::render(&format!("Comparisons on {name} ({role})"), name, &pairs, options.bootstrap.confidence);
        md.push_str(&section);
        csv.push_str(&rows);
    }
    (md, csv)
}

/// Write the whole report into `staging`; returns the written files relative to it.
fn build_report(
    study_dir: &Path,
    staging: &Path,
    runs: &[RunRecord],
    left_out: &[LeftOut],
    options: &ReportOptions,
) -> Result<Vec<PathBuf>, String> {
    let study = study_dir.file_name().map_or("study".into(), |n| n.to_string_lossy().to_string());
    let table = cells::aggregate(runs, &options.bootstrap);
    let (mut md, csv) = cells::render(&study, &table);
    let (comparisons_md, comparisons_csv) = comparisons_sections(&table, runs, options);
    md.push_str(&comparisons_md);
    if let Ok(text) = std::fs::read_to_string(study_dir.join(sequential::FILE)) {
        match serde_json::from_str::<sequential::SequentialRecord>(&text) {
            Ok(record) => md.push_str(&sequential::section(&record)),
            Err(e) => return Err(format!("{}: {e}", study_dir.join(sequential::FILE).display())),
        }
    }
    md.push_str(&provenance::section(runs));
    let plots = staging.join("plots");
    std::fs::create_dir_all(&plots).map_err(|e| format!("{}: {e}", plots.display()))?;
    let mut files = vec![staging.join("report.md"), staging.join("report.csv"), staging.join("comparisons.csv")];
    let conditions: Vec<String> = table[0].keys().cloned().collect();
    md.push_str("\n## Learning curves\n");
    for c in &conditions {
        for (stem, y_label, pick) in [
            (format!("curves_{c}"), "evaluation return", 0usize),
            (format!("distance_{c}"), "evaluation D (m)", 1usize),
        ] {
            let mut by_variant: BTreeMap<&str, Vec<&Vec<(f64, f64)>>> = BTreeMap::new();
            for r in runs.iter().filter(|r| &r.condition == c) {
                let curve = if pick == 0 { &r.curve } else { &r.distance_curve };
                if !curve.is_empty() {
                    by_variant.entry(&r.variant).or_default().push(curve);
                }
            }
            if by_variant.is_empty() {
                continue;
            }
            let series: Vec<Series> =
                by_variant.into_iter().map(|(v, cs)| Series::Band(v.to_string(), band(&cs))).collect();
            files.extend(plot(&plots, &stem, &format!("{study}: {c}"), y_label, &series, None)?);
            let _ = writeln!(md, "\n![{c}: {y_label}](plots/{stem}.png)");
        }
        let mut weighted: BTreeMap<&str, CurvesByName<'_>> = BTreeMap::new();
        for r in runs.iter().filter(|r| &r.condition == c && !r.weights.is_empty()) {
            for (m, w) in &r.weights {
                weighted.entry(&r.variant).or_default().entry(m).or_default().push(w);
            }
        }
        for (v, mods) in weighted {
            let series: Vec<Series> = mods
                .into_iter()
                .map(|(m, ws)| Series::Seeds(m.to_string(), ws.into_iter().cloned().collect()))
                .collect();
            let stem = format!("weights_{v}_{c}");
            let title = format!("{v} modality weights: {c}");
            files.extend(plot(&plots, &stem, &title, "weight (batch mean)", &series, Some((0.0, 1.0)))?);
            let _ = writeln!(md, "\n![{v} weights, {c}](plots/{stem}.png)");
        }
    }
    md.push_str(&per_seed_section(runs, &conditions));
    md.push_str(&weights_section(runs));
    if !left_out.is_empty() {
        md.push_str("\n## Left out\n\n");
        for l in left_out {
            let rel = l.dir.strip_prefix(study_dir).unwrap_or(&l.dir);
            let _ = writeln!(md, "- `{}`: {}", rel.display(), l.reason);
        }
    }
    for (name, text) in [("report.md", &md), ("report.csv", &csv), ("comparisons.csv", &comparisons_csv)] {
        let p = staging.join(name);
        write_atomically(&p, text.as_bytes()).map_err(|e| format!("{}: {e}", p.display()))?;
    }
    Ok(files.into_iter().map(|f| f.strip_prefix(staging).map(Path::to_path_buf).unwrap_or(f)).collect())
}
