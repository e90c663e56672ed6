//! Whether learning has levelled off by the end of each run: a run has levelled when its last
//! two evaluations' mean returns differ by less than their combined standard error,
//! sqrt(se_a^2 + se_b^2), each se the evaluation's std over its episodes / sqrt(episodes - 1)
//! (eval.csv's std divides by the episode count). A comparison of final measures is one between
//! learned policies only where most runs have levelled; a run still rising compares where each
//! method happened to be on its way. The return is used because eval.csv keeps each evaluation's
//! std of the return (not of D); in the driving env the return is mostly progress.

use super::runs::RunRecord;
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// One evaluation of a run: its step, its mean return and that mean's standard error (NaN where
/// eval.csv does not give the std or the episode count, or with one episode).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EvalPoint {
    /// The agent step of the evaluation.
    pub step: f64,
    /// Its mean episode return.
    pub mean: f64,
    /// The standard error of that mean.
    pub se: f64,
}

impl EvalPoint {
    /// From eval.csv's `std_return` (divisor: the episode count) and `episodes`.
    pub fn new(step: f64, mean: f64, std: f64, episodes: f64) -> EvalPoint {
        let se = if episodes >= 2.0 { std / (episodes - 1.0).sqrt() } else { f64::NAN };
        EvalPoint { step, mean, se }
    }
}

/// The last two evaluations' change, last minus previous, and their combined standard error;
/// `None` with fewer than two evaluations or an unknown error.
pub fn last_change(points: &[EvalPoint]) -> Option<(f64, f64)> {
    let [.., a, b] = points else { return None };
    let se = (a.se.powi(2) + b.se.powi(2)).sqrt();
    se.is_finite().then_some((b.mean - a.mean, se))
}

/// Whether a run whose last change is `(change, se)` has levelled: |change| < se, or two
/// evaluations alike to the bit (a policy stuck where it is, e.g. one that never moves).
pub fn has_levelled((change, se): (f64, f64)) -> bool {
    change.abs() < se || change == 0.0
}

/// `change` in units of `se` for the table (`0` for no change, `inf` for a change without error).
fn in_errors((change, se): (f64, f64)) -> String {
    if change == 0.0 {
        "0".into()
    } else if se > 0.0 {
        format!("{:+.1}", change / se)
    } else {
        format!("{}inf", if change > 0.0 { "+" } else { "-" })
    }
}

/// One run's row entry: its seed, its last change with that change's error, and the steps of
/// the two evaluations.
struct RunChange {
    seed: u64,
    change: (f64, f64),
    steps: (f64, f64),
}

/// The report's section: per cell, how many runs have levelled, and each run's last change in
/// units of its combined standard error; then the share over every run. Empty where no run has
/// two evaluations with their errors.
pub fn section(runs: &[RunRecord]) -> String {
    let mut cells: BTreeMap<(&str, &str), Vec<RunChange>> = BTreeMap::new();
    for r in runs {
        let Some(change) = last_change(&r.return_points) else { continue };
        let n = r.return_points.len();
        let steps = (r.return_points[n - 2].step, r.return_points[n - 1].step);
        cells.entry((&r.condition, &r.variant)).or_default().push(RunChange { seed: r.seed, change, steps });
    }
    if cells.is_empty() {
        return String::new();
    }
    let mut md = String::from(
        "\n## Has learning levelled?\n\nA run has levelled when its last two evaluations' mean returns differ by less than \
         their combined standard error (each: the evaluation's std / sqrt(episodes - 1)); per run, seed: the change from \
         the second-last to the last evaluation in units of that error (`src/experiment/report/levelled.rs`).\n\n\
         | condition | variant | levelled | last two evaluations (steps) | per run: change / its error |\n\
         |---|---|---|---|---|\n",
    );
    let (mut levelled, mut all) = (0, 0);
    for ((condition, variant), rows) in &cells {
        let here = rows.iter().filter(|r| has_levelled(r.change)).count();
        levelled += here;
        all += rows.len();
        let mut steps: Vec<String> = rows.iter().map(|r| format!("{:.0}, {:.0}", r.steps.0, r.steps.1)).collect();
        steps.dedup();
        let per_run: Vec<String> = rows.iter().map(|r| format!("{}: {}", r.seed, in_errors(r.change))).collect();
        let _ = writeln!(
            md,
            "| {condition} | {variant} | {here} of {} | {} | {} |",
            rows.len(),
            steps.join("; "),
            per_run.join(", ")
        );
    }
    let _ = writeln!(
        md,
        "\nIn all, {levelled} of {all} runs ({:.0} %) have levelled.",
        100.0 * levelled as f64 / all as f64
    );
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(step: f64, mean: f64, se: f64) -> EvalPoint {
        EvalPoint { step, mean, se }
    }

    #[test]
    fn a_run_has_levelled_when_its_last_change_is_within_the_combined_error() {
        // se 3 and 4 combine to 5: a change of 4.9 is within it, 5.1 is not.
        assert!(has_levelled(
            last_change(&[point(1.0, 0.0, 9.0), point(2.0, 10.0, 3.0), point(3.0, 14.9, 4.0)]).unwrap()
        ));
        let (change, se) = last_change(&[point(2.0, 10.0, 3.0), point(3.0, 4.9, 4.0)]).unwrap();
        assert!((change + 5.1).abs() < 1e-12 && (se - 5.0).abs() < 1e-12);
        assert!(!has_levelled((change, se)));
        // No change at all (a policy that never moves: both evaluations 0 with no spread).
        assert!(has_levelled((0.0, 0.0)) && !has_levelled((1.0, 0.0)));
        assert_eq!(
            (in_errors((0.0, 0.0)), in_errors((-2.0, 0.0)), in_errors((3.0, 2.0))),
            ("0".into(), "-inf".into(), "+1.5".into())
        );
        // One evaluation, or an unknown error: nothing to say.
        assert_eq!(last_change(&[point(1.0, 3.0, 1.0)]), None);
        assert_eq!(last_change(&[point(1.0, 3.0, f64::NAN), point(2.0, 3.0, 1.0)]), None);
    }

    #[test]
    fn the_standard_error_corrects_the_files_std_to_the_sample_one() {
        // Episodes 0 and 2: eval.csv's std (divisor 2) is 1, the sample std sqrt(2), the mean's
        // standard error sqrt(2) / sqrt(2) = 1.
        let p = EvalPoint::new(5.0, 1.0, 1.0, 2.0);
        assert!((p.se - 1.0).abs() < 1e-12);
        assert!(EvalPoint::new(5.0, 1.0, 0.0, 1.0).se.is_nan());
    }
}
