//! One pair of arms compared: the difference of means with its bootstrap interval, Welch's
//! p-value, the probability of improvement with its interval, and the verdict.
//!
//! The verdict follows the difference's 95 % bootstrap interval: wholly above zero, "ahead";
//! wholly below, "behind"; containing zero, "cannot be told". Percentile bootstrap intervals
//! are too narrow at a handful of seeds (at 3 runs the interval of a mean is the sample's range),
//! so an interval that excludes zero only decides when the seed counts could reach p < alpha at
//! all under an exact permutation test ([`smallest_permutation_p`]: 0.10 at 3 vs 3, 0.029 at
//! 4 vs 4); below that the verdict is "leaning ahead / behind", never "ahead".

use super::bootstrap::{Bootstrap, Interval, pooled_mean};
use super::improvement::probability_of_improvement;
use super::seeds_needed::{SeedsNeeded, seeds_needed};
use super::summary::sample_std;
use super::welch::{Welch, welch};

/// What a comparison concludes about arm X against arm Y.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// X's mean is higher: the interval excludes zero and the seeds suffice.
    Ahead,
    /// X's mean is lower: likewise.
    Behind,
    /// The interval excludes zero, but these seed counts cannot reach p < alpha at all.
    Leaning {
        /// Which way.
        ahead: bool,
    },
    /// The interval contains zero.
    CannotBeTold,
}

impl Verdict {
    /// The verdict in the report's words, with the seed counts where they matter.
    pub fn words(&self, n_x: usize, n_y: usize) -> String {
        match self {
            Verdict::Ahead => "ahead".into(),
            Verdict::Behind => "behind".into(),
            Verdict::Leaning { ahead } => {
                format!("leaning {} (n = {n_x} vs {n_y} too few to decide)", if *ahead { "ahead" } else { "behind" })
            }
            Verdict::CannotBeTold => format!("cannot be told at n = {n_x} vs {n_y}"),
        }
    }
}

/// X against Y on one measure (one value per seed).
#[derive(Clone, Debug, PartialEq)]
pub struct Comparison {
    /// Seeds of X.
    pub n_x: usize,
    /// Seeds of Y.
    pub n_y: usize,
    /// mean(X) - mean(Y) with its bootstrap interval (X and Y resampled independently).
    pub difference: Interval,
    /// Welch's test.
    pub welch: Welch,
    /// P(X > Y) with its bootstrap interval.
    pub improvement: Interval,
    /// The smallest two-sided p any exact permutation test can give at these seed counts.
    pub smallest_p: f64,
    /// Seeds per arm that the observed effect and spread ask for.
    pub seeds_needed: SeedsNeeded,
    /// The verdict.
    pub verdict: Verdict,
}

/// 2 / C(n_x + n_y, n_x), at most 1: the p of the most extreme of the equally likely splits of
/// the pooled runs, counted on both sides.
pub fn smallest_permutation_p(n_x: usize, n_y: usize) -> f64 {
    let (n, k) = (n_x + n_y, n_x.min(n_y));
    let splits = (0..k).fold(1.0f64, |c, i| c * (n - i) as f64 / (i + 1) as f64);
    (2.0 / splits).min(1.0)
}

/// Compare `x` with `y` (one value per seed each) at `bootstrap`'s confidence.
pub fn compare(x: &[f64], y: &[f64], bootstrap: &Bootstrap) -> Comparison {
    let alpha = 1.0 - bootstrap.confidence;
    let difference = bootstrap.ci_two(&[x], &[y], |a, b| pooled_mean(a) - pooled_mean(b));
    let improvement = bootstrap.ci_two(&[x], &[y], probability_of_improvement);
    let smallest_p = smallest_permutation_p(x.len(), y.len());
    let verdict = match difference.side_of(0.0) {
        // One seed has no spread to resample: its interval is a point, not evidence.
        _ if x.len() < 2 || y.len() < 2 => Verdict::CannotBeTold,
        None => Verdict::CannotBeTold,
        Some(ahead) if smallest_p >= alpha => Verdict::Leaning { ahead },
        Some(true) => Verdict::Ahead,
        Some(false) => Verdict::Behind,
    };
    Comparison {
        n_x: x.len(),
        n_y: y.len(),
        difference,
        welch: welch(x, y),
        improvement,
        smallest_p,
        seeds_needed: at_least_decidable(
            seeds_needed(difference.point, sample_std(x), sample_std(y), alpha, 0.8),
            alpha,
        ),
        verdict,
    }
}

/// The fewest seeds per arm (equal arms) at which an exact permutation test can reach p < alpha
/// at all (4 at alpha = 0.05).
pub fn min_decidable_seeds(alpha: f64) -> usize {
    (2..).find(|&n| smallest_permutation_p(n, n) < alpha).expect("some seed count decides")
}

/// `needed` raised to [`min_decidable_seeds`]: fewer seeds can never decide, whatever t says.
fn at_least_decidable(needed: SeedsNeeded, alpha: f64) -> SeedsNeeded {
    let floor = |n: Option<usize>| n.map(|n| n.max(min_decidable_seeds(alpha)));
    SeedsNeeded { told_apart: floor(needed.told_apart), powered: floor(needed.powered) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smallest_p_at_the_usual_seed_counts() {
        assert!((smallest_permutation_p(3, 3) - 0.1).abs() < 1e-12);
        assert!((smallest_permutation_p(4, 4) - 2.0 / 70.0).abs() < 1e-12);
        assert_eq!(smallest_permutation_p(1, 1), 1.0);
    }

    #[test]
    fn verdicts_follow_the_interval() {
        let b = Bootstrap::default();
        let low: Vec<f64> = (0..6).map(|i| i as f64).collect();
        let high: Vec<f64> = low.iter().map(|v| v + 100.0).collect();
        assert_eq!(compare(&high, &low, &b).verdict, Verdict::Ahead);
        assert_eq!(compare(&low, &high, &b).verdict, Verdict::Behind);
        let mixed: Vec<f64> = low.iter().map(|v| v + 0.5).collect();
        let c = compare(&mixed, &low, &b);
        assert!(c.difference.lo < 0.0 && c.difference.hi > 0.0);
        assert_eq!(c.verdict, Verdict::CannotBeTold);
        // Fully separated at 3 vs 3: the interval excludes zero, but no test can reach p < 0.05.
        assert_eq!(compare(&high[..3], &low[..3], &b).verdict, Verdict::Leaning { ahead: true });
        assert_eq!(Verdict::CannotBeTold.words(3, 3), "cannot be told at n = 3 vs 3");
        // One seed a side: no spread, no verdict.
        assert_eq!(compare(&high[..1], &low[..1], &b).verdict, Verdict::CannotBeTold);
    }

    #[test]
    fn seeds_needed_never_go_below_what_an_exact_test_can_decide() {
        assert_eq!(min_decidable_seeds(0.05), 4);
        // A huge effect at 3 vs 3: t would be satisfied with 2-3 seeds, the exact test needs 4.
        let c = compare(&[100.0, 101.0, 102.0], &[0.0, 1.0, 2.0], &Bootstrap::default());
        assert_eq!((c.seeds_needed.told_apart, c.seeds_needed.powered), (Some(4), Some(4)));
    }
}
