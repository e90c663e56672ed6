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
    /// `ahead` / `behind` when decided here (`level` at the last look, by the equivalence test at
    /// the plan's margin), else empty.
    pub decided: String,
    /// The equivalence margin at this pair's condition, where the plan declares one and this is
    /// the last look.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub margin: Option<f64>,
    /// The two one-sided tests' p at that margin.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub equivalence_p: Option<f64>,
}

/// The plan and every look so far. Written before the plan's first run (with no looks), so the
/// plan is fixed before any result is seen; `mmrl run --until-decided` refuses another plan for
/// the same study directory ([`SequentialRecord::same_plan`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SequentialRecord {
    /// The measure decided on (`D (m)`, `D (m) AUC`, ...); empty before the first look.
    pub measure: String,
    /// The study's `[report] metric` the plan decides on (`final`, `auc`); `None` in records
    /// written before it was recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub metric: Option<String>,
    /// The study's `[report] focus` (`""`: every pair); `None` in records written before it was
    /// recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub focus: Option<String>,
    /// The spending function's name.
    pub spending: String,
    /// Overall level.
    pub alpha: f64,
    /// Seeds per arm at each planned look.
    pub stages: Vec<usize>,
    /// What looks that cannot decide do with their alpha (`carry`, `spend`); `None` in records
    /// written before the rule was recorded, which spent it (`stats::ImpossibleLooks`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub impossible_looks: Option<String>,
    /// Each planned look's level, as fixed before the first run (`None` in older records).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub levels: Option<Vec<f64>>,
    /// The equivalence margin the last look judges "level" by (`20`, `0.1 of blind`), fixed with
    /// the plan; `None`: no margin.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub margin: Option<String>,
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

    /// An empty record of `plan` deciding on `settings` (what is written before the first run).
    pub fn planned(plan: &SequentialPlan, settings: &ReportSettings) -> SequentialRecord {
        SequentialRecord {
            measure: String::new(),
            metric: Some(metric_name(settings).to_string()),
            focus: Some(settings.focus.clone().unwrap_or_default()),
            spending: plan.spending.name().to_string(),
            alpha: plan.alpha,
            stages: plan.stages.clone(),
            impossible_looks: Some(plan.impossible.name().to_string()),
            levels: Some(plan.levels()),
            margin: margin_key(settings),
            looks: Vec::new(),
        }
    }

    /// The spending rule this record's looks follow: its own, or the earlier `spend` rule where it
    /// names none.
    pub fn impossible_rule(&self) -> Result<crate::stats::ImpossibleLooks, String> {
        crate::stats::ImpossibleLooks::from_record(self.impossible_looks.as_deref())
    }

    /// The plan in words (`looks at 2, 3, 4 seeds per arm, pocock spending of alpha 0.05, metric
    /// final, focus HAVE`).
    pub fn plan_text(&self) -> String {
        let stages: Vec<String> = self.stages.iter().map(usize::to_string).collect();
        let focus = match self.focus.as_deref() {
            Some("") => "every pair".to_string(),
            Some(f) => format!("focus {f}"),
            None => "focus not recorded".to_string(),
        };
        let margin = match &self.margin {
            Some(m) => format!(", margin {m}"),
            None => String::new(),
        };
        let rule = match self.impossible_looks.as_deref() {
            Some("carry") => ", looks that cannot decide spend nothing",
            Some(_) | None => "",
        };
        format!(
            "looks at {} seeds per arm, {} spending of alpha {}{rule}, metric {}, {focus}{margin}",
            stages.join(", "),
            self.spending,
            self.alpha,
            self.metric.as_deref().unwrap_or("not recorded")
        )
    }

    /// Whether `other` is the same plan: stages, spending, alpha, the margin, and the metric and
    /// focus where both records name them. The rule for looks that cannot decide is not compared:
    /// it is not chosen on the command line, and a plan keeps the one it was recorded under
    /// ([`SequentialRecord::impossible_rule`]).
    pub fn same_plan(&self, other: &SequentialRecord) -> bool {
        let agree = |a: &Option<String>, b: &Option<String>| a.is_none() || b.is_none() || a == b;
        // A record from before margins were recorded had none: a margin now would change it.
        let margins = match (&self.impossible_looks, &other.impossible_looks) {
            (Some(_), Some(_)) => self.margin == other.margin,
            _ => self.margin.is_none() && other.margin.is_none(),
        };
        self.stages == other.stages
            && self.spending == other.spending
            && self.alpha == other.alpha
            && agree(&self.metric, &other.metric)
            && agree(&self.focus, &other.focus)
            && margins
    }
}

/// The margin as a plan records it: `20` or `0.1 of blind` (its reason aside); `None` without one.
pub fn margin_key(settings: &ReportSettings) -> Option<String> {
    let m = settings.margin?;
    Some(match &settings.margin_of {
        Some(of) => format!("{m} of {of}"),
        None => format!("{m}"),
    })
}

/// The `[report] metric` as the study file spells it.
pub fn metric_name(settings: &ReportSettings) -> &'static str {
    match settings.metric {
        crate::config::ClaimMetric::Final => "final",
        crate::config::ClaimMetric::Auc => "auc",
    }
}

/// The files an earlier plan's record is kept under when `--new-plan` replaces it:
/// `sequential.superseded-<k>.json`, k = 1, 2, ...
pub fn superseded_file(k: usize) -> String {
    format!("sequential.superseded-{k}.json")
}

/// The records of the plans replaced in `study_dir` (by `--new-plan`), oldest first.
pub fn superseded(study_dir: &std::path::Path) -> Vec<(String, Option<SequentialRecord>)> {
    (1..)
        .map(superseded_file)
        .map_while(|name| {
            let text = std::fs::read_to_string(study_dir.join(&name)).ok()?;
            Some((name, serde_json::from_str(&text).ok()))
        })
        .collect()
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
    let mut record =
        SequentialRecord { measure: MEASURES[m].0.to_string(), ..SequentialRecord::planned(plan, settings) };
    let last_look = plan.stages.len() - 1;
    // The margin at condition `c` with `n` seeds per arm (of `margin_of`'s first n seeds there).
    let margin_at = |c: &str, n: usize| -> Option<f64> {
        settings.margin_given(|of| Some(values(of, c, n)).filter(|v| !v.is_empty()).map(|v| crate::stats::mean(&v)))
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
            // At the last look a pair not told apart is judged for equivalence, once, at alpha.
            let margin = if k == last_look && l.decided.is_none() { margin_at(&c, n) } else { None };
            let equivalence_p = margin.map(|m| crate::stats::tost(&xs, &ys, m, plan.alpha).p);
            let decided = match l.decided {
                Some(true) => "ahead",
                Some(false) => "behind",
                None if equivalence_p.is_some_and(|p| p < plan.alpha) => "level",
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
                margin,
                equivalence_p,
            });
            if decided.is_empty() {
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
            let level = record
                .levels
                .as_ref()
                .and_then(|l| l.get(k).copied())
                .or_else(|| record.looks.get(k).and_then(|l| l.first()).map(|p| p.level));
            let words = match level {
                Some(l) if crate::stats::smallest_permutation_p(*n, *n) >= l => {
                    format!(" (level {l:.4}: cannot decide at {n} seeds)")
                }
                Some(l) => format!(" (level {l:.4})"),
                None => String::new(),
            };
            format!("n = {n}{words}")
        })
        .collect();
    let rule = match record.impossible_looks.as_deref() {
        Some("carry") => " A look whose seeds cannot reach its level spends nothing; its alpha goes to the next look.",
        _ => {
            " Every look spends its increment, whether its seeds can reach it or not (the rule of plans recorded before looks that cannot decide carried their alpha on)."
        }
    };
    let margin = match &record.margin {
        Some(m) => format!(
            " At the last look a pair not told apart is level where two one-sided tests at {} put its difference inside the margin {m}.",
            record.alpha
        ),
        None => " No equivalence margin was declared with the plan: a pair not told apart is only that.".to_string(),
    };
    let mut md = format!(
        "\n## Sequential decisions (`mmrl run --until-decided`)\n\nOn {}: looks at {}; alpha {} spent by the {} \
         function (Lan-DeMets), each look's increment its level (`src/stats/sequential.rs`): a pair is decided at \
         the first look whose Welch p is below it.{rule}{margin} {} look(s) taken.\n\n\
         | condition | X vs Y | decided at | n | Welch p | level | verdict |\n|---|---|---|---|---|---|---|\n",
        if record.measure.is_empty() { "the claims' measure" } else { &record.measure },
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
            Some(k) if p.decided == "level" => (
                format!("look {} of {}", k + 1, record.stages.len()),
                format!(
                    "level within +-{:.1} (equivalence p {:.4})",
                    p.margin.unwrap_or(f64::NAN),
                    p.equivalence_p.unwrap_or(f64::NAN)
                ),
            ),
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
        PairLook {
            condition,
            x,
            y,
            n: (3, 3),
            p,
            level: 0.02,
            decided: decided.into(),
            margin: None,
            equivalence_p: None,
        }
    }

    fn record(looks: Vec<Vec<PairLook>>) -> SequentialRecord {
        let (measure, spending) = ("D (m) AUC".into(), "pocock".into());
        SequentialRecord {
            measure,
            metric: None,
            focus: None,
            spending,
            alpha: 0.05,
            stages: vec![3, 5],
            impossible_looks: None,
            levels: None,
            margin: None,
            looks,
        }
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
