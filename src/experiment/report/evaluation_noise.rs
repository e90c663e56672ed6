//! How much of a cell's spread is the evaluation's: each run's final measure is the mean of its
//! final evaluation's episodes, so the variance of the run means across seeds is the between-seed
//! variance plus the evaluation's, mean_i(s_i^2 / E_i) (s_i^2: run i's variance over its E_i
//! episodes). The report gives the evaluation's share and the episodes per evaluation that would
//! bring it under [`TARGET_SHARE`]: E >= (1 - t) / t x mean_i(s_i^2) / between-seed variance. Seeds
//! are the expensive way to buy precision; evaluation episodes are cheap. The area under the curve
//! is not decomposed (eval.csv keeps each evaluation's mean, not its episodes).

use super::runs::RunRecord;
use crate::stats::{mean, sample_std};
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// The evaluation's share of a cell's variance that the episode count aims under.
pub const TARGET_SHARE: f64 = 0.2;

/// One cell's decomposition.
#[derive(Clone, Debug, PartialEq)]
pub struct Decomposition {
    /// Seeds.
    pub n: usize,
    /// Mean episodes per final evaluation.
    pub episodes: f64,
    /// Sample variance of the run means across seeds.
    pub total: f64,
    /// The evaluation's part of it: mean_i(s_i^2 / E_i).
    pub evaluation: f64,
    /// Mean within-run episode variance, mean_i(s_i^2).
    pub episode_variance: f64,
}

impl Decomposition {
    /// Decompose runs given as their episode values (at least two seeds, each with at least two
    /// episodes; `None` otherwise).
    pub fn of(runs: &[&[f64]]) -> Option<Decomposition> {
        if runs.len() < 2 || runs.iter().any(|e| e.len() < 2) {
            return None;
        }
        let means: Vec<f64> = runs.iter().map(|e| mean(e)).collect();
        let total = sample_std(&means).powi(2);
        let within: Vec<f64> = runs.iter().map(|e| sample_std(e).powi(2)).collect();
        let evaluation = mean(&runs.iter().zip(&within).map(|(e, v)| v / e.len() as f64).collect::<Vec<_>>());
        Some(Decomposition {
            n: runs.len(),
            episodes: mean(&runs.iter().map(|e| e.len() as f64).collect::<Vec<_>>()),
            total,
            evaluation,
            episode_variance: mean(&within),
        })
    }

    /// The evaluation's share of the total (may exceed 1 where the seeds' spread is smaller than
    /// the evaluation noise predicts).
    pub fn share(&self) -> f64 {
        if self.total > 0.0 { self.evaluation / self.total } else { f64::NAN }
    }

    /// The between-seed variance, total - evaluation (negative: not distinguishable from noise).
    pub fn between(&self) -> f64 {
        self.total - self.evaluation
    }

    /// Episodes per evaluation that would bring the evaluation's share under `target`; `None`
    /// where the between-seed variance is not positive.
    pub fn episodes_for(&self, target: f64) -> Option<usize> {
        let between = self.between();
        (between > 0.0).then(|| ((1.0 - target) / target * self.episode_variance / between).ceil().max(1.0) as usize)
    }
}

/// The report's section: one row per cell of the final measure (`measure`: its name).
pub fn section(runs: &[RunRecord], measure: &str) -> String {
    let mut cells: BTreeMap<(&str, &str), Vec<&[f64]>> = BTreeMap::new();
    for r in runs {
        cells.entry((&r.condition, &r.variant)).or_default().push(&r.final_episodes);
    }
    let mut md = format!(
        "\n## Evaluation noise (final {measure})\n\nEach run's final {measure} is the mean of its final evaluation's \
         episodes, so part of a cell's spread is the evaluation's own: its share is mean_i(s_i^2 / E_i) over the \
         variance of the run means (s_i^2: run i's variance over its E_i episodes). Episodes for < {:.0} %: the final \
         evaluation's episodes that would bring that share under {:.0} % at the observed between-seed variance \
         (`src/experiment/report/evaluation_noise.rs`).\n\n\
         | condition | variant | n | episodes | std of run means | evaluation's share | episodes for < {:.0} % |\n\
         |---|---|---|---|---|---|---|\n",
        TARGET_SHARE * 100.0,
        TARGET_SHARE * 100.0,
        TARGET_SHARE * 100.0
    );
    let mut rows = 0;
    for ((condition, variant), episodes) in cells {
        let Some(d) = Decomposition::of(&episodes) else { continue };
        rows += 1;
        let need = match d.episodes_for(TARGET_SHARE) {
            Some(e) => e.to_string(),
            None => "- (seeds spread no more than the evaluation)".into(),
        };
        let _ = writeln!(
            md,
            "| {condition} | {variant} | {} | {:.0} | {:.1} | {:.0} % | {need} |",
            d.n,
            d.episodes,
            d.total.sqrt(),
            d.share() * 100.0
        );
    }
    if rows == 0 { String::new() } else { md }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_evaluation_share_follows_its_definition() {
        // Two seeds, means 10 and 20 (variance 50), each with episodes of variance 8 over 4
        // episodes: the evaluation's part is 8 / 4 = 2, 4 % of 50.
        let a = [8.0, 12.0, 8.0, 12.0];
        let b = [18.0, 22.0, 18.0, 22.0];
        let var = |e: &[f64]| sample_std(e).powi(2);
        let d = Decomposition::of(&[&a, &b]).unwrap();
        assert!((d.total - 50.0).abs() < 1e-9 && (d.evaluation - var(&a) / 4.0).abs() < 1e-9, "{d:?}");
        assert!((d.share() - var(&a) / 4.0 / 50.0).abs() < 1e-12);
        // Under 20 %: E >= 4 x 5.33 / (50 - 1.33) = 0.44 -> 1 episode suffices.
        assert_eq!(d.episodes_for(0.2), Some(1));
        // Seeds that spread less than their episodes predict: no between-seed variance to see.
        let c = [0.0, 40.0];
        let e = [2.0, 40.0];
        let noisy = Decomposition::of(&[&c, &e]).unwrap();
        assert!(noisy.share() > 1.0 && noisy.episodes_for(0.2).is_none(), "{noisy:?}");
        assert!(Decomposition::of(&[&a]).is_none() && Decomposition::of(&[&a, &[1.0]]).is_none());
    }
}
