//! dm_control's reward helper `rewards.tolerance`: 1 inside `[lower, upper]`, falling off outside
//! with a sigmoid of the distance to the nearest bound measured in `margin`s.

/// The shape of the fall-off outside the bounds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sigmoid {
    /// `exp(-0.5 (d * sqrt(-2 ln v))^2)`: `value_at_margin` at `d = 1`, never exactly 0.
    Gaussian,
    /// `max(0, 1 - d (1 - v))`: straight down to `value_at_margin` at `d = 1`, 0 at `d = 1 / (1 - v)`.
    Linear,
}

/// `tolerance(x, bounds = (lower, upper), margin, sigmoid, value_at_margin)` as dm_control defines it.
///
/// Inside the bounds the value is 1. With `margin == 0` it is 0 outside. Otherwise
/// `d = distance to the nearest bound / margin` goes through `sigmoid`, which is `value_at_margin`
/// at `d = 1`. Panics on `lower > upper`, a negative margin or `value_at_margin` outside `(0, 1)` for
/// the gaussian (`[0, 1)` for linear) — the same preconditions dm_control asserts.
pub fn tolerance(x: f64, lower: f64, upper: f64, margin: f64, sigmoid: Sigmoid, value_at_margin: f64) -> f64 {
    assert!(lower <= upper, "tolerance: lower bound {lower} above upper bound {upper}");
    assert!(margin >= 0.0, "tolerance: margin must be >= 0, got {margin}");
    let in_bounds = lower <= x && x <= upper;
    if margin == 0.0 {
        return if in_bounds { 1.0 } else { 0.0 };
    }
    if in_bounds {
        return 1.0;
    }
    let d = if x < lower { (lower - x) / margin } else { (x - upper) / margin };
    sigmoid_value(d, sigmoid, value_at_margin)
}

/// The sigmoid at distance `d` (in margins), scaled so that `d = 1` gives `value_at_margin`.
pub fn sigmoid_value(d: f64, sigmoid: Sigmoid, value_at_margin: f64) -> f64 {
    match sigmoid {
        Sigmoid::Gaussian => {
            assert!(
                value_at_margin > 0.0 && value_at_margin < 1.0,
                "tolerance: gaussian value_at_margin must be in (0, 1), got {value_at_margin}"
            );
            let scale = (-2.0 * value_at_margin.ln()).sqrt();
            (-0.5 * (d * scale).powi(2)).exp()
        }
        Sigmoid::Linear => {
            assert!(
                (0.0..1.0).contains(&value_at_margin),
                "tolerance: linear value_at_margin must be in [0, 1), got {value_at_margin}"
            );
            let scaled = d * (1.0 - value_at_margin);
            if scaled.abs() < 1.0 { 1.0 - scaled } else { 0.0 }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const EPS: f64 = 1e-12;

    #[test]
    fn inside_the_bounds_is_one_for_both_sigmoids() {
        for s in [Sigmoid::Gaussian, Sigmoid::Linear] {
            assert_eq!(tolerance(1.5, 1.0, 2.0, 0.5, s, 0.1), 1.0);
            assert_eq!(tolerance(1.0, 1.0, 2.0, 0.5, s, 0.1), 1.0);
            assert_eq!(tolerance(2.0, 1.0, 2.0, 0.5, s, 0.1), 1.0);
        }
    }

    #[test]
    fn zero_margin_is_a_step() {
        assert_eq!(tolerance(0.999, 1.0, 2.0, 0.0, Sigmoid::Gaussian, 0.1), 0.0);
        assert_eq!(tolerance(1.0, 1.0, 2.0, 0.0, Sigmoid::Gaussian, 0.1), 1.0);
    }

    #[test]
    fn gaussian_hits_value_at_margin_one_margin_out() {
        // Hand-computed: d = 1 -> exp(-0.5 * (-2 ln 0.1)) = 0.1.
        assert!((tolerance(0.6, 1.2, f64::INFINITY, 0.6, Sigmoid::Gaussian, 0.1) - 0.1).abs() < EPS);
        // d = 0.5 -> exp(-0.5 * 0.25 * 2 ln 10) = 10^-0.25 = 0.5623413251903491.
        assert!((tolerance(0.9, 1.2, f64::INFINITY, 0.6, Sigmoid::Gaussian, 0.1) - 0.5623413251903491).abs() < EPS);
        // d = 2 above the upper bound -> 10^-4.
        assert!((tolerance(5.0, 0.0, 1.0, 2.0, Sigmoid::Gaussian, 0.1) - 1e-4).abs() < EPS);
    }

    #[test]
    fn linear_falls_straight_to_value_at_margin_and_zero() {
        // value_at_margin 0.5, margin 0.5 below 1: x = 0.75 -> d = 0.5 -> 1 - 0.25 = 0.75.
        assert!((tolerance(0.75, 1.0, f64::INFINITY, 0.5, Sigmoid::Linear, 0.5) - 0.75).abs() < EPS);
        // d = 1 -> 0.5; d = 2 -> 0 (scaled distance reaches 1).
        assert!((tolerance(0.5, 1.0, f64::INFINITY, 0.5, Sigmoid::Linear, 0.5) - 0.5).abs() < EPS);
        assert_eq!(tolerance(0.0, 1.0, f64::INFINITY, 0.5, Sigmoid::Linear, 0.5), 0.0);
        // value_at_margin 0 (cheetah): 1 - d, zero from one margin out.
        assert!((tolerance(3.0, 10.0, f64::INFINITY, 10.0, Sigmoid::Linear, 0.0) - 0.3).abs() < EPS);
        assert_eq!(tolerance(-1.0, 10.0, f64::INFINITY, 10.0, Sigmoid::Linear, 0.0), 0.0);
    }

    #[test]
    #[should_panic(expected = "gaussian value_at_margin")]
    fn gaussian_refuses_value_at_margin_zero() {
        tolerance(0.0, 1.0, 2.0, 1.0, Sigmoid::Gaussian, 0.0);
    }
}
