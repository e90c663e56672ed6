//! The report's tables of cells: one value per seed of a variant in a condition, summarised as
//! mean +- sample std (n - 1), the 95 % stratified-bootstrap interval of the mean and, from four
//! seeds on, the interquartile mean (rliable's IQM).

use super::runs::RunRecord;
use crate::config::ClaimMetric;
use crate::stats::bootstrap::pooled_mean;
use crate::stats::{Bootstrap, Interval, iqm, sample_std};
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// The report's measures: name, whether higher is better (`None`: a diagnostic, no best), and
/// whether it is a learning-curve measure (the area under the evaluation curve).
pub const MEASURES: [(&str, Option<bool>); 6] = [
    ("ER", Some(true)),
    ("D (m)", Some(true)),
    ("collisions", Some(false)),
    ("collision steps after 10 s (%)", None),
    ("ER AUC", Some(true)),
    ("D (m) AUC", Some(true)),
];

/// Index of final D and of D's area under the curve in [`MEASURES`] (the driving claims).
pub const FINAL_D: usize = 1;
/// See [`FINAL_D`].
pub const AUC_D: usize = 5;
/// Index of the final return and of the return's area under the curve.
pub const FINAL_ER: usize = 0;
/// See [`FINAL_ER`].
pub const AUC_ER: usize = 4;

/// The two measures comparisons are made on, the claims' first: final and area under the curve
/// of D where the env reports distance (`distance`), else of the return, in `metric`'s order.
pub fn claim_order(metric: ClaimMetric, distance: bool) -> [usize; 2] {
    let (last, area) = if distance { (FINAL_D, AUC_D) } else { (FINAL_ER, AUC_ER) };
    match metric {
        ClaimMetric::Final => [last, area],
        ClaimMetric::Auc => [area, last],
    }
}

/// A variant's seeds in one condition, summarised.
#[derive(Clone, Debug, PartialEq)]
pub struct Cell {
    /// The seeds' values (NaN ones left out), in seed order.
    pub values: Vec<f64>,
    /// Mean over seeds, with its 95 % bootstrap interval.
    pub mean: Interval,
    /// Sample standard deviation (n - 1); NaN for one seed.
    pub std: f64,
    /// Interquartile mean; NaN below four seeds.
    pub iqm: f64,
}

impl Cell {
    /// Summarise `values` (one per seed).
    pub fn of(values: Vec<f64>, bootstrap: &Bootstrap) -> Cell {
        let mean = bootstrap.ci(&[&values], pooled_mean);
        let iqm = if values.len() >= 4 { iqm(&values) } else { f64::NAN };
        Cell { std: sample_std(&values), mean, iqm, values }
    }

    /// Seeds.
    pub fn n(&self) -> usize {
        self.values.len()
    }

    /// `mean +- std (n) [lo, hi]`, and `IQM x` from four seeds on.
    pub fn text(&self) -> String {
        let std = if self.std.is_nan() { "-".to_string() } else { format!("{:.1}", self.std) };
        let mut t =
            format!("{:.1} +- {std} ({}) [{:.1}, {:.1}]", self.mean.point, self.n(), self.mean.lo, self.mean.hi);
        if !self.iqm.is_nan() {
            let _ = write!(t, " IQM {:.1}", self.iqm);
        }
        t
    }
}

/// measure index -> condition -> variant -> cell.
pub type Table = Vec<BTreeMap<String, BTreeMap<String, Cell>>>;

/// Every measure of every cell (a seed without a value, NaN, is left out of its cell).
pub fn aggregate(runs: &[RunRecord], bootstrap: &Bootstrap) -> Table {
    (0..MEASURES.len())
        .map(|m| {
            let mut groups: BTreeMap<String, BTreeMap<String, Vec<(u64, f64)>>> = BTreeMap::new();
            for r in runs {
                let cell = groups.entry(r.condition.clone()).or_default().entry(r.variant.clone()).or_default();
                cell.extend(Some((r.seed, r.values[m])).filter(|(_, v)| !v.is_nan()));
            }
            groups
                .into_iter()
                .map(|(c, vs)| {
                    let cells = vs
                        .into_iter()
                        .map(|(v, mut xs)| {
                            xs.sort_by_key(|(seed, _)| *seed);
                            (v, Cell::of(xs.into_iter().map(|(_, x)| x).collect(), bootstrap))
                        })
                        .collect();
                    (c, cells)
                })
                .collect()
        })
        .collect()
}

/// The Markdown tables and the CSV text of every measure some run has.
pub fn render(study: &str, table: &Table) -> (String, String) {
    let mut md = format!(
        "# Study `{study}`\n\nEach cell: mean +- sample std (n - 1) over seeds (n = seeds) [95 % stratified-bootstrap \
         interval of the mean], and the interquartile mean (IQM) from 4 seeds on; best mean per condition in \
         bold. ER, D, collisions: the final evaluation. AUC (area under the curve): the mean of every evaluation over the run \
         (the sample-efficiency measure).\n"
    );
    let mut csv = String::from("metric,condition,variant,mean,std,seeds,ci_low,ci_high,iqm\n");
    for ((name, higher), by_condition) in MEASURES.iter().zip(table) {
        if by_condition.values().flat_map(|cells| cells.values()).all(|c| c.n() == 0) {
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
                cells.values().filter(|c| c.n() > 0).map(|c| c.mean.point).fold(
                    if higher { f64::NEG_INFINITY } else { f64::INFINITY },
                    |a, b| {
                        if higher { a.max(b) } else { a.min(b) }
                    },
                )
            });
            let row: Vec<String> = variants
                .iter()
                .map(|v| match cells.get(v) {
                    None => "-".into(),
                    Some(c) if c.n() == 0 => "-".into(),
                    Some(c) => {
                        let text = c.text();
                        if Some(c.mean.point) == best && cells.len() > 1 { format!("**{text}**") } else { text }
                    }
                })
                .collect();
            let _ = writeln!(md, "| {condition} | {} |", row.join(" | "));
            for (v, c) in cells.iter().filter(|(_, c)| c.n() > 0) {
                let _ = writeln!(
                    csv,
                    "{name},{condition},{v},{},{},{},{},{},{}",
                    c.mean.point,
                    c.std,
                    c.n(),
                    c.mean.lo,
                    c.mean.hi,
                    c.iqm
                );
            }
        }
    }
    (md, csv)
}
