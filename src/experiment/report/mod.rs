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
//!
//! Files: [`runs`] (every finished run read back with its config digest; left-out runs; the
//! refusals of duplicates, mixed configs and budgets), [`run_check`] (a run's summary.json and
//! eval.csv checked against each other and its directory before it counts), [`cells`] (mean +- std, bootstrap CI,
//! IQM of the final and area-under-curve measures), [`comparisons`] (each pair: difference CI,
//! Welch p, P(X > Y), verdict, seeds and core-hours still needed), [`evaluation_noise`] (each
//! cell's variance split into the evaluation's share and the seeds'), [`levelled`] (whether each run's
//! last two evaluations agree within their error), [`provenance`] (commits, ISAs,
//! CPUs; the mixed-ISA refusal), [`sequential`] (the looks of `--until-decided` retaken from the
//! run directories), [`per_run_tables`] (D at each evaluation, final modality weights).

pub mod cells;
pub mod comparisons;
pub mod evaluation_noise;
pub mod levelled;
pub mod per_run_tables;
pub mod provenance;
pub mod run_check;
pub mod runs;
pub mod sequential;

use super::plot::{Series, band, plot};
use crate::config::ReportSettings;
use crate::engine::checkpoint::write_atomically;
use crate::stats::Bootstrap;
use cells::{FINAL_D, MEASURES};
use per_run_tables::{per_seed_section, weights_section};
pub use runs::{LeftOut, RunRecord, check_budgets, check_configs, check_duplicates, collect};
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
    run_check::check_layout(&runs).map_err(|e| format!("{}: {e}", study_dir.display()))?;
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
    for (k, (m, role)) in order.into_iter().zip(["the claims' measure", "for reference"]).enumerate() {
        if !has(m) {
            continue;
        }
        // The margin is declared in the claims' measure's units: it judges that section only.
        let claims = k == 0;
        let margin = claims.then_some(&options.settings);
        let pairs =
            comparisons::compare_all(&table[m], runs, options.settings.focus.as_deref(), &options.bootstrap, margin);
        if pairs.is_empty() {
            continue;
        }
        let name = MEASURES[m].0;
        let margin_text = if claims { options.settings.margin_text() } else { None };
        let (section, rows) = comparisons::render(
            &format!("Comparisons on {name} ({role})"),
            name,
            &pairs,
            options.bootstrap.confidence,
            margin_text.as_deref(),
        );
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
        let replaced = sequential::superseded(study_dir);
        if !replaced.is_empty() {
            let _ = writeln!(
                md,
                "\nThis plan replaced {} earlier plan(s) of this study directory (`--new-plan`), kept as:",
                replaced.len()
            );
            for (name, record) in &replaced {
                let what = record.as_ref().map_or("unreadable".to_string(), |r| {
                    format!("{}; {} look(s) taken", r.plan_text(), r.looks.len())
                });
                let _ = writeln!(md, "- `{name}`: {what}");
            }
        }
    }
    let final_measure = if runs.iter().any(|r| !r.values[FINAL_D].is_nan()) { "D (m)" } else { "ER" };
    md.push_str(&evaluation_noise::section(runs, final_measure));
    md.push_str(&levelled::section(runs));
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
