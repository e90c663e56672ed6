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
//! alpha more efficiently by integrating over the looks' joint distribution). Each look's Welch
//! test holds its own level only approximately (with skewed data at small n it can exceed a small
//! per-look level), so the overall rate is checked by simulation (`tests/verdict_error_rates.rs`).
//!
//! **Looks that cannot decide spend nothing** ([`ImpossibleLooks::Carry`], the default): where a
//! look's increment is not above the smallest p an exact test can give at its seeds (0.10 at
//! 3 v 3, against Pocock's 0.0208 of 0.05 at the first of looks 3, 5, 7, 10), the look's level is
//! 0 and its increment is carried to the next look, so no alpha is wasted on a look that cannot
//! use it; the plan, with each look's level, is fixed before the first run.
//! [`ImpossibleLooks::Spend`] is the earlier rule (each look spends its increment whether it can
//! use it or not), kept for plans recorded under it.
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

/// What a look whose seeds cannot decide at its increment does with it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ImpossibleLooks {
    /// Spend nothing there; carry the increment to the next look.
    #[default]
    Carry,
    /// Spend it anyway (the rule before `Carry`; plans recorded without the field).
    Spend,
}

impl ImpossibleLooks {
    /// The name recorded in `sequential.json`.
    pub fn name(&self) -> &'static str {
        match self {
            ImpossibleLooks::Carry => "carry",
            ImpossibleLooks::Spend => "spend",
        }
    }

    /// The rule a record names: `None` (recorded before the field) is [`ImpossibleLooks::Spend`].
    pub fn from_record(name: Option<&str>) -> Result<ImpossibleLooks, String> {
        match name {
            None | Some("spend") => Ok(ImpossibleLooks::Spend),
            Some("carry") => Ok(ImpossibleLooks::Carry),
            Some(other) => Err(format!("impossible_looks `{other}`: expected `carry` or `spend`")),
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
    /// What looks that cannot decide do with their increment.
    pub impossible: ImpossibleLooks,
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
        Ok(SequentialPlan { stages, alpha, spending, impossible: ImpossibleLooks::Carry })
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

    /// The same plan under `rule`.
    pub fn with_impossible(mut self, rule: ImpossibleLooks) -> SequentialPlan {
        self.impossible = rule;
        self
    }

    /// The spending function's increment at look `k` (0-based), before any carrying.
    fn increment(&self, k: usize) -> f64 {
        let last = *self.stages.last().expect("a plan has stages") as f64;
        let t = |i: usize| self.stages[i] as f64 / last;
        let before = if k == 0 { 0.0 } else { self.spending.spent(self.alpha, t(k - 1)) };
        (self.spending.spent(self.alpha, t(k)) - before).max(0.0)
    }

    /// Every look's level, in order: under [`ImpossibleLooks::Carry`] a look whose increment
    /// (plus what earlier looks carried) does not exceed the smallest exact p at its seeds gets 0
    /// and carries it on; the levels sum to alpha (a last look that cannot decide keeps what it
    /// was carried, and decides nothing).
    pub fn levels(&self) -> Vec<f64> {
        let mut carried = 0.0;
        (0..self.stages.len())
            .map(|k| {
                let available = self.increment(k) + carried;
                let n = self.stages[k];
                let last = k + 1 == self.stages.len();
                if self.impossible == ImpossibleLooks::Carry && !last && smallest_permutation_p(n, n) >= available {
                    carried = available;
                    0.0
                } else {
                    carried = 0.0;
                    available
                }
            })
            .collect()
    }

    /// The level look `k` (0-based) may spend.
    pub fn level(&self, k: usize) -> f64 {
        self.levels()[k]
    }

    /// Whether look `k` can decide anything: its seeds can reach an exact p below its level.
    pub fn can_decide(&self, k: usize) -> bool {
        let n = self.stages[k];
        smallest_permutation_p(n, n) < self.level(k)
    }

    /// The plan's looks in words: `3 (cannot decide: its alpha carried), 5 (level 0.0305), ...`.
    pub fn looks_text(&self) -> String {
        let levels = self.levels();
        let words: Vec<String> = self
            .stages
            .iter()
            .enumerate()
            .map(|(k, n)| {
                if self.can_decide(k) {
                    format!("{n} (level {:.4})", levels[k])
                } else if levels[k] == 0.0 {
                    format!("{n} (cannot decide: its alpha carried on)")
                } else {
                    format!("{n} (level {:.4}, which {n} seeds cannot reach)", levels[k])
                }
            })
            .collect();
        words.join(", ")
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
            // Each look either can decide or spends nothing.
            assert!((0..4).all(|k| plan.can_decide(k) || plan.level(k) == 0.0), "{spending:?}: {plan:?}");
            // The earlier rule spends at every look, decidable or not.
            let spend = plan.clone().with_impossible(ImpossibleLooks::Spend);
            assert!((0..4).all(|k| spend.level(k) > 0.0));
            let total: f64 = (0..4).map(|k| spend.level(k)).sum();
            assert!((total - 0.05).abs() < 1e-9);
        }
        // Pocock at 3, 5, 7, 10: the first look (smallest exact p 0.10) spends nothing, and the
        // second gets its increment too.
        let po = SequentialPlan::new(vec![3, 5, 7, 10], 0.05, Spending::Pocock).unwrap();
        let spend = po.clone().with_impossible(ImpossibleLooks::Spend);
        assert_eq!(po.level(0), 0.0);
        assert!((po.level(1) - (spend.level(0) + spend.level(1))).abs() < 1e-12);
        assert!(
            po.looks_text().starts_with("3 (cannot decide: its alpha carried on), 5 (level 0.0"),
            "{}",
            po.looks_text()
        );
        assert_eq!(ImpossibleLooks::from_record(None), Ok(ImpossibleLooks::Spend));
        assert!(ImpossibleLooks::from_record(Some("x")).is_err());
        // O'Brien-Fleming spends little early, Pocock more.
        let ob = SequentialPlan::new(vec![3, 5, 7, 10], 0.05, Spending::OBrienFleming).unwrap();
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
