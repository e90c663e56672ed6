//! One pair of arms compared: the difference of means with its bootstrap interval, Welch's
//! p-value, the probability of improvement with its interval, the equivalence test where a margin
//! is declared, and the verdict.
//!
//! The verdict is a test's, not the interval's (a percentile bootstrap interval is too narrow at
//! a handful of seeds: at 3 runs the interval of a mean is the sample's range, and deciding on it
//! was wrong 8.5 % of the time at 10 v 10 under a normal null):
//! - **ahead / behind**: Welch's two-sided p < alpha, and the seed counts could reach p < alpha
//!   at all under an exact permutation test ([`smallest_permutation_p`]: 0.10 at 3 vs 3, 0.029 at
//!   4 vs 4); where Welch's p is below alpha but they cannot, **leaning ahead / behind**;
//! - **level within +-m**: otherwise, where the study declared a margin m and the two one-sided
//!   tests at alpha show |mean(X) - mean(Y)| < m ([`super::equivalence`]);
//! - **not told apart**: neither; the seeds per arm that would reach either are given.
//!
//! The false-decision rates of these rules are simulated in `tests/verdict_error_rates.rs`.

use super::bootstrap::{Bootstrap, Interval, pooled_mean};
use super::equivalence::{Equivalence, equivalence_seeds, tost};
use super::improvement::probability_of_improvement;
use super::seeds_needed::{SeedsNeeded, seeds_needed};
use super::summary::sample_std;
use super::welch::{Welch, welch};

/// What a comparison concludes about arm X against arm Y.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Verdict {
    /// X's mean is higher: Welch's p < alpha and the seeds suffice.
    Ahead,
    /// X's mean is lower: likewise.
    Behind,
    /// Welch's p < alpha, but these seed counts cannot reach p < alpha under an exact test.
    Leaning {
        /// Which way.
        ahead: bool,
    },
    /// The two one-sided tests at alpha put the difference inside +-margin.
    Level {
        /// The margin (in the measure's units).
        margin: f64,
    },
    /// Neither a difference nor (with a margin) equivalence is shown.
    NotToldApart,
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
            Verdict::Level { margin } => format!("level within +-{margin:.1}"),
            Verdict::NotToldApart => format!("not told apart at n = {n_x} vs {n_y}"),
        }
    }

    /// Whether the verdict decides the pair (ahead, behind or level).
    pub fn is_decided(&self) -> bool {
        matches!(self, Verdict::Ahead | Verdict::Behind | Verdict::Level { .. })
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
    /// Seeds per arm that the observed effect and spread ask for to tell the arms apart.
    pub seeds_needed: SeedsNeeded,
    /// The margin the equivalence test used, where one was declared.
    pub margin: Option<f64>,
    /// The two one-sided tests at that margin.
    pub equivalence: Option<Equivalence>,
    /// Seeds per arm at which the equivalence test would show "level" with 80 % power, if the
    /// observed difference and spreads are the truth (`None` without a margin, or when the
    /// observed difference is at or beyond it).
    pub equivalence_seeds: Option<usize>,
    /// The verdict.
    pub verdict: Verdict,
}

/// The fixed-sample verdict of `x` against `y` at level `alpha`, with equivalence at `margin`
/// where given (see the module doc); what [`compare`] decides with, without the bootstrap.
pub fn verdict(x: &[f64], y: &[f64], alpha: f64, margin: Option<f64>) -> Verdict {
    let equivalence = margin.map(|m| (m, tost(x, y, m, alpha)));
    decide(x.len(), y.len(), &welch(x, y), equivalence, alpha)
}

/// The verdict from the tests already taken: Welch's, and TOST at its margin where declared.
fn decide(n_x: usize, n_y: usize, w: &Welch, equivalence: Option<(f64, Equivalence)>, alpha: f64) -> Verdict {
    if n_x < 2 || n_y < 2 {
        // One seed has no spread: no test.
        return Verdict::NotToldApart;
    }
    if w.p < alpha {
        let ahead = w.t > 0.0;
        if smallest_permutation_p(n_x, n_y) >= alpha {
            return Verdict::Leaning { ahead };
        }
        return if ahead { Verdict::Ahead } else { Verdict::Behind };
    }
    match equivalence {
        Some((m, e)) if e.p < alpha => Verdict::Level { margin: m },
        _ => Verdict::NotToldApart,
    }
}

/// 2 / C(n_x + n_y, n_x), at most 1: the p of the most extreme of the equally likely splits of
/// the pooled runs, counted on both sides.
pub fn smallest_permutation_p(n_x: usize, n_y: usize) -> f64 {
    let (n, k) = (n_x + n_y, n_x.min(n_y));
    let splits = (0..k).fold(1.0f64, |c, i| c * (n - i) as f64 / (i + 1) as f64);
    (2.0 / splits).min(1.0)
}

/// Compare `x` with `y` (one value per seed each) at `bootstrap`'s confidence (alpha = 1 -
/// confidence), with the equivalence test at `margin` where one is declared.
pub fn compare(x: &[f64], y: &[f64], bootstrap: &Bootstrap, margin: Option<f64>) -> Comparison {
    let alpha = 1.0 - bootstrap.confidence;
    let difference = bootstrap.ci_two(&[x], &[y], |a, b| pooled_mean(a) - pooled_mean(b));
    let improvement = bootstrap.ci_two(&[x], &[y], probability_of_improvement);
    let smallest_p = smallest_permutation_p(x.len(), y.len());
    let (s_x, s_y) = (sample_std(x), sample_std(y));
    let welch = welch(x, y);
    let equivalence = margin.map(|m| tost(x, y, m, alpha));
    Comparison {
        n_x: x.len(),
        n_y: y.len(),
        difference,
        verdict: decide(x.len(), y.len(), &welch, margin.zip(equivalence), alpha),
        welch,
        improvement,
        smallest_p,
        seeds_needed: at_least_decidable(seeds_needed(difference.point, s_x, s_y, alpha, 0.8), alpha),
        margin,
        equivalence,
        equivalence_seeds: margin.and_then(|m| equivalence_seeds(difference.point, s_x, s_y, m, alpha, 0.8)),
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
    fn verdicts_follow_the_tests() {
        let b = Bootstrap::default();
        let low: Vec<f64> = (0..6).map(|i| i as f64).collect();
        let high: Vec<f64> = low.iter().map(|v| v + 100.0).collect();
        assert_eq!(compare(&high, &low, &b, None).verdict, Verdict::Ahead);
        assert_eq!(compare(&low, &high, &b, None).verdict, Verdict::Behind);
        let mixed: Vec<f64> = low.iter().map(|v| v + 0.5).collect();
        let c = compare(&mixed, &low, &b, None);
        assert!(c.difference.lo < 0.0 && c.difference.hi > 0.0);
        assert_eq!(c.verdict, Verdict::NotToldApart);
        // With a margin of 3 the half-unit difference is level; with 0.6 it is not told apart.
        assert_eq!(compare(&mixed, &low, &b, Some(3.0)).verdict, Verdict::Level { margin: 3.0 });
        assert_eq!(compare(&mixed, &low, &b, Some(0.6)).verdict, Verdict::NotToldApart);
        assert!(compare(&mixed, &low, &b, Some(3.0)).equivalence_seeds.is_some());
        // A difference shown by the test is never called level, whatever the margin.
        assert_eq!(compare(&high, &low, &b, Some(1000.0)).verdict, Verdict::Ahead);
        // Fully separated at 3 vs 3: Welch's p is tiny, but no exact test can reach p < 0.05.
        assert_eq!(compare(&high[..3], &low[..3], &b, None).verdict, Verdict::Leaning { ahead: true });
        assert_eq!(Verdict::NotToldApart.words(3, 3), "not told apart at n = 3 vs 3");
        assert_eq!(Verdict::Level { margin: 20.0 }.words(5, 5), "level within +-20.0");
        // One seed a side: no spread, no verdict.
        assert_eq!(compare(&high[..1], &low[..1], &b, None).verdict, Verdict::NotToldApart);
        // The bootstrap interval no longer decides: a pair whose interval excludes 0 but whose
        // Welch p is above alpha is not told apart.
        let x = [10.0, 14.0, 9.0, 30.0, 12.0, 11.0];
        let y = [8.0, 9.0, 10.0, 7.0, 9.5, 8.5];
        let c = compare(&x, &y, &b, None);
        assert!(c.welch.p >= 0.05, "{c:?}");
        assert_eq!(c.verdict, Verdict::NotToldApart);
    }

    #[test]
    fn seeds_needed_never_go_below_what_an_exact_test_can_decide() {
        assert_eq!(min_decidable_seeds(0.05), 4);
        // A huge effect at 3 vs 3: t would be satisfied with 2-3 seeds, the exact test needs 4.
        let c = compare(&[100.0, 101.0, 102.0], &[0.0, 1.0, 2.0], &Bootstrap::default(), None);
        assert_eq!((c.seeds_needed.told_apart, c.seeds_needed.powered), (Some(4), Some(4)));
    }
}
