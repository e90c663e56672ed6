//! The probability of improvement P(X > Y) (rliable's `probability_of_improvement`): per
//! stratum the Mann-Whitney U statistic of X over Y divided by n_x n_y (ties count a half),
//! averaged over strata.

/// P(X > Y), averaged over the strata `x[i]` against `y[i]`: the chance that a run of X drawn
/// at random scores higher than one of Y. NaN when a stratum is empty.
pub fn probability_of_improvement(x: &[Vec<f64>], y: &[Vec<f64>]) -> f64 {
    let per_stratum: Vec<f64> = x
        .iter()
        .zip(y)
        .map(|(xs, ys)| {
            if xs.is_empty() || ys.is_empty() {
                return f64::NAN;
            }
            let wins: f64 = xs
                .iter()
                .flat_map(|a| {
                    ys.iter().map(move |b| {
                        if a > b {
                            1.0
                        } else if a == b {
                            0.5
                        } else {
                            0.0
                        }
                    })
                })
                .sum();
            wins / (xs.len() * ys.len()) as f64
        })
        .collect();
    per_stratum.iter().sum::<f64>() / per_stratum.len() as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_wins_and_half_ties() {
        assert_eq!(probability_of_improvement(&[vec![3.0, 4.0]], &[vec![1.0, 2.0]]), 1.0);
        assert_eq!(probability_of_improvement(&[vec![1.0]], &[vec![1.0]]), 0.5);
        assert_eq!(probability_of_improvement(&[vec![2.0, 0.0]], &[vec![1.0, 2.0]]), 0.375);
        // Two strata: 1 and 0 average to a half.
        assert_eq!(probability_of_improvement(&[vec![5.0], vec![0.0]], &[vec![1.0], vec![1.0]]), 0.5);
    }
}
