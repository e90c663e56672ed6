//! Welch's unequal-variances t-test (Welch 1947), two-sided: `scipy.stats.ttest_ind(x, y,
//! equal_var=False)`.

use super::special::t_two_sided_p;
use super::summary::{mean, sample_variance};

/// The outcome of Welch's test of mean(x) = mean(y).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Welch {
    /// The t statistic, (mean x - mean y) / sqrt(s_x^2 / n_x + s_y^2 / n_y).
    pub t: f64,
    /// The Welch-Satterthwaite degrees of freedom.
    pub df: f64,
    /// The two-sided p-value.
    pub p: f64,
}

/// Welch's t-test of `x` against `y`; NaN fields when either has fewer than two values or both
/// have no spread.
pub fn welch(x: &[f64], y: &[f64]) -> Welch {
    let nan = Welch { t: f64::NAN, df: f64::NAN, p: f64::NAN };
    if x.len() < 2 || y.len() < 2 {
        return nan;
    }
    let (vx, vy) = (sample_variance(x) / x.len() as f64, sample_variance(y) / y.len() as f64);
    let se2 = vx + vy;
    if se2 == 0.0 {
        return nan;
    }
    let t = (mean(x) - mean(y)) / se2.sqrt();
    let df = se2 * se2 / (vx * vx / (x.len() - 1) as f64 + vy * vy / (y.len() - 1) as f64);
    Welch { t, df, p: t_two_sided_p(t, df) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_samples_give_p_one_and_a_sign_follows_the_difference() {
        let w = welch(&[1.0, 2.0, 3.0], &[1.0, 2.0, 3.0]);
        assert_eq!(w.t, 0.0);
        assert!((w.p - 1.0).abs() < 1e-12);
        assert!(welch(&[5.0, 6.0, 7.0], &[1.0, 2.0, 3.0]).t > 0.0);
        assert!(welch(&[1.0], &[1.0, 2.0]).p.is_nan());
    }
}
