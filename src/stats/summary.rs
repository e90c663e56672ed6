//! Point statistics of one sample: mean, sample standard deviation, interquartile mean.

/// The arithmetic mean; NaN for an empty sample.
pub fn mean(xs: &[f64]) -> f64 {
    if xs.is_empty() { f64::NAN } else { xs.iter().sum::<f64>() / xs.len() as f64 }
}

/// The sample standard deviation (divisor n - 1); NaN below two values.
pub fn sample_std(xs: &[f64]) -> f64 {
    if xs.len() < 2 {
        return f64::NAN;
    }
    let m = mean(xs);
    (xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (xs.len() - 1) as f64).sqrt()
}

/// The sample variance (divisor n - 1); NaN below two values.
pub fn sample_variance(xs: &[f64]) -> f64 {
    sample_std(xs).powi(2)
}

/// The interquartile mean: the mean of what is left after cutting `floor(n / 4)` values from
/// each end of the sorted sample (`scipy.stats.trim_mean(x, 0.25)`, which `rliable`'s
/// `aggregate_iqm` is). Equals the mean below four values; NaN for an empty sample.
pub fn iqm(xs: &[f64]) -> f64 {
    let mut sorted = xs.to_vec();
    sorted.sort_by(f64::total_cmp);
    let cut = xs.len() / 4;
    mean(&sorted[cut..xs.len() - cut])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sample_std_uses_n_minus_one() {
        assert_eq!(sample_std(&[1.0, 3.0]), 2f64.sqrt());
        assert!(sample_std(&[1.0]).is_nan());
    }

    #[test]
    fn iqm_cuts_a_quarter_from_each_end() {
        assert_eq!(iqm(&[100.0, 1.0, 2.0, 3.0]), 2.5);
        assert_eq!(iqm(&[1.0, 2.0, 9.0]), 4.0, "below 4 values: the mean");
        assert_eq!(iqm(&[0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 1000.0]), 3.5);
    }
}
