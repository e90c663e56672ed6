//! The report's per-run tables, where a mean over seeds would hide single runs: each run's
//! evaluation curve as numbers, and each run's modality weights at the end of training.

use super::runs::RunRecord;
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// The Markdown section with every run's evaluation curve as numbers, one table per condition
/// (rows: variant and seed; columns: evaluation steps, the last being the final evaluation): D in
/// metres where the env reports distance, else the return. A mean over seeds hides runs that
/// learn late or fall back; this shows them.
pub fn per_seed_section(runs: &[RunRecord], conditions: &[String]) -> String {
    let mut md = String::from("\n## Per seed\n");
    for c in conditions {
        let mut of_c: Vec<&RunRecord> = runs.iter().filter(|r| &r.condition == c).collect();
        of_c.sort_by(|a, b| (&a.variant, a.seed).cmp(&(&b.variant, b.seed)));
        let distance = of_c.iter().any(|r| !r.distance_curve.is_empty());
        let curve = |r: &RunRecord| if distance { r.distance_curve.clone() } else { r.curve.clone() };
        let mut steps: Vec<f64> = of_c.iter().flat_map(|r| curve(r).into_iter().map(|(s, _)| s)).collect();
        steps.sort_by(f64::total_cmp);
        steps.dedup();
        if steps.is_empty() {
            continue;
        }
        let what = if distance { "evaluation D (m)" } else { "evaluation return" };
        let _ = write!(
            md,
            "\n### {c}: {what} at each evaluation step\n\n| variant | seed | {} |\n|---|---|{}\n",
            steps.iter().map(|s| format!("{s}")).collect::<Vec<_>>().join(" | "),
            "---|".repeat(steps.len())
        );
        for r in of_c {
            let points = curve(r);
            let cells: Vec<String> = steps
                .iter()
                .map(|s| points.iter().find(|(x, _)| x == s).map_or("-".into(), |(_, y)| format!("{y:.1}")))
                .collect();
            let _ = writeln!(md, "| {} | {} | {} |", r.variant, r.seed, cells.join(" | "));
        }
    }
    md
}

/// How many of a run's last logged weights [`final_weights`] averages.
pub const FINAL_WEIGHT_POINTS: usize = 10;

/// The end of training of per-modality curves (a run's weights or their spread): the mean of
/// each modality's last [`FINAL_WEIGHT_POINTS`] logged values.
pub fn final_weights(curves: &BTreeMap<String, Vec<(f64, f64)>>) -> BTreeMap<&str, f64> {
    curves
        .iter()
        .filter(|(_, w)| !w.is_empty())
        .map(|(m, w)| {
            let tail = &w[w.len().saturating_sub(FINAL_WEIGHT_POINTS)..];
            (m.as_str(), tail.iter().map(|(_, v)| v).sum::<f64>() / tail.len() as f64)
        })
        .collect()
}

/// The Markdown section listing every weighted run's final weights, one row per run (seeds of
/// one method can settle on different weightings, which a mean over seeds hides); empty when no
/// run logs weights.
pub fn weights_section(runs: &[RunRecord]) -> String {
    let weighted: Vec<&RunRecord> = runs.iter().filter(|r| !r.weights.is_empty()).collect();
    let mut modalities: Vec<&str> = weighted.iter().flat_map(|r| r.weights.keys().map(String::as_str)).collect();
    modalities.sort();
    modalities.dedup();
    if modalities.is_empty() {
        return String::new();
    }
    let mut md = format!(
        "\n## Modality weights at the end of training\n\nPer run: the mean of its last {FINAL_WEIGHT_POINTS} logged \
         `fusion/weight_<modality>` values (each the batch mean of the weights in one update) and, in \
         brackets where logged, of `fusion_spread/weight_<modality>` (the batch std: near 0 when every \
         state gets the same weighting, up to 0.5 when states switch between modalities).\n\n\
         | variant | condition | seed | {} |\n|---|---|---|{}\n",
        modalities.iter().map(|m| format!("weight of {m}")).collect::<Vec<_>>().join(" | "),
        "---|".repeat(modalities.len())
    );
    let mut sorted = weighted;
    sorted.sort_by(|a, b| (&a.variant, &a.condition, a.seed).cmp(&(&b.variant, &b.condition, b.seed)));
    for r in sorted {
        let (w, spread) = (final_weights(&r.weights), final_weights(&r.weight_spread));
        let cells: Vec<String> = modalities
            .iter()
            .map(|m| match (w.get(m), spread.get(m)) {
                (Some(v), Some(sd)) => format!("{v:.3} ({sd:.3})"),
                (Some(v), None) => format!("{v:.3}"),
                _ => "-".into(),
            })
            .collect();
        let _ = writeln!(md, "| {} | {} | {} | {} |", r.variant, r.condition, r.seed, cells.join(" | "));
    }
    md
}
