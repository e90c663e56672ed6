//! Holm's step-down correction (Holm 1979) across a family of tests: the adjusted p of the i-th
//! smallest of m p-values is max over j <= i of (m - j + 1) p_(j), at most 1. Deciding where the
//! adjusted p is below alpha keeps the chance of any false decision in the family at or under
//! alpha, whatever the dependence between the tests.

/// Holm-adjusted p-values, in the order of `p` (NaN stays NaN and does not count in the family).
pub fn holm(p: &[f64]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..p.len()).filter(|&i| !p[i].is_nan()).collect();
    order.sort_by(|&a, &b| p[a].total_cmp(&p[b]));
    let m = order.len();
    let mut adjusted = vec![f64::NAN; p.len()];
    let mut running: f64 = 0.0;
    for (rank, &i) in order.iter().enumerate() {
        running = running.max(((m - rank) as f64 * p[i]).min(1.0));
        adjusted[i] = running;
    }
    adjusted
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn holm_matches_its_definition() {
        // statsmodels' multipletests([0.01, 0.04, 0.03, 0.2], method="holm"): 0.04, 0.09, 0.09, 0.2.
        let a = holm(&[0.01, 0.04, 0.03, 0.2]);
        let want = [0.04, 0.09, 0.09, 0.2];
        assert!(a.iter().zip(want).all(|(x, y)| (x - y).abs() < 1e-12), "{a:?}");
        let b = holm(&[0.5, f64::NAN, 0.6]);
        assert!(b[1].is_nan() && (b[0] - 1.0).abs() < 1e-12 && (b[2] - 1.0).abs() < 1e-12, "{b:?}");
        assert!(holm(&[]).is_empty());
    }
}
