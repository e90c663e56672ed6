//! `mmrl plan FILE`: plan a study's seeds before running it, from a pilot's runs (a finished
//! study's directory, or the study's own first look). Per compared pair (the study's `[report]`
//! focus, metric and margin), on the claims' measure: the seeds per arm and core-hours a
//! fixed-sample study needs to tell apart an effect of the given size (default: the pilot's
//! observed difference) with 80 % power, the sequential plan's simulated power and expected
//! seeds at that effect, the smallest effect the seed budget decides, and for equivalence the
//! seeds that show "level" at the declared margin and the smallest margin the budget can show
//! (`stats::power`).

use super::sequential::{DEFAULT_MAX_SEEDS, UntilDecided, plan_of};
use crate::experiment::report::comparisons::pairs;
use crate::experiment::report::sequential::claim_measure;
use crate::experiment::report::{RunRecord, cells::MEASURES, collect};
use crate::stats::power::{sequential_power, smallest_effect, smallest_margin};
use crate::stats::{equivalence_seeds, mean, min_decidable_seeds, sample_std, seeds_needed};
use anyhow::{Context, Result, bail};
use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Simulated studies per sequential-power estimate.
const STUDIES: usize = 4000;
/// The power plans aim for.
const POWER: f64 = 0.8;
/// The level.
const ALPHA: f64 = 0.05;

/// What `mmrl plan` was asked.
pub(super) struct PlanRequest<'a> {
    /// The study file.
    pub file: &'a Path,
    /// The pilot's study directory (default: the study's own).
    pub pilot: Option<PathBuf>,
    /// The effect to plan for, in the claim measure's units (default: each pair's observed one).
    pub effect: Option<f64>,
    /// The seed budget per arm (default: `--max-seeds`, else 10).
    pub seeds: Option<usize>,
    /// The sequential plan's settings.
    pub until: UntilDecided<'a>,
}

/// One arm in the pilot: its values on the measure and mean core-hours per run.
struct Arm {
    values: Vec<f64>,
    core_hours: f64,
}

fn arms(runs: &[RunRecord], m: usize) -> BTreeMap<(String, String), Arm> {
    let mut out: BTreeMap<(String, String), Arm> = BTreeMap::new();
    for r in runs.iter().filter(|r| !r.values[m].is_nan()) {
        let arm = out
            .entry((r.condition.clone(), r.variant.clone()))
            .or_insert_with(|| Arm { values: Vec::new(), core_hours: 0.0 });
        arm.values.push(r.values[m]);
        arm.core_hours += r.core_seconds / 3600.0;
    }
    for arm in out.values_mut() {
        arm.core_hours /= arm.values.len() as f64;
    }
    out
}

/// Run `mmrl plan`.
pub(super) fn plan_command(request: &PlanRequest) -> Result<()> {
    let study = crate::config::load_study(request.file)?;
    let pilot =
        request.pilot.clone().unwrap_or_else(|| PathBuf::from(&study.settings.output).join(&study.settings.name));
    let (runs, _) = collect(&pilot).with_context(|| format!("--pilot {}", pilot.display()))?;
    if runs.is_empty() {
        bail!(
            "--pilot {}: no finished runs to plan from (run the study's first look, or give a finished study's \
             directory)",
            pilot.display()
        );
    }
    if let Some(e) = request.effect
        && !(e.is_finite() && e > 0.0)
    {
        bail!("--effect must be a positive number in the claim measure's units, got {e}");
    }
    let budget = request.seeds.or(request.until.max_seeds).unwrap_or(DEFAULT_MAX_SEEDS);
    if !(2..=crate::stats::seeds_needed::MAX_SEEDS).contains(&budget) {
        bail!("--seeds must be 2..=10000 seeds per arm, got {budget}");
    }
    let plan = plan_of(&request.until, &study)?;
    let m = claim_measure(&runs, &study.report);
    let by_arm = arms(&runs, m);
    let variants: Vec<String> = study.variants.iter().map(|v| v.name.clone()).collect();
    let conditions: BTreeSet<&str> = by_arm.keys().map(|(c, _)| c.as_str()).collect();
    let margin_text = study.report.margin_text();
    let mut md = format!(
        "Plan for study `{}` from the pilot {} ({} runs), on {} (the claims' measure); alpha {ALPHA}, power {:.0} %.\n\
         Sequential plan: looks {} ({} spending; simulated, {STUDIES} normal studies at the pilot's stds).\n\
         Seed budget per arm: {budget}. Equivalence margin: {}.\n\n\
         | condition | X vs Y | pilot n | pilot X - Y | std X / Y | effect planned | fixed-sample seeds per arm (core-h) \
         | sequential: power, mean seeds | smallest effect at {budget} | level: seeds at the margin | smallest margin at {budget} |\n\
         |---|---|---|---|---|---|---|---|---|---|---|\n",
        study.settings.name,
        pilot.display(),
        runs.len(),
        MEASURES[m].0,
        POWER * 100.0,
        plan.looks_text(),
        plan.spending.name(),
        margin_text.as_deref().unwrap_or("none declared (`[report] margin`)")
    );
    let mut rows = 0;
    for c in &conditions {
        for (x, y) in pairs(&variants, study.report.focus.as_deref()) {
            let (Some(ax), Some(ay)) =
                (by_arm.get(&(c.to_string(), x.clone())), by_arm.get(&(c.to_string(), y.clone())))
            else {
                continue;
            };
            if ax.values.len() < 2 || ay.values.len() < 2 {
                continue;
            }
            rows += 1;
            let (sx, sy) = (sample_std(&ax.values), sample_std(&ay.values));
            let d = mean(&ax.values) - mean(&ay.values);
            let effect = request.effect.unwrap_or(d.abs());
            let fixed = seeds_needed(effect, sx, sy, ALPHA, POWER).powered.map(|n| n.max(min_decidable_seeds(ALPHA)));
            let fixed_text = match fixed {
                Some(n) => format!("{n} ({:.1})", n as f64 * (ax.core_hours + ay.core_hours)),
                None => "> 10000".into(),
            };
            let (power, seeds) = sequential_power(&plan, effect, sx, sy, STUDIES);
            let margin =
                study.report.margin_given(|of| by_arm.get(&(c.to_string(), of.to_string())).map(|a| mean(&a.values)));
            let level = match margin {
                Some(mg) => match equivalence_seeds(d, sx, sy, mg, ALPHA, POWER) {
                    Some(n) => format!("{n} (at +-{mg:.1})"),
                    None => format!("none: the pilot's difference is beyond +-{mg:.1}"),
                },
                None => "no margin".into(),
            };
            let _ = writeln!(
                md,
                "| {c} | {x} vs {y} | {} v {} | {d:+.1} | {sx:.1} / {sy:.1} | {effect:.1} | {fixed_text} | {:.0} %, {seeds:.1} \
                 | {:.1} | {level} | {:.1} |",
                ax.values.len(),
                ay.values.len(),
                power * 100.0,
                smallest_effect(budget, sx, sy, ALPHA, POWER),
                smallest_margin(budget, d, sx, sy, ALPHA, POWER)
            );
        }
    }
    if rows == 0 {
        bail!(
            "--pilot {}: no pair of this study's variants ({}) has at least 2 finished runs per arm in one condition",
            pilot.display(),
            variants.join(", ")
        );
    }
    print!("{md}");
    Ok(())
}
