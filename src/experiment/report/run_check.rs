//! A finished run's files checked against each other before a report (or `--reuse`) counts it.
//! Its final evaluation must be finite, plausible and the mean of its own episodes, and
//! `eval.csv` must be the whole curve: well-formed rows of finite numbers every `eval_every`
//! steps, the last at the run's last step and equal to the summary's final evaluation; a run that
//! fails is left out of the report and listed with the reason, never averaged in. And
//! `summary.json` must describe the directory it sits in (variant, condition, seed); a study
//! holding one that does not is refused, as duplicates are ([`check_layout`]).

use crate::experiment::train::RunSummary;
use std::path::Path;

/// The largest magnitude a return or distance may have: beyond what any env of mmrl collects in
/// [`crate::config::MAX_STEPS`] steps (10^9 steps of rewards in the hundreds at most); a larger
/// value is a damaged or edited file, and would overflow the statistics (a std of `inf`).
pub const MAX_PLAUSIBLE: f64 = 1e12;

/// `eval.csv`'s header, as the trainer writes it.
pub const EVAL_HEADER: &str = "step,mean_return,std_return,mean_distance,mean_collisions,episodes";

/// Whether `a` and `b` agree to the digits a file round trip may lose (older runs printed the
/// last digit differently).
fn agree(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1.0)
}

/// Refuse runs whose `summary.json` does not describe the directory it sits in
/// (`<variant>/<condition>/seed-<n>`): a run copied or moved under another name, or a summary
/// edited to another seed, condition or variant, would be counted as a run it is not. Adopted
/// runs (`--reuse`) take their variant from the directory, so theirs always agrees. Run after
/// [`super::check_duplicates`], whose message names a copy's source.
pub fn check_layout(runs: &[super::RunRecord]) -> Result<(), String> {
    let name =
        |p: Option<&Path>| p.and_then(Path::file_name).map(|n| n.to_string_lossy().to_string()).unwrap_or_default();
    for r in runs {
        let (seed, condition) = (name(Some(&r.dir)), name(r.dir.parent()));
        let variant = name(r.dir.parent().and_then(Path::parent));
        let wrong = if seed != format!("seed-{}", r.seed) {
            Some(format!("seed {}, its directory is `{seed}`", r.seed))
        } else if condition != r.condition {
            Some(format!("condition `{}`, its directory is `{condition}`", r.condition))
        } else if variant != r.variant {
            Some(format!("variant `{}`, its directory is `{variant}`", r.variant))
        } else {
            None
        };
        if let Some(what) = wrong {
            return Err(format!(
                "{}: its summary.json says {what}: a copied, moved or edited run is not counted as another; \
                 move it back or remove it",
                r.dir.display()
            ));
        }
    }
    Ok(())
}

/// Check the contents of a finished run at `dir` whose `summary.json` parsed as `summary`: the
/// final evaluation against itself and `eval.csv` against both. `Err` says what disagrees, in
/// words for the report's "Left out".
pub fn check_run(dir: &Path, summary: &RunSummary) -> Result<(), String> {
    let e = &summary.final_eval;
    if e.returns.is_empty() {
        return Err("summary.json's final evaluation has no episode returns".into());
    }
    for (field, values) in [
        ("returns", &e.returns),
        ("distances", &e.distances),
        ("collisions", &e.collisions),
        ("late_collisions", &e.late_collisions),
    ] {
        if let Some(bad) = values.iter().find(|v| !v.is_finite() || v.abs() > MAX_PLAUSIBLE) {
            return Err(format!(
                "summary.json's final_eval.{field} holds {bad}: not a finite value within +-{MAX_PLAUSIBLE:e}"
            ));
        }
    }
    let mean = e.returns.iter().sum::<f64>() / e.returns.len() as f64;
    if !agree(mean, e.mean_return) {
        return Err(format!(
            "summary.json's final_eval.mean_return {} is not the mean of its returns ({mean}): the file was edited or damaged",
            e.mean_return
        ));
    }
    if e.step != summary.steps {
        return Err(format!(
            "summary.json's final evaluation is at step {}, the run's last step is {}",
            e.step, summary.steps
        ));
    }
    check_curve(&dir.join("eval.csv"), summary)
}

/// `eval.csv` against the summary (see the module docs).
fn check_curve(path: &Path, summary: &RunSummary) -> Result<(), String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("eval.csv: {e}"))?;
    let mut lines = text.lines();
    match lines.next() {
        Some(h) if h.trim() == EVAL_HEADER => {}
        Some(h) => return Err(format!("eval.csv's header is `{h}`, expected `{EVAL_HEADER}`")),
        None => return Err("eval.csv is empty".into()),
    }
    let mut last: Option<(usize, f64, usize)> = None;
    let mut first_step: Option<usize> = None;
    for (i, line) in lines.enumerate() {
        let row = i + 2;
        let cells: Vec<&str> = line.split(',').collect();
        if cells.len() != 6 {
            return Err(format!("eval.csv row {row} has {} cells, expected 6: `{line}`", cells.len()));
        }
        let step: usize =
            cells[0].parse().map_err(|_| format!("eval.csv row {row}: step `{}` is not a step", cells[0]))?;
        // Distance and collisions are empty where the env reports none; the rest is a number.
        for (c, cell) in cells.iter().enumerate().take(5).skip(1) {
            if cell.is_empty() && c >= 3 {
                continue;
            }
            match cell.parse::<f64>() {
                Ok(v) if v.is_finite() && v.abs() <= MAX_PLAUSIBLE => {}
                _ => {
                    return Err(format!(
                        "eval.csv row {row}: `{cell}` is not a finite number within +-{MAX_PLAUSIBLE:e}"
                    ));
                }
            }
        }
        let episodes: usize =
            cells[5].parse().map_err(|_| format!("eval.csv row {row}: episodes `{}` is not a count", cells[5]))?;
        // Evaluations come every `eval_every` steps (the first row's step) and at the last step.
        let before = last.map_or(0, |(s, _, _)| s);
        let every = *first_step.get_or_insert(step);
        if step <= before || (step - before != every && step != summary.steps) || step - before > every {
            return Err(format!(
                "eval.csv row {row}: step {step} after step {before}, where evaluations come every {every} steps \
                 (a row missing or out of order)"
            ));
        }
        last = Some((step, cells[1].parse().expect("checked above"), episodes));
    }
    let Some((step, mean, episodes)) = last else {
        return Err("eval.csv has a header and no evaluation".into());
    };
    if step != summary.steps {
        return Err(format!(
            "eval.csv ends at step {step}, the run's last step is {} (a cut or partial curve)",
            summary.steps
        ));
    }
    let e = &summary.final_eval;
    if !agree(mean, e.mean_return) || episodes != e.returns.len() {
        return Err(format!(
            "eval.csv's last row ({mean} over {episodes} episodes) is not summary.json's final evaluation ({} over {})",
            e.mean_return,
            e.returns.len()
        ));
    }
    Ok(())
}
