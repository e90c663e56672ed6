//! The looks of `mmrl run --until-decided`, recomputed from the run directories: at look k each
//! pair still open is judged on the first n_k seeds of each arm by the study's sequential plan
//! (`stats::sequential`); a decided pair stays decided. The record goes to `sequential.json` in
//! the study directory, and `mmrl report` adds a section from it saying at which look each pair
//! was decided.

use super::cells::{FINAL_D, MEASURES, claim_order};
use super::comparisons::pairs;
use super::runs::RunRecord;
use crate::config::ReportSettings;
use crate::stats::SequentialPlan;
use serde::{Deserialize, Serialize};
use std::collections::BTreeSet;
use std::fmt::Write as _;

/// The file in the study directory.
pub const FILE: &str = "sequential.json";

/// One pair at one look.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PairLook {
    /// Condition.
    pub condition: String,
    /// Arm X.
    pub x: String,
    /// Arm Y.
    pub y: String,
    /// Seeds of X and Y at this look.
    pub n: (usize, usize),
    /// Welch's two-sided p.
    pub p: f64,
    /// The level this look spends.
    pub level: f64,
    /// `ahead` / `behind` when decided here, else empty.
    pub decided: String,
}

/// Every look so far.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SequentialRecord {
    /// The measure decided on (`D (m)`, `D (m) AUC`, ...).
    pub measure: String,
    /// The spending function's name.
    pub spending: String,
    /// Overall level.
    pub alpha: f64,
    /// Seeds per arm at each planned look.
    pub stages: Vec<usize>,
    /// For each look taken, the pairs still open at it.
    pub looks: Vec<Vec<PairLook>>,
}

impl SequentialRecord {
    /// The pairs decided so far: (look index, the pair at that look).
    pub fn decisions(&self) -> Vec<(usize, &PairLook)> {
        self.looks
            .iter()
            .enumerate()
            .flat_map(|(k, pairs)| pairs.iter().filter(|p| !p.decided.is_empty()).map(move |p| (k, p)))
            .collect()
    }

    /// The pairs open after the last look taken.
    pub fn open(&self) -> Vec<&PairLook> {
        self.looks.last().map(|l| l.iter().filter(|p| p.decided.is_empty()).collect()).unwrap_or_default()
    }

    /// Whether the plan's last look is taken: a pair still open then is not told apart for good
    /// (the study adds no more seeds).
    pub fn all_looks_taken(&self) -> bool {
        self.looks.len() == self.stages.len()
    }
}

/// The measure the claims use: index into [`MEASURES`] (D where any run has it, else the return).
pub fn claim_measure(runs: &[RunRecord], settings: &ReportSettings) -> usize {
    let distance = runs.iter().any(|r| !r.values[FINAL_D].is_nan());
    claim_order(settings.metric, distance)[0]
}

/// Take the looks of `plan` that the runs allow, from the first: look k needs `stages[k]` seeds
/// in every arm of every pair still open (seeds `first_seed ..`); the looks stop at the first
/// one they do not have, or when every pair is decided.
pub fn take_looks(
    runs: &[RunRecord],
    plan: &SequentialPlan,
    settings: &ReportSettings,
    first_seed: u64,
) -> SequentialRecord {
    let m = claim_measure(runs, settings);
    let variants: Vec<String> = runs.iter().map(|r| r.variant.clone()).collect::<BTreeSet<_>>().into_iter().collect();
    let conditions: BTreeSet<&str> = runs.iter().map(|r| r.condition.as_str()).collect();
    let mut open: Vec<(String, String, String)> = conditions
        .iter()
        .flat_map(|c| pairs(&variants, settings.focus.as_deref()).into_iter().map(move |(x, y)| (c.to_string(), x, y)))
        .collect();
    let values = |variant: &str, condition: &str, n: usize| -> Vec<f64> {
        let mut of: Vec<&RunRecord> = runs
            .iter()
            .filter(|r| {
                r.variant == variant
                    && r.condition == condition
                    && r.seed >= first_seed
                    && r.seed < first_seed + n as u64
            })
            .collect();
        of.sort_by_key(|r| r.seed);
        of.iter().map(|r| r.values[m]).filter(|v| !v.is_nan()).collect()
    };
    let mut record = SequentialRecord {
        measure: MEASURES[m].0.to_string(),
        spending: plan.spending.name().to_string(),
        alpha: plan.alpha,
        stages: plan.stages.clone(),
        looks: Vec::new(),
    };
    for (k, &n) in plan.stages.iter().enumerate() {
        if open.is_empty() {
            break;
        }
        let arms: Vec<(Vec<f64>, Vec<f64>)> = open.iter().map(|(c, x, y)| (values(x, c, n), values(y, c, n))).collect();
        if arms.iter().any(|(xs, ys)| xs.len() < n || ys.len() < n) {
            break; // this stage's runs are not all finished
        }
        let mut look = Vec::new();
        let mut still_open = Vec::new();
        for ((c, x, y), (xs, ys)) in open.into_iter().zip(arms) {
            let l = plan.look(k, &xs, &ys);
            let decided = match l.decided {
                Some(true) => "ahead",
                Some(false) => "behind",
                None => "",
            };
            look.push(PairLook {
                condition: c.clone(),
                x: x.clone(),
                y: y.clone(),
                n: (xs.len(), ys.len()),
                p: l.p,
                level: l.level,
                decided: decided.into(),
            });
            if l.decided.is_none() {
                still_open.push((c, x, y));
            }
        }
        record.looks.push(look);
        open = still_open;
    }
    record
}

/// The report's section for `record`.
pub fn section(record: &SequentialRecord) -> String {
    let levels: Vec<String> = record
        .stages
        .iter()
        .enumerate()
        .map(|(k, n)| {
            let level = record.looks.get(k).and_then(|l| l.first()).map(|p| format!(" (level {:.4})", p.level));
            format!("n = {n}{}", level.unwrap_or_default())
        })
        .collect();
    let mut md = format!(
        "\n## Sequential decisions (`mmrl run --until-decided`)\n\nOn {}: looks at {}; alpha {} spent by the {} \
         function (Lan-DeMets), each look's increment its level (`src/stats/sequential.rs`): a pair is decided at \
         the first look whose Welch p is below it. {} look(s) taken.\n\n\
         | condition | X vs Y | decided at | n | Welch p | level | verdict |\n|---|---|---|---|---|---|---|\n",
        record.measure,
        levels.join(", "),
        record.alpha,
        record.spending,
        record.looks.len()
    );
    let last = record.looks.len().saturating_sub(1);
    let mut rows: Vec<(Option<usize>, &PairLook)> = record.decisions().into_iter().map(|(k, p)| (Some(k), p)).collect();
    rows.extend(record.open().into_iter().map(|p| (None, p)));
    for (k, p) in rows {
        let (at, verdict) = match k {
            Some(k) => (format!("look {} of {}", k + 1, record.stages.len()), p.decided.clone()),
            None if record.all_looks_taken() => (
                format!("not by the last look ({} of {})", last + 1, record.stages.len()),
                "not told apart".to_string(),
            ),
            None => (format!("open after look {}", last + 1), "not decided".to_string()),
        };
        let _ = writeln!(
            md,
            "| {} | {} vs {} | {at} | {} vs {} | {:.4} | {:.4} | {verdict} |",
            p.condition, p.x, p.y, p.n.0, p.n.1, p.p, p.level
        );
    }
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pair(p: f64, decided: &str) -> PairLook {
        let (condition, x, y) = ("ClearNoon".into(), "HAVE".into(), "GVE".into());
        PairLook { condition, x, y, n: (3, 3), p, level: 0.02, decided: decided.into() }
    }

    fn record(looks: Vec<Vec<PairLook>>) -> SequentialRecord {
        let (measure, spending) = ("D (m) AUC".into(), "pocock".into());
        SequentialRecord { measure, spending, alpha: 0.05, stages: vec![3, 5], looks }
    }

    #[test]
    fn a_pair_open_before_the_last_look_is_open_and_after_it_not_told_apart() {
        let midway = section(&record(vec![vec![pair(0.3, "")]]));
        assert!(midway.contains("| open after look 1 |") && midway.contains("| not decided |"), "{midway}");
        let done = section(&record(vec![vec![pair(0.3, "")], vec![pair(0.2, "")]]));
        assert!(done.contains("| not by the last look (2 of 2) |") && done.contains("| not told apart |"), "{done}");
        assert!(!done.contains("open after"), "{done}");
        let decided = section(&record(vec![vec![pair(0.3, "")], vec![pair(0.001, "ahead")]]));
        assert!(decided.contains("| look 2 of 2 |") && decided.contains("| ahead |"), "{decided}");
    }
}
