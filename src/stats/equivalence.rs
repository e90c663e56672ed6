//! Equivalence: two one-sided Welch tests (TOST; Schuirmann 1987) against a margin declared
//! before the runs. X and Y are "level within +-m" at level alpha when both mean(X) - mean(Y) > -m
//! and mean(X) - mean(Y) < m are shown at alpha each, that is when the (1 - 2 alpha) Welch
//! interval of the difference (90 % at alpha 0.05) lies inside (-m, m). With a true difference of
//! exactly +-m the verdict is wrongly "level" at most alpha of the time (tested in
//! `tests/verdict_error_rates.rs`).

use super::special::{t_cdf, t_quantile};
use super::summary::{mean, sample_variance};

/// The two one-sided tests of `x` against `y` at margin `margin` (> 0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Equivalence {
    /// The larger of the two one-sided p-values: "level" at alpha when below alpha.
    pub p: f64,
    /// The (1 - 2 alpha) Welch interval of the difference, at the alpha given.
    pub interval: (f64, f64),
}

/// TOST of `x` against `y` at `margin`, with the interval at `alpha`; NaN fields when either arm
/// has fewer than two values or both have no spread.
pub fn tost(x: &[f64], y: &[f64], margin: f64, alpha: f64) -> Equivalence {
    let nan = Equivalence { p: f64::NAN, interval: (f64::NAN, f64::NAN) };
    if x.len() < 2 || y.len() < 2 || margin.is_nan() || margin <= 0.0 {
        return nan;
    }
    let (vx, vy) = (sample_variance(x) / x.len() as f64, sample_variance(y) / y.len() as f64);
    let se2 = vx + vy;
    if se2 == 0.0 {
        return nan;
    }
    let se = se2.sqrt();
    let df = se2 * se2 / (vx * vx / (x.len() - 1) as f64 + vy * vy / (y.len() - 1) as f64);
    let d = mean(x) - mean(y);
    // H0: d <= -m against d > -m, and H0: d >= m against d < m.
    let p_lower = 1.0 - t_cdf((d + margin) / se, df);
    let p_upper = t_cdf((d - margin) / se, df);
    let half = t_quantile(1.0 - alpha, df) * se;
    Equivalence { p: p_lower.max(p_upper), interval: (d - half, d + half) }
}

/// The fewest seeds per arm (equal arms, at most [`super::seeds_needed::MAX_SEEDS`]) with which
/// TOST at `margin` would show equivalence with probability `power`, if the observed difference
/// `d` and spreads are the truth: (m - |d|) / sqrt((s_x^2 + s_y^2) / n) >= t_{1 - alpha} +
/// t_{power}. `None` when |d| >= m (no seed count shows a difference at the margin to be level).
pub fn equivalence_seeds(d: f64, s_x: f64, s_y: f64, margin: f64, alpha: f64, power: f64) -> Option<usize> {
    if !(d.is_finite() && s_x.is_finite() && s_y.is_finite() && margin > 0.0) || d.abs() >= margin {
        return None;
    }
    let (vx, vy) = (s_x * s_x, s_y * s_y);
    let v = vx + vy;
    if v == 0.0 {
        return Some(2);
    }
    (2..=super::seeds_needed::MAX_SEEDS).find(|&n| {
        let nf = n as f64;
        let df = (nf - 1.0) * v * v / (vx * vx + vy * vy);
        (margin - d.abs()) / (v / nf).sqrt() >= t_quantile(1.0 - alpha, df) + t_quantile(power, df)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn close_arms_with_little_spread_are_level_and_far_ones_are_not() {
        let x = [100.0, 101.0, 99.0, 100.5, 99.5];
        let y = [100.2, 100.8, 99.1, 100.1, 99.9];
        let e = tost(&x, &y, 5.0, 0.05);
        assert!(e.p < 0.01 && e.interval.0 > -5.0 && e.interval.1 < 5.0, "{e:?}");
        let far: Vec<f64> = y.iter().map(|v| v + 10.0).collect();
        assert!(tost(&x, &far, 5.0, 0.05).p > 0.5);
        // The interval is inside the margin exactly when p < alpha.
        for shift in [0.0, 1.0, 2.0, 3.0, 4.0] {
            let z: Vec<f64> = y.iter().map(|v| v + shift).collect();
            let e = tost(&x, &z, 5.0, 0.05);
            assert_eq!(e.p < 0.05, e.interval.0 > -5.0 && e.interval.1 < 5.0, "{shift}: {e:?}");
        }
        assert!(tost(&x[..1], &y, 5.0, 0.05).p.is_nan());
    }

    #[test]
    fn equivalence_needs_more_seeds_as_the_difference_nears_the_margin() {
        let near = equivalence_seeds(4.0, 5.0, 5.0, 5.0, 0.05, 0.8).unwrap();
        let far = equivalence_seeds(0.0, 5.0, 5.0, 5.0, 0.05, 0.8).unwrap();
        assert!(near > far, "{near} {far}");
        assert_eq!(equivalence_seeds(5.0, 5.0, 5.0, 5.0, 0.05, 0.8), None);
        // d = 0, s = m: the normal approximation 2 (1.645 + 0.84)^2 = 12.4; t quantiles a little more.
        let n = equivalence_seeds(0.0, 1.0, 1.0, 1.0, 0.05, 0.8).unwrap();
        assert!((13..=15).contains(&n), "{n}");
    }
}
