//! The stratified bootstrap (rliable's `StratifiedBootstrap` / `StratifiedIndependentBootstrap`):
//! runs are resampled with replacement within each stratum (a condition, or task), separately for
//! each sample, and the statistic's percentile interval is read off the resamples
//! (`np.percentile`'s linear interpolation, arch's `method='percentile'`).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A confidence interval around a point estimate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interval {
    /// The statistic on the data itself.
    pub point: f64,
    /// Lower end.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
}

impl Interval {
    /// Whether the interval lies wholly above (`Some(true)`) or below (`Some(false)`) `value`;
    /// `None` when it contains it or is NaN.
    pub fn side_of(&self, value: f64) -> Option<bool> {
        if self.lo > value {
            Some(true)
        } else if self.hi < value {
            Some(false)
        } else {
            None
        }
    }
}

/// Bootstrap settings: how many resamples, the interval's coverage, the random seed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bootstrap {
    /// Resamples (rliable's default is 50,000; the report uses [`Bootstrap::default`]'s 20,000).
    pub reps: usize,
    /// Coverage of the interval (0.95).
    pub confidence: f64,
    /// Seed of the resampling (ChaCha8), so the same data give the same interval.
    pub seed: u64,
}

impl Default for Bootstrap {
    fn default() -> Self {
        Bootstrap { reps: 20_000, confidence: 0.95, seed: 0 }
    }
}

/// A sample split into strata (one slice of runs per condition).
pub type Strata<'a> = &'a [&'a [f64]];

fn resample(rng: &mut ChaCha8Rng, strata: Strata<'_>, into: &mut [Vec<f64>]) {
    for (stratum, out) in strata.iter().zip(into.iter_mut()) {
        out.clear();
        out.extend((0..stratum.len()).map(|_| stratum[rng.gen_range(0..stratum.len())]));
    }
}

/// The `q` quantile (0..=1) of `sorted` with linear interpolation between order statistics.
pub fn percentile_of_sorted(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let h = (sorted.len() - 1) as f64 * q;
    let (i, frac) = (h.floor() as usize, h - h.floor());
    if i + 1 >= sorted.len() { sorted[sorted.len() - 1] } else { sorted[i] + frac * (sorted[i + 1] - sorted[i]) }
}

impl Bootstrap {
    fn interval(&self, point: f64, mut values: Vec<f64>) -> Interval {
        values.retain(|v| !v.is_nan());
        values.sort_by(f64::total_cmp);
        let tail = (1.0 - self.confidence) / 2.0;
        Interval { point, lo: percentile_of_sorted(&values, tail), hi: percentile_of_sorted(&values, 1.0 - tail) }
    }

    /// The interval of `stat` over one stratified sample. `stat` sees the (resampled) strata.
    /// NaN ends for an empty stratum.
    pub fn ci(&self, strata: Strata<'_>, stat: impl Fn(&[Vec<f64>]) -> f64) -> Interval {
        let original: Vec<Vec<f64>> = strata.iter().map(|s| s.to_vec()).collect();
        let point = stat(&original);
        if strata.iter().any(|s| s.is_empty()) {
            return Interval { point, lo: f64::NAN, hi: f64::NAN };
        }
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        let mut buffer = original.clone();
        let values = (0..self.reps)
            .map(|_| {
                resample(&mut rng, strata, &mut buffer);
                stat(&buffer)
            })
            .collect();
        self.interval(point, values)
    }

    /// The interval of `stat(x, y)` over two stratified samples resampled independently of each
    /// other (differences, probability of improvement).
    pub fn ci_two(&self, x: Strata<'_>, y: Strata<'_>, stat: impl Fn(&[Vec<f64>], &[Vec<f64>]) -> f64) -> Interval {
        let (ox, oy): (Vec<Vec<f64>>, Vec<Vec<f64>>) =
            (x.iter().map(|s| s.to_vec()).collect(), y.iter().map(|s| s.to_vec()).collect());
        let point = stat(&ox, &oy);
        if x.iter().chain(y).any(|s| s.is_empty()) {
            return Interval { point, lo: f64::NAN, hi: f64::NAN };
        }
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        let (mut bx, mut by) = (ox.clone(), oy.clone());
        let values = (0..self.reps)
            .map(|_| {
                resample(&mut rng, x, &mut bx);
                resample(&mut rng, y, &mut by);
                stat(&bx, &by)
            })
            .collect();
        self.interval(point, values)
    }
}

/// The mean of every value of every stratum.
pub fn pooled_mean(strata: &[Vec<f64>]) -> f64 {
    let n: usize = strata.iter().map(Vec::len).sum();
    strata.iter().flatten().sum::<f64>() / n as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn three_values_give_their_range() {
        // With 3 runs the all-smallest resample has probability 1/27 > 2.5 %, so the 95 % percentile
        // interval of the mean is exactly [min, max].
        let x = [1.0, 5.0, 9.0];
        let ci = Bootstrap::default().ci(&[&x], pooled_mean);
        assert_eq!((ci.point, ci.lo, ci.hi), (5.0, 1.0, 9.0));
    }

    #[test]
    fn the_same_seed_gives_the_same_interval_and_another_seed_another() {
        let x = [1.0, 2.0, 4.0, 8.0, 16.0, 3.0, 7.0];
        let b = Bootstrap::default();
        assert_eq!(b.ci(&[&x], pooled_mean), b.ci(&[&x], pooled_mean));
        assert_ne!(b.ci(&[&x], pooled_mean), Bootstrap { seed: 1, ..b }.ci(&[&x], pooled_mean));
    }

    #[test]
    fn percentiles_interpolate_linearly() {
        let s = [0.0, 10.0, 20.0, 30.0, 40.0];
        assert_eq!(percentile_of_sorted(&s, 0.5), 20.0);
        assert_eq!(percentile_of_sorted(&s, 0.1), 4.0);
        assert_eq!(percentile_of_sorted(&s, 1.0), 40.0);
    }
}
