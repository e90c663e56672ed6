//! `mmrl report`: a study directory's runs -> `report.md` (tables of conditions x variants,
//! mean +- std over seeds, best per condition in bold, in the paper's Table A1 format),
//! `report.csv`, learning curves per condition (mean with a std band over seeds) and, for
//! methods that log modality weights, the weights over training, as PNG and SVG.
//!
//! Everything is rebuilt from the run directories' `summary.json`, `eval.csv` and `metrics.csv`.

use super::metrics::mean_std;
use super::train::RunSummary;
use crate::engine::checkpoint::write_atomically;
use plotters::prelude::*;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// One finished run as the report sees it.
#[derive(Clone, Debug)]
pub struct RunRecord {
    /// Variant name.
    pub variant: String,
    /// Condition name.
    pub condition: String,
    /// Seed.
    pub seed: u64,
    /// Final-evaluation values, in [`METRICS`]' order: mean episode return, mean distance, mean
    /// collision steps, and the share (%) of collision steps after the first 10 s (NaN without
    /// collisions).
    pub final_metrics: [f64; 4],
    /// (step, mean eval return) of every evaluation.
    pub curve: Vec<(f64, f64)>,
    /// Modality name -> (step, mean weight) over training.
    pub weights: BTreeMap<String, Vec<(f64, f64)>>,
}

/// The report's metrics: name, and whether higher is better (`None`: a diagnostic, no best).
pub const METRICS: [(&str, Option<bool>); 4] =
    [("ER", Some(true)), ("D (m)", Some(true)), ("collisions", Some(false)), ("collision steps after 10 s (%)", None)];

/// The share (%) of `late` among `all` collision steps, NaN when there were none.
fn late_share(late: &[f64], all: &[f64]) -> f64 {
    let total: f64 = all.iter().sum();
    if late.is_empty() || total == 0.0 { f64::NAN } else { 100.0 * late.iter().sum::<f64>() / total }
}

/// Read every finished run under `study_dir` (`<variant>/<condition>/seed-<n>/summary.json`).
pub fn collect(study_dir: &Path) -> std::io::Result<Vec<RunRecord>> {
    let mut out = Vec::new();
    for variant in sorted_dirs(study_dir)? {
        for condition in sorted_dirs(&variant)? {
            for run in sorted_dirs(&condition)? {
                let Ok(text) = std::fs::read_to_string(run.join("summary.json")) else { continue };
                let Ok(s) = serde_json::from_str::<RunSummary>(&text) else { continue };
                let e = &s.final_eval;
                let final_metrics = [
                    e.mean_return,
                    mean_std(&e.distances).0,
                    mean_std(&e.collisions).0,
                    late_share(&e.late_collisions, &e.collisions),
                ];
                out.push(RunRecord {
                    variant: s.variant,
                    condition: s.condition,
                    seed: s.seed,
                    final_metrics,
                    curve: read_curve(&run.join("eval.csv")),
                    weights: read_weights(&run.join("metrics.csv")),
                });
            }
        }
    }
    Ok(out)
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

fn read_curve(path: &Path) -> Vec<(f64, f64)> {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    text.lines()
        .skip(1)
        .filter_map(|l| {
            let mut p = l.split(',');
            Some((p.next()?.parse().ok()?, p.next()?.parse().ok()?))
        })
        .collect()
}

fn read_weights(path: &Path) -> BTreeMap<String, Vec<(f64, f64)>> {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let mut out: BTreeMap<String, Vec<(f64, f64)>> = BTreeMap::new();
    for l in text.lines().skip(1) {
        let mut p = l.splitn(3, ',');
        let (Some(step), Some(name), Some(v)) = (p.next(), p.next(), p.next()) else { continue };
        if let (Some(m), Ok(step), Ok(v)) = (name.strip_prefix("fusion/weight_"), step.parse(), v.parse()) {
            out.entry(m.to_string()).or_default().push((step, v));
        }
    }
    out
}

/// Aggregated cell: mean, std (population, over seeds), number of seeds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cell {
    /// Mean over seeds.
    pub mean: f64,
    /// Standard deviation over seeds (ddof = 0).
    pub std: f64,
    /// Seeds.
    pub n: usize,
}

/// metric index -> condition -> variant -> cell.
pub type Table = Vec<BTreeMap<String, BTreeMap<String, Cell>>>;

/// Aggregate final metrics over seeds (a seed without a value, NaN, is left out of its cell).
pub fn aggregate(runs: &[RunRecord]) -> Table {
    (0..METRICS.len())
        .map(|m| {
            let mut groups: BTreeMap<String, BTreeMap<String, Vec<f64>>> = BTreeMap::new();
            for r in runs {
                groups
                    .entry(r.condition.clone())
                    .or_default()
                    .entry(r.variant.clone())
                    .or_default()
                    .extend(Some(r.final_metrics[m]).filter(|v| !v.is_nan()));
            }
            groups
                .into_iter()
                .map(|(c, vs)| {
                    let cells = vs
                        .into_iter()
                        .map(|(v, xs)| {
                            let (mean, std) = if xs.is_empty() { (f64::NAN, f64::NAN) } else { mean_std(&xs) };
                            (v, Cell { mean, std, n: xs.len() })
                        })
                        .collect();
                    (c, cells)
                })
                .collect()
        })
        .collect()
}

/// The Markdown report text and the CSV text for a table.
pub fn render(study: &str, table: &Table) -> (String, String) {
    let mut md = format!(
        "# Study `{study}`\n\nFinal evaluation, mean +- std over seeds (n = seeds); best per condition in bold.\n"
    );
    let mut csv = String::from("metric,condition,variant,mean,std,seeds\n");
    for ((name, higher), by_condition) in METRICS.iter().zip(table) {
        if by_condition.values().flat_map(|cells| cells.values()).all(|c| c.mean.is_nan()) {
            continue; // no run's env reports it (distance and collisions outside driving)
        }
        let variants: Vec<String> = {
            let mut v: Vec<String> = by_condition.values().flat_map(|m| m.keys().cloned()).collect();
            v.sort();
            v.dedup();
            v
        };
        let _ = writeln!(
            md,
            "\n## {name}\n\n| condition | {} |\n|---|{}",
            variants.join(" | "),
            "---|".repeat(variants.len())
        );
        for (condition, cells) in by_condition {
            let best = higher.map(|higher| {
                cells.values().map(|c| c.mean).fold(if higher { f64::NEG_INFINITY } else { f64::INFINITY }, |a, b| {
                    if higher { a.max(b) } else { a.min(b) }
                })
            });
            let row: Vec<String> = variants
                .iter()
                .map(|v| match cells.get(v) {
                    None => "-".into(),
                    Some(c) if c.n == 0 => "-".into(),
                    Some(c) => {
                        let text = format!("{:.1} +- {:.1} ({})", c.mean, c.std, c.n);
                        if Some(c.mean) == best && cells.len() > 1 { format!("**{text}**") } else { text }
                    }
                })
                .collect();
            let _ = writeln!(md, "| {condition} | {} |", row.join(" | "));
            for (v, c) in cells.iter().filter(|(_, c)| c.n > 0) {
                let _ = writeln!(csv, "{name},{condition},{v},{},{},{}", c.mean, c.std, c.n);
            }
        }
    }
    (md, csv)
}

/// Mean and std across seeds at each step present in every seed's curve.
fn band(curves: &[&Vec<(f64, f64)>]) -> Vec<(f64, f64, f64)> {
    let Some(first) = curves.first() else { return Vec::new() };
    first
        .iter()
        .filter_map(|&(step, _)| {
            let ys: Option<Vec<f64>> =
                curves.iter().map(|c| c.iter().find(|(s, _)| *s == step).map(|(_, y)| *y)).collect();
            let (m, s) = mean_std(&ys?);
            Some((step, m, s))
        })
        .collect()
}

type Series = Vec<(String, Vec<(f64, f64, f64)>)>;

/// Curves of several seeds, by modality name.
type CurvesByName<'a> = BTreeMap<&'a str, Vec<&'a Vec<(f64, f64)>>>;

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    y_label: &str,
    series: &Series,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let e = |x: &dyn std::fmt::Display| x.to_string();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let pts = series.iter().flat_map(|(_, s)| s.iter());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for &(x, m, s) in pts {
        (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(m - s), y1.max(m + s));
    }
    if !x0.is_finite() {
        return Ok(());
    }
    if x1 <= x0 {
        x1 = x0 + 1.0;
    }
    if y1 <= y0 {
        (y0, y1) = (y0 - 0.5, y1 + 0.5);
    }
    let pad = 0.05 * (y1 - y0);
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, (y0 - pad)..(y1 + pad))
        .map_err(|x| e(&x))?;
    chart.configure_mesh().x_desc("environment steps").y_desc(y_label).draw().map_err(|x| e(&x))?;
    for (i, (name, s)) in series.iter().enumerate() {
        let colour = Palette99::pick(i).to_rgba();
        let mut area: Vec<(f64, f64)> = s.iter().map(|&(x, m, sd)| (x, m + sd)).collect();
        area.extend(s.iter().rev().map(|&(x, m, sd)| (x, m - sd)));
        chart.draw_series(std::iter::once(Polygon::new(area, colour.mix(0.2)))).map_err(|x| e(&x))?;
        chart
            .draw_series(LineSeries::new(s.iter().map(|&(x, m, _)| (x, m)), colour.stroke_width(2)))
            .map_err(|x| e(&x))?
            .label(name.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], colour.stroke_width(2)));
    }
    chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw().map_err(|x| e(&x))?;
    root.present().map_err(|x| e(&x))
}

fn plot(dir: &Path, stem: &str, title: &str, y_label: &str, series: &Series) -> Result<Vec<PathBuf>, String> {
    let svg = dir.join(format!("{stem}.svg"));
    let png = dir.join(format!("{stem}.png"));
    draw(SVGBackend::new(&svg, (800, 500)).into_drawing_area(), title, y_label, series)?;
    draw(BitMapBackend::new(&png, (800, 500)).into_drawing_area(), title, y_label, series)?;
    Ok(vec![png, svg])
}

/// Write `report.md`, `report.csv` and the plots for `study_dir`; returns the files written.
pub fn write_report(study_dir: &Path) -> Result<Vec<PathBuf>, String> {
    let runs = collect(study_dir).map_err(|e| format!("{}: {e}", study_dir.display()))?;
    if runs.is_empty() {
        return Err(format!(
            "{}: no finished runs (no <variant>/<condition>/seed-<n>/summary.json)",
            study_dir.display()
        ));
    }
    let study = study_dir.file_name().map_or("study".into(), |n| n.to_string_lossy().to_string());
    let table = aggregate(&runs);
    let (mut md, csv) = render(&study, &table);
    let plots = study_dir.join("plots");
    std::fs::create_dir_all(&plots).map_err(|e| e.to_string())?;
    let mut files = vec![study_dir.join("report.md"), study_dir.join("report.csv")];
    let conditions: Vec<String> = table[0].keys().cloned().collect();
    md.push_str("\n## Learning curves\n");
    for c in &conditions {
        let mut by_variant: BTreeMap<&str, Vec<&Vec<(f64, f64)>>> = BTreeMap::new();
        for r in runs.iter().filter(|r| &r.condition == c) {
            by_variant.entry(&r.variant).or_default().push(&r.curve);
        }
        let series: Series = by_variant.into_iter().map(|(v, cs)| (v.to_string(), band(&cs))).collect();
        files.extend(plot(&plots, &format!("curves_{c}"), &format!("{study}: {c}"), "evaluation return", &series)?);
        let _ = writeln!(md, "\n![{c}](plots/curves_{c}.png)");
        let mut weighted: BTreeMap<&str, CurvesByName<'_>> = BTreeMap::new();
        for r in runs.iter().filter(|r| &r.condition == c && !r.weights.is_empty()) {
            for (m, w) in &r.weights {
                weighted.entry(&r.variant).or_default().entry(m).or_default().push(w);
            }
        }
        for (v, mods) in weighted {
            let series: Series = mods.into_iter().map(|(m, ws)| (m.to_string(), band(&ws))).collect();
            let stem = format!("weights_{v}_{c}");
            files.extend(plot(&plots, &stem, &format!("{v} modality weights: {c}"), "mean weight", &series)?);
            let _ = writeln!(md, "\n![{v} weights, {c}](plots/{stem}.png)");
        }
    }
    write_atomically(&study_dir.join("report.md"), md.as_bytes()).map_err(|e| e.to_string())?;
    write_atomically(&study_dir.join("report.csv"), csv.as_bytes()).map_err(|e| e.to_string())?;
    Ok(files)
}
