//! Adding seeds until a pair is told apart, with an error rate that survives the repeated looks:
//! a group-sequential rule with alpha spending (Lan & DeMets 1983, "Discrete sequential boundaries
//! for clinical trials", Biometrika 70: 659-663).
//!
//! A study looks at its pairs after each stage of seeds (say n = 3, 5, 7, 10 per arm). At look k
//! the information fraction is t_k = n_k / n_K; a spending function alpha(t) says how much of the
//! overall alpha may have been spent by then, and look k may spend the increment
//! alpha(t_k) - alpha(t_{k-1}). A pair is decided at the first look whose Welch p is below that
//! look's increment (and whose seed counts could reach it under an exact permutation test at all,
//! as in [`super::comparison`]). The increments sum to alpha, so by the union bound the chance of
//! deciding a pair with no true difference at any look is at most alpha, whatever the correlation
//! between looks: conservative against exact group-sequential boundaries (which spend the same
//! alpha more efficiently by integrating over the looks' joint distribution), never liberal.
//!
//! Spending functions:
//! - [`Spending::Pocock`] (Lan-DeMets' Pocock type): alpha ln(1 + (e - 1) t). Spends early; the
//!   default, since the first looks here have a handful of seeds;
//! - [`Spending::OBrienFleming`] (Lan-DeMets' O'Brien-Fleming type, after O'Brien & Fleming
//!   1979): 2 - 2 Phi(z_{1 - alpha/2} / sqrt(t)). Spends almost nothing early (at 3 and 5 of 10
//!   seeds no pair can be decided), keeping nearly all of alpha for the last look.

use super::comparison::smallest_permutation_p;
use super::special::normal_cdf;
use super::welch::welch;

/// The most seeds per arm a look may have: a study's `seeds` bound
/// ([`crate::config::MAX_SEEDS`]).
pub const MAX_STAGE_SEEDS: usize = crate::config::MAX_SEEDS;

/// How alpha is spent across the looks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Spending {
    /// alpha ln(1 + (e - 1) t).
    Pocock,
    /// 2 - 2 Phi(z_{1 - alpha/2} / sqrt(t)).
    OBrienFleming,
}

impl Spending {
    /// The alpha spent by information fraction `t` (0..=1) at overall level `alpha`.
    pub fn spent(&self, alpha: f64, t: f64) -> f64 {
        if t <= 0.0 {
            return 0.0;
        }
        let t = t.min(1.0);
        match self {
            Spending::Pocock => alpha * (1.0 + (std::f64::consts::E - 1.0) * t).ln(),
            Spending::OBrienFleming => {
                let z = super::special::normal_quantile(1.0 - alpha / 2.0);
                2.0 - 2.0 * normal_cdf(z / t.sqrt())
            }
        }
    }

    /// The name used on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            Spending::Pocock => "pocock",
            Spending::OBrienFleming => "obrien-fleming",
        }
    }
}

/// The looks of a sequential study and how alpha is spent across them.
#[derive(Clone, Debug, PartialEq)]
pub struct SequentialPlan {
    /// Seeds per arm at each look, increasing.
    pub stages: Vec<usize>,
    /// Overall two-sided level (0.05).
    pub alpha: f64,
    /// The spending function.
    pub spending: Spending,
}

/// What one look says about one pair.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Look {
    /// Welch's two-sided p at this look.
    pub p: f64,
    /// The level this look may spend.
    pub level: f64,
    /// `Some(true)`: X decided ahead; `Some(false)`: behind; `None`: not decided here.
    pub decided: Option<bool>,
}

impl SequentialPlan {
    /// A plan; the stages must rise strictly from at least 2 seeds.
    pub fn new(stages: Vec<usize>, alpha: f64, spending: Spending) -> Result<SequentialPlan, String> {
        if stages.is_empty() || stages[0] < 2 || stages.windows(2).any(|w| w[1] <= w[0]) {
            return Err(format!("stages must rise strictly from at least 2 seeds per arm, got {stages:?}"));
        }
        if let Some(&last) = stages.last().filter(|&&n| n > MAX_STAGE_SEEDS) {
            return Err(format!("a look has at most {MAX_STAGE_SEEDS} seeds per arm (a study's seeds), got {last}"));
        }
        if !(alpha > 0.0 && alpha < 1.0) {
            return Err(format!("alpha must be in (0, 1), got {alpha}"));
        }
        Ok(SequentialPlan { stages, alpha, spending })
    }

    /// The default stages from `first` seeds up to `max`: first, then +2 at a time, `max` last
    /// (3 and 10: 3, 5, 7, 10). Refused (with the reason) when `first` is under 2, `max` under
    /// `first`, or `max` above [`MAX_STAGE_SEEDS`]: so the list is never longer than 5,000.
    pub fn default_stages(first: usize, max: usize) -> Result<Vec<usize>, String> {
        if first < 2 {
            return Err(format!("the first look needs at least 2 seeds per arm, got {first}"));
        }
        if max > MAX_STAGE_SEEDS {
            return Err(format!("at most {MAX_STAGE_SEEDS} seeds per arm (a study's seeds), got {max}"));
        }
        if max < first {
            return Err(format!("the last look ({max} seeds) comes before the first ({first} seeds)"));
        }
        let mut s: Vec<usize> = (first..max).step_by(2).collect();
        if s.last() != Some(&max) {
            if s.last().is_some_and(|&l| max - l < 2) && s.len() > 1 {
                s.pop();
            }
            s.push(max);
        }
        Ok(s)
    }

    /// The level look `k` (0-based) may spend.
    pub fn level(&self, k: usize) -> f64 {
        let last = *self.stages.last().expect("a plan has stages") as f64;
        let t = |i: usize| self.stages[i] as f64 / last;
        let before = if k == 0 { 0.0 } else { self.spending.spent(self.alpha, t(k - 1)) };
        (self.spending.spent(self.alpha, t(k)) - before).max(0.0)
    }

    /// Look `k` at `x` against `y` (one value per seed each).
    pub fn look(&self, k: usize, x: &[f64], y: &[f64]) -> Look {
        let level = self.level(k);
        let w = welch(x, y);
        let attainable = smallest_permutation_p(x.len(), y.len()) < level;
        let decided = (attainable && w.p < level).then_some(w.t > 0.0);
        Look { p: w.p, level, decided }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_looks_spend_alpha_and_no_more() {
        for spending in [Spending::Pocock, Spending::OBrienFleming] {
            let plan = SequentialPlan::new(vec![3, 5, 7, 10], 0.05, spending).unwrap();
            let total: f64 = (0..4).map(|k| plan.level(k)).sum();
            assert!((total - 0.05).abs() < 1e-9, "{spending:?}: {total}");
            assert!((0..4).all(|k| plan.level(k) > 0.0));
        }
        // O'Brien-Fleming spends little early, Pocock more.
        let ob = SequentialPlan::new(vec![3, 5, 7, 10], 0.05, Spending::OBrienFleming).unwrap();
        let po = SequentialPlan::new(vec![3, 5, 7, 10], 0.05, Spending::Pocock).unwrap();
        assert!(ob.level(1) < po.level(1) && ob.level(3) > po.level(3));
    }

    #[test]
    fn stages_default_and_bad_plans_are_refused() {
        assert_eq!(SequentialPlan::default_stages(3, 10).unwrap(), vec![3, 5, 7, 10]);
        assert_eq!(SequentialPlan::default_stages(3, 8).unwrap(), vec![3, 5, 8]);
        assert_eq!(SequentialPlan::default_stages(5, 5).unwrap(), vec![5]);
        assert_eq!(SequentialPlan::default_stages(2, MAX_STAGE_SEEDS).unwrap().len(), 5000);
        // Bounds that used to overflow or allocate terabytes are refused.
        for (first, max) in [(3, usize::MAX), (3, 1_000_000_000_000), (5, 3), (1, 10), (0, 10)] {
            assert!(SequentialPlan::default_stages(first, max).is_err(), "{first}, {max}");
        }
        assert!(SequentialPlan::new(vec![2, MAX_STAGE_SEEDS + 1], 0.05, Spending::Pocock).is_err());
        assert!(SequentialPlan::new(vec![3, 3], 0.05, Spending::Pocock).is_err());
        assert!(SequentialPlan::new(vec![1, 3], 0.05, Spending::Pocock).is_err());
    }
}
