//! The report's comparisons: for each condition, each pair of variants (or the study's `focus`
//! against each other one) on one measure: the difference of means with its 95 % bootstrap
//! interval, Welch's p and its Holm-adjusted value across the section's pairs, the probability
//! of improvement P(X > Y) with its interval, the verdict (`stats::comparison`: Welch's test
//! decides, the equivalence test at the study's declared margin says "level"), and for a pair not
//! yet told apart the seeds per arm it asks for and what they would cost in core-hours (from the
//! runs' recorded wall time and threads).

use super::cells::Cell;
use super::runs::RunRecord;
use crate::config::ReportSettings;
use crate::stats::{Bootstrap, Comparison, Verdict, compare, holm, smallest_permutation_p};
use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;

/// One compared pair.
#[derive(Clone, Debug)]
pub struct Pair {
    /// The condition.
    pub condition: String,
    /// Arm X (the focus, or the first by name).
    pub x: String,
    /// Arm Y.
    pub y: String,
    /// The statistics and the verdict.
    pub comparison: Comparison,
    /// Core-hours of the runs the 80 %-power seed count adds to both arms; `None` when decided or
    /// without a seed count.
    pub extra_core_hours: Option<f64>,
    /// Whether the two arms' runs ran on more than one instruction-set level.
    pub mixed_isa: bool,
    /// Welch's p adjusted by Holm's step-down correction across the section's pairs.
    pub holm_p: f64,
}

impl Pair {
    /// The verdict when the section's pairs are decided as one family (Holm): ahead / behind only
    /// where the adjusted p is below alpha too; level and not told apart as per pair.
    pub fn holm_verdict(&self, alpha: f64) -> String {
        let c = &self.comparison;
        match c.verdict {
            Verdict::Ahead | Verdict::Behind if self.holm_p.is_nan() || self.holm_p >= alpha => "not told apart".into(),
            Verdict::Leaning { .. } => "not told apart".into(),
            v => v.words(c.n_x, c.n_y),
        }
    }
}

/// Mean core-hours per run of `variant` in `condition` (NaN without runs).
fn core_hours_per_run(runs: &[RunRecord], variant: &str, condition: &str) -> f64 {
    let hours: Vec<f64> = runs
        .iter()
        .filter(|r| r.variant == variant && r.condition == condition)
        .map(|r| r.core_seconds / 3600.0)
        .collect();
    hours.iter().sum::<f64>() / hours.len() as f64
}

fn isas<'a>(runs: &'a [RunRecord], variants: [&str; 2], condition: &str) -> BTreeSet<&'a str> {
    runs.iter()
        .filter(|r| variants.contains(&r.variant.as_str()) && r.condition == condition)
        .filter_map(|r| r.isa.as_deref())
        .collect()
}

/// The pairs compared among `variants`: the focus against each other one (none when the focus is
/// not among them), or every pair in the given order.
pub fn pairs(variants: &[String], focus: Option<&str>) -> Vec<(String, String)> {
    match focus {
        Some(f) if variants.iter().any(|v| v == f) => {
            variants.iter().filter(|v| v.as_str() != f).map(|v| (f.to_string(), v.clone())).collect()
        }
        Some(_) => Vec::new(),
        None => variants
            .iter()
            .enumerate()
            .flat_map(|(i, x)| variants[i + 1..].iter().map(move |y| (x.clone(), y.clone())))
            .collect(),
    }
}

/// Every pair of one measure's cells (`by_condition`: condition -> variant -> cell), the focus
/// first where given; `margin`: the study's `[report]` when this is the claims' measure (its
/// margin is in that measure's units), else `None`.
pub fn compare_all(
    by_condition: &BTreeMap<String, BTreeMap<String, Cell>>,
    runs: &[RunRecord],
    focus: Option<&str>,
    bootstrap: &Bootstrap,
    margin: Option<&ReportSettings>,
) -> Vec<Pair> {
    let mut out = Vec::new();
    for (condition, cells) in by_condition {
        let names: Vec<String> = cells.iter().filter(|(_, c)| c.n() > 0).map(|(v, _)| v.clone()).collect();
        let m = margin.and_then(|s| {
            s.margin_given(|of| cells.get(of).filter(|c| c.n() > 0).map(|c| crate::stats::mean(&c.values)))
        });
        for (x, y) in pairs(&names, focus) {
            let (x, y) = (&x, &y);
            let comparison = compare(&cells[x].values, &cells[y].values, bootstrap, m);
            let decided = comparison.verdict.is_decided();
            let extra_core_hours = comparison.seeds_needed.powered.filter(|_| !decided).map(|n| {
                let more =
                    |arm: &str, have: usize| n.saturating_sub(have) as f64 * core_hours_per_run(runs, arm, condition);
                more(x, comparison.n_x) + more(y, comparison.n_y)
            });
            out.push(Pair {
                condition: condition.clone(),
                x: x.clone(),
                y: y.clone(),
                mixed_isa: isas(runs, [x, y], condition).len() > 1,
                comparison,
                extra_core_hours,
                holm_p: f64::NAN,
            });
        }
    }
    let adjusted = holm(&out.iter().map(|p| p.comparison.welch.p).collect::<Vec<_>>());
    for (p, h) in out.iter_mut().zip(adjusted) {
        p.holm_p = h;
    }
    out
}

fn seeds_text(p: &Pair) -> String {
    let c = &p.comparison;
    if c.verdict.is_decided() {
        return "decided".into();
    }
    let n = |v: Option<usize>| v.map_or("> 10000".to_string(), |n| n.to_string());
    let level = match (c.margin, c.equivalence_seeds) {
        (Some(_), Some(k)) => format!("; level: {k}"),
        (Some(_), None) => "; level: none (the difference is at or beyond the margin)".into(),
        (None, _) => String::new(),
    };
    if c.difference.point == 0.0 {
        return format!("no observed difference{level}");
    }
    let cost = p.extra_core_hours.filter(|h| h.is_finite()).map_or(String::new(), |h| format!(", +{h:.1} core-h"));
    format!("{} / {}{cost}{level}", n(c.seeds_needed.told_apart), n(c.seeds_needed.powered))
}

/// The Markdown section (title `title`) and CSV rows (`measure` in the first column) of `pairs`;
/// `margin`: the margin's words where this section judges equivalence.
pub fn render(title: &str, measure: &str, pairs: &[Pair], confidence: f64, margin: Option<&str>) -> (String, String) {
    let pct = confidence * 100.0;
    let alpha = 1.0 - confidence;
    let margin_words = match margin {
        Some(m) => format!(
            "Equivalence margin {m}, declared in the study file: **level within +-m** where both one-sided Welch \
             tests at {alpha:.2} put the difference inside it (its {:.0} % interval inside +-m).",
            (1.0 - 2.0 * alpha) * 100.0
        ),
        None => "No equivalence margin is declared (`[report] margin`), so no pair is called level: a pair not \
                 told apart is only that."
            .to_string(),
    };
    let mut md = format!(
        "\n## {title}\n\nX - Y: the difference of means with its {pct:.0} % bootstrap interval (X and Y resampled \
         independently; reported, not used to decide); Welch: the two-sided p of Welch's t-test; Holm: that p adjusted \
         across the {} pair(s) of this table (Holm's step-down correction); P(X > Y): the probability of improvement \
         with its interval. Verdict: **ahead / behind** where Welch's p < {alpha:.2} and the seed counts could reach an \
         exact p < {alpha:.2} at all; leaning where Welch's p is below it but they cannot; else **not told apart**. \
         {margin_words} The verdict with Holm decides the table's pairs as one family. Seeds per arm: where the \
         observed difference and spreads would give p < {alpha:.2} (a coin flip) / where a study has 80 % power, and \
         the core-hours the latter adds; with a margin, the seeds at which equivalence would be shown with 80 % \
         power.\n\n\
         | condition | X vs Y | X - Y [{pct:.0} % CI] | Welch p | Holm p | P(X > Y) [{pct:.0} % CI] | verdict | with Holm | seeds per arm |\n\
         |---|---|---|---|---|---|---|---|---|\n",
        pairs.len()
    );
    let mut csv = String::new();
    for p in pairs {
        let c = &p.comparison;
        let mut verdict = c.verdict.words(c.n_x, c.n_y);
        if p.mixed_isa {
            verdict.push_str(" (arms on different instruction sets)");
        }
        let _ = writeln!(
            md,
            "| {} | {} vs {} | {:+.1} [{:+.1}, {:+.1}] | {:.3} | {:.3} | {:.2} [{:.2}, {:.2}] | {verdict} | {} | {} |",
            p.condition,
            p.x,
            p.y,
            c.difference.point,
            c.difference.lo,
            c.difference.hi,
            c.welch.p,
            p.holm_p,
            c.improvement.point,
            c.improvement.lo,
            c.improvement.hi,
            p.holm_verdict(alpha),
            seeds_text(p)
        );
        let opt = |v: Option<usize>| v.map_or(String::new(), |n| n.to_string());
        let optf = |v: Option<f64>| v.map_or(String::new(), |x| x.to_string());
        let _ = writeln!(
            csv,
            "{measure},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            p.condition,
            p.x,
            p.y,
            c.n_x,
            c.n_y,
            c.difference.point,
            c.difference.lo,
            c.difference.hi,
            c.welch.p,
            c.improvement.point,
            c.improvement.lo,
            c.improvement.hi,
            c.smallest_p,
            c.verdict.words(c.n_x, c.n_y),
            opt(c.seeds_needed.told_apart),
            opt(c.seeds_needed.powered),
            p.extra_core_hours.map_or(String::new(), |h| h.to_string()),
            p.holm_p,
            p.holm_verdict(alpha),
            optf(c.margin),
            optf(c.equivalence.map(|e| e.p)),
            opt(c.equivalence_seeds)
        );
    }
    let counts: BTreeSet<(usize, usize)> = pairs
        .iter()
        .map(|p| (p.comparison.n_x.min(p.comparison.n_y), p.comparison.n_x.max(p.comparison.n_y)))
        .collect();
    if !counts.is_empty() {
        let listed: Vec<String> =
            counts.iter().map(|&(a, b)| format!("{a} vs {b}: {:.3}", smallest_permutation_p(a, b))).collect();
        let _ = writeln!(
            md,
            "\nThe smallest two-sided p any exact test can give at these seed counts: {}.",
            listed.join("; ")
        );
    }
    (md, csv)
}

/// The header of the comparisons CSV.
pub const CSV_HEADER: &str = "measure,condition,x,y,n_x,n_y,difference,ci_low,ci_high,welch_p,p_improvement,\
                              p_improvement_low,p_improvement_high,smallest_p,verdict,seeds_told_apart,seeds_80_power,\
                              extra_core_hours,holm_p,verdict_with_holm,margin,equivalence_p,seeds_level_80_power\n";
