//! Planning before running: from a pilot's spreads, the seeds per arm a design needs, or what a
//! seed budget can decide. With n seeds per arm and sample stds s_x, s_y, Welch's statistic for a
//! true difference e is about e / sqrt((s_x^2 + s_y^2) / n) on the Welch-Satterthwaite degrees of
//! freedom, so (the normal-approximation rule with t quantiles, as in [`super::seeds_needed`](mod@super::seeds_needed)):
//! - to tell apart an effect e at two-sided alpha with power 1 - beta: e / se >= t_{1-alpha/2} + t_{1-beta};
//! - to show "level within +-m" by TOST when the true difference is e (|e| < m):
//!   (m - |e|) / se >= t_{1-alpha} + t_{1-beta}.
//!
//! The sequential rule's power is simulated ([`sequential_power`]): normal arms with the pilot's
//! stds, the plan's looks as `SequentialPlan::look` takes them.

use super::sequential::SequentialPlan;
use super::special::t_quantile;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Welch-Satterthwaite degrees of freedom at n per arm with stds `s_x`, `s_y`.
fn df(n: usize, s_x: f64, s_y: f64) -> f64 {
    let (vx, vy) = (s_x * s_x, s_y * s_y);
    let v = vx + vy;
    if vx * vx + vy * vy == 0.0 { (2 * n - 2) as f64 } else { (n as f64 - 1.0) * v * v / (vx * vx + vy * vy) }
}

/// The smallest difference that `n` seeds per arm tell apart with probability `power` at
/// two-sided `alpha`: (t_{1-alpha/2} + t_{power}) sqrt((s_x^2 + s_y^2) / n).
pub fn smallest_effect(n: usize, s_x: f64, s_y: f64, alpha: f64, power: f64) -> f64 {
    let d = df(n, s_x, s_y);
    (t_quantile(1.0 - alpha / 2.0, d) + t_quantile(power, d)) * ((s_x * s_x + s_y * s_y) / n as f64).sqrt()
}

/// The smallest margin within which `n` seeds per arm show two arms whose true difference is `e`
/// "level" with probability `power` (TOST at `alpha`): |e| + (t_{1-alpha} + t_{power}) se.
pub fn smallest_margin(n: usize, e: f64, s_x: f64, s_y: f64, alpha: f64, power: f64) -> f64 {
    let d = df(n, s_x, s_y);
    e.abs() + (t_quantile(1.0 - alpha, d) + t_quantile(power, d)) * ((s_x * s_x + s_y * s_y) / n as f64).sqrt()
}

/// The simulated chance that `plan` decides X ahead when X's mean exceeds Y's by `effect`, arms
/// normal with stds `s_x` and `s_y` (`studies` simulated studies, seeded), and the mean seeds per
/// arm a study trains (it stops at the look that decides it).
pub fn sequential_power(plan: &SequentialPlan, effect: f64, s_x: f64, s_y: f64, studies: usize) -> (f64, f64) {
    let mut rng = ChaCha8Rng::seed_from_u64(20_261_225);
    let (nx, ny) = (Normal::new(effect, s_x.max(1e-12)).unwrap(), Normal::new(0.0, s_y.max(1e-12)).unwrap());
    let n = *plan.stages.last().expect("a plan has stages");
    let (mut decided, mut seeds) = (0usize, 0usize);
    for _ in 0..studies {
        let x: Vec<f64> = (0..n).map(|_| nx.sample(&mut rng)).collect();
        let y: Vec<f64> = (0..n).map(|_| ny.sample(&mut rng)).collect();
        let at =
            plan.stages.iter().enumerate().find_map(|(k, &s)| plan.look(k, &x[..s], &y[..s]).decided.map(|d| (s, d)));
        match at {
            Some((s, ahead)) => {
                decided += usize::from(ahead);
                seeds += s;
            }
            None => seeds += n,
        }
    }
    (decided as f64 / studies as f64, seeds as f64 / studies as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stats::{Spending, seeds_needed};

    #[test]
    fn the_smallest_effect_at_n_seeds_is_what_n_seeds_need() {
        for n in [5, 10, 20] {
            let e = smallest_effect(n, 10.0, 15.0, 0.05, 0.8);
            let need = seeds_needed(e * 1.0001, 10.0, 15.0, 0.05, 0.8).powered.unwrap();
            assert_eq!(need, n, "{n}: {e}");
        }
        assert!(smallest_margin(10, 2.0, 1.0, 1.0, 0.05, 0.8) > 2.0);
    }

    #[test]
    fn the_sequential_plan_has_about_its_power_and_stops_early_on_large_effects() {
        let plan = SequentialPlan::new(vec![3, 5, 7, 10], 0.05, Spending::Pocock).unwrap();
        let (power, seeds) = sequential_power(&plan, 3.0, 1.0, 1.0, 2000);
        assert!(power > 0.95 && seeds < 6.0, "{power} {seeds}");
        let (null, _) = sequential_power(&plan, 0.0, 1.0, 1.0, 2000);
        assert!(null < 0.05, "{null}");
    }
}
