//! The runs a report is made of: every finished run of a study directory read back as a
//! [`RunRecord`] (values, curves, provenance, config digest), the runs left out and why, and the
//! checks that refuse a set of runs that cannot be averaged (duplicates, mixed configs, mixed
//! step budgets).

use crate::experiment::metrics::mean_std;
use crate::experiment::train::RunSummary;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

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
    /// The run's values, in [`super::cells::MEASURES`]' order: the final evaluation's mean episode return, mean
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
    /// The CPU: its model name, with family and model where the run recorded them
    /// (`AMD EPYC (family 25 model 1)`).
    pub cpu: Option<String>,
    /// What the run trained apart from its seed ([`crate::experiment::reuse::config_digest`] of its
    /// `config.toml`); `None` where that file is missing or not a run config.
    pub config: Option<String>,
    /// (step, mean eval return) of every evaluation.
    pub curve: Vec<(f64, f64)>,
    /// (step, mean eval distance) of every evaluation (empty where the env reports none).
    pub distance_curve: Vec<(f64, f64)>,
    /// Every evaluation's mean return with its standard error (what `levelled` reads).
    pub return_points: Vec<super::levelled::EvalPoint>,
    /// The final evaluation's per-episode values of the final measure: each episode's distance
    /// where the env reports one, else its return (what `evaluation_noise` decomposes).
    pub final_episodes: Vec<f64>,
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
                        let reason = match crate::experiment::train::read_progress(&run) {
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
                if let Err(reason) = super::run_check::check_run(&run, &s) {
                    left_out.push(LeftOut { dir: run.clone(), reason });
                    continue;
                }
                let steps = s.steps;
                let e = &s.final_eval;
                let eval_csv = std::fs::read_to_string(run.join("eval.csv")).unwrap_or_default();
                let curve = read_curve(&eval_csv, 1);
                let distance_curve = read_curve(&eval_csv, 3);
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
                let variant = if run.join(crate::experiment::reuse::REUSED_FROM).is_file() {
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
                    cpu: p.map(|p| p.cpu_label()),
                    config: std::fs::read_to_string(run.join("config.toml"))
                        .ok()
                        .and_then(|t| crate::experiment::reuse::config_digest(&t)),
                    curve,
                    distance_curve,
                    return_points: read_return_points(&eval_csv),
                    final_episodes: if e.distances.is_empty() { e.returns.clone() } else { e.distances.clone() },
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

/// (step, column `column`) of every row of eval.csv (its text) that has a number there.
fn read_curve(text: &str, column: usize) -> Vec<(f64, f64)> {
    text.lines()
        .skip(1)
        .filter_map(|l| {
            let cells: Vec<&str> = l.split(',').collect();
            Some((cells.first()?.parse().ok()?, cells.get(column)?.parse().ok()?))
        })
        .collect()
}

/// Every row of eval.csv (its text) with its step, mean return, std and episode count.
fn read_return_points(text: &str) -> Vec<super::levelled::EvalPoint> {
    text.lines()
        .skip(1)
        .filter_map(|l| {
            let cells: Vec<f64> = l.split(',').map(|c| c.parse().unwrap_or(f64::NAN)).collect();
            let &[step, mean, std, _, _, episodes] = cells.as_slice() else { return None };
            Some(super::levelled::EvalPoint::new(step, mean, std, episodes))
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
