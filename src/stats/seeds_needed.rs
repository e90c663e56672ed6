//! The price of a conclusion: how many seeds per arm would tell two arms apart, if the observed
//! difference and spreads are the truth.
//!
//! With n seeds in each arm, Welch's statistic is d / sqrt((s_x^2 + s_y^2) / n) with
//! (n - 1) (s_x^2 + s_y^2)^2 / (s_x^4 + s_y^4) degrees of freedom. Two numbers are given:
//! - `told_apart`: the smallest n at which the observed values would give p < alpha
//!   (|t| > t_{1 - alpha/2}): a coin flip whether a new study of that size decides;
//! - `powered`: the smallest n with |t| >= t_{1 - alpha/2} + t_{power} (the usual normal-
//!   approximation power rule with t quantiles), the size a study should plan for.

use super::special::t_quantile;

/// Seeds per arm (equal arms) that the observed effect and spread ask for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SeedsNeeded {
    /// Smallest n per arm at which the observed effect would reach p < alpha; `None` when there is
    /// no observed effect or it takes more than [`MAX_SEEDS`].
    pub told_apart: Option<usize>,
    /// Smallest n per arm for the given power; `None` as above.
    pub powered: Option<usize>,
}

/// The largest seed count searched.
pub const MAX_SEEDS: usize = 10_000;

/// Seeds per arm for difference `d` with sample standard deviations `s_x`, `s_y`, two-sided
/// level `alpha` (0.05) and `power` (0.8).
pub fn seeds_needed(d: f64, s_x: f64, s_y: f64, alpha: f64, power: f64) -> SeedsNeeded {
    let none = SeedsNeeded { told_apart: None, powered: None };
    if !(d.is_finite() && s_x.is_finite() && s_y.is_finite()) || d == 0.0 {
        return none;
    }
    let (vx, vy) = (s_x * s_x, s_y * s_y);
    let v = vx + vy;
    if v == 0.0 {
        return SeedsNeeded { told_apart: Some(2), powered: Some(2) };
    }
    let first = |margin: &dyn Fn(f64) -> f64| {
        (2..=MAX_SEEDS).find(|&n| {
            let nf = n as f64;
            let t = d.abs() / (v / nf).sqrt();
            let df = (nf - 1.0) * v * v / (vx * vx + vy * vy);
            t > margin(df)
        })
    };
    SeedsNeeded {
        told_apart: first(&|df| t_quantile(1.0 - alpha / 2.0, df)),
        powered: first(&|df| t_quantile(1.0 - alpha / 2.0, df) + t_quantile(power, df)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_larger_effect_needs_fewer_seeds() {
        let mut last = usize::MAX;
        for d in [5.0, 10.0, 20.0, 40.0, 80.0] {
            let n = seeds_needed(d, 25.0, 25.0, 0.05, 0.8);
            let (told, powered) = (n.told_apart.unwrap(), n.powered.unwrap());
            assert!(told <= powered, "{d}: {told} {powered}");
            assert!(powered < last || powered == 2, "{d}: {powered} after {last}");
            last = powered;
        }
    }

    #[test]
    fn no_effect_needs_no_number() {
        assert_eq!(seeds_needed(0.0, 1.0, 1.0, 0.05, 0.8), SeedsNeeded { told_apart: None, powered: None });
        assert_eq!(seeds_needed(1e-9, 100.0, 100.0, 0.05, 0.8).told_apart, None, "beyond MAX_SEEDS");
    }

    #[test]
    fn the_power_rule_matches_the_textbook_size() {
        // d = s: the normal approximation gives n = 2 (1.96 + 0.84)^2 = 15.7, t quantiles 17.
        let n = seeds_needed(1.0, 1.0, 1.0, 0.05, 0.8).powered.unwrap();
        assert!((16..=18).contains(&n), "{n}");
    }
}
