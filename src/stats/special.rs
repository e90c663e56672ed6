//! Special functions behind the t-test: log-gamma, the regularised incomplete beta function and
//! Student's t distribution (its two-sided tail and its quantiles).

/// ln Γ(x) for x > 0 (Lanczos' approximation, g = 7, nine terms; relative error about 1e-15).
pub fn ln_gamma(x: f64) -> f64 {
    const G: f64 = 7.0;
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Reflection: Γ(x) Γ(1 - x) = π / sin(πx).
        return (std::f64::consts::PI / (std::f64::consts::PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let t = x + G + 0.5;
    let sum = C[1..].iter().enumerate().fold(C[0], |acc, (i, c)| acc + c / (x + i as f64 + 1.0));
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + sum.ln()
}

/// The regularised incomplete beta function I_x(a, b) for a, b > 0 and x in [0, 1], from its
/// continued fraction (modified Lentz), using I_x(a, b) = 1 - I_{1-x}(b, a) where that converges
/// faster.
pub fn incomplete_beta(x: f64, a: f64, b: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    if x > (a + 1.0) / (a + b + 2.0) {
        return 1.0 - incomplete_beta(1.0 - x, b, a);
    }
    let ln_front = a * x.ln() + b * (1.0 - x).ln() - (ln_gamma(a) + ln_gamma(b) - ln_gamma(a + b)) - a.ln();
    ln_front.exp() * beta_fraction(x, a, b)
}

/// 1 / (1 + d1 / (1 + d2 / (1 + ...))), the continued fraction of I_x(a, b), by Lentz's method.
fn beta_fraction(x: f64, a: f64, b: f64) -> f64 {
    const TINY: f64 = 1e-300;
    let guard = |v: f64| if v.abs() < TINY { TINY } else { v };
    let (mut c, mut d) = (1.0, 1.0 / guard(1.0 - (a + b) * x / (a + 1.0)));
    let mut f = d;
    for m in 1..10_000 {
        let m = m as f64;
        // Even term d_{2m}, then odd term d_{2m+1}.
        for coefficient in [
            m * (b - m) * x / ((a + 2.0 * m - 1.0) * (a + 2.0 * m)),
            -(a + m) * (a + b + m) * x / ((a + 2.0 * m) * (a + 2.0 * m + 1.0)),
        ] {
            d = 1.0 / guard(1.0 + coefficient * d);
            c = guard(1.0 + coefficient / c);
            f *= c * d;
        }
        if (c * d - 1.0).abs() < 1e-16 {
            break;
        }
    }
    f
}

/// P(|T| >= |t|) for Student's t with `df` degrees of freedom (df > 0, not necessarily whole).
pub fn t_two_sided_p(t: f64, df: f64) -> f64 {
    if t.is_nan() || df.is_nan() {
        return f64::NAN;
    }
    if t.is_infinite() {
        return 0.0;
    }
    // Both forms of the same tail; each argument is computed directly from t^2 (not as 1 - the
    // other), so small |t| keeps its precision.
    let (t2, y) = (t * t, t * t / (df + t * t));
    if y < 0.5 { 1.0 - incomplete_beta(y, 0.5, df / 2.0) } else { incomplete_beta(df / (df + t2), df / 2.0, 0.5) }
}

/// P(T <= t) for Student's t with `df` degrees of freedom.
pub fn t_cdf(t: f64, df: f64) -> f64 {
    if t.is_nan() || df.is_nan() {
        return f64::NAN;
    }
    let y = t * t / (df + t * t);
    if y < 0.5 {
        // 1/2 +- half the central mass, exact near zero.
        0.5 + t.signum() * 0.5 * incomplete_beta(y, 0.5, df / 2.0)
    } else {
        let tail = t_two_sided_p(t, df) / 2.0;
        if t >= 0.0 { 1.0 - tail } else { tail }
    }
}

/// The `q` quantile (0 < q < 1) of Student's t with `df` degrees of freedom, by bisection on
/// [`t_cdf`] to 1e-12.
pub fn t_quantile(q: f64, df: f64) -> f64 {
    bisect(|t| t_cdf(t, df), q, (-1e6, 1e6), 1e-12)
}

/// The x in `range` where the increasing `cdf` reaches `q`, by bisection to `tolerance`.
fn bisect(cdf: impl Fn(f64) -> f64, q: f64, range: (f64, f64), tolerance: f64) -> f64 {
    let (mut lo, mut hi) = range;
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if cdf(mid) < q {
            lo = mid
        } else {
            hi = mid
        }
        if hi - lo < tolerance {
            break;
        }
    }
    0.5 * (lo + hi)
}

/// The standard normal distribution function Phi(x): erf's Taylor series for |x| / sqrt(2) < 1.8,
/// erfc's continued fraction (Lentz) beyond; absolute error about 1e-15.
pub fn normal_cdf(x: f64) -> f64 {
    if x.is_nan() {
        return f64::NAN;
    }
    let z = x.abs() / std::f64::consts::SQRT_2;
    let erfc = if z < 1.8 { 1.0 - erf_series(z) } else { erfc_fraction(z) };
    if x >= 0.0 { 1.0 - 0.5 * erfc } else { 0.5 * erfc }
}

/// erf(z) = 2 / sqrt(pi) sum_n (-1)^n z^(2n+1) / (n! (2n + 1)).
fn erf_series(z: f64) -> f64 {
    let (mut term, mut sum) = (z, z);
    for n in 1..200 {
        term *= -z * z / n as f64;
        let add = term / (2 * n + 1) as f64;
        sum += add;
        if add.abs() < 1e-17 * sum.abs() {
            break;
        }
    }
    2.0 / std::f64::consts::PI.sqrt() * sum
}

/// erfc(z) = exp(-z^2) / sqrt(pi) / (z + (1/2) / (z + 1 / (z + (3/2) / (z + ...)))), z > 0.
fn erfc_fraction(z: f64) -> f64 {
    const TINY: f64 = 1e-300;
    let guard = |v: f64| if v.abs() < TINY { TINY } else { v };
    let (mut f, mut c, mut d) = (guard(z), guard(z), 0.0);
    for n in 1..10_000 {
        let a = n as f64 / 2.0;
        d = 1.0 / guard(z + a * d);
        c = guard(z + a / c);
        let delta = c * d;
        f *= delta;
        if (delta - 1.0).abs() < 1e-16 {
            break;
        }
    }
    (-z * z).exp() / std::f64::consts::PI.sqrt() / f
}

/// The `q` quantile (0 < q < 1) of the standard normal, by bisection on [`normal_cdf`].
pub fn normal_quantile(q: f64) -> f64 {
    bisect(normal_cdf, q, (-40.0, 40.0), 1e-13)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ln_gamma_matches_factorials() {
        for (n, fact) in [(1.0, 1.0), (2.0, 1.0), (5.0, 24.0), (11.0, 3_628_800.0f64)] {
            assert!((ln_gamma(n) - fact.ln()).abs() < 1e-12, "{n}");
        }
        assert!((ln_gamma(0.5) - std::f64::consts::PI.sqrt().ln()).abs() < 1e-12);
    }

    #[test]
    fn t_with_one_degree_of_freedom_is_cauchy() {
        // Cauchy: P(T <= t) = 1/2 + atan(t) / π.
        for t in [-3.0, -0.5, 0.0, 0.7, 4.0f64] {
            let exact = 0.5 + t.atan() / std::f64::consts::PI;
            assert!((t_cdf(t, 1.0) - exact).abs() < 1e-12, "{t}");
        }
    }

    #[test]
    fn quantiles_invert_the_cdf() {
        for df in [1.0, 2.5, 4.0, 30.0] {
            for q in [0.025, 0.5, 0.8, 0.975] {
                assert!((t_cdf(t_quantile(q, df), df) - q).abs() < 1e-10, "{df} {q}");
            }
        }
        // The textbook two-sided 95 % critical value at 2 degrees of freedom.
        assert!((t_quantile(0.975, 2.0) - 4.302_652_729_7).abs() < 1e-8);
    }

    #[test]
    fn the_normal_distribution_matches_its_tables() {
        assert_eq!(normal_cdf(0.0), 0.5);
        for (x, phi) in [
            (1.0, 0.841_344_746_068_542_9),
            (1.959_963_984_540_054, 0.975),
            (-3.0, 0.001_349_898_031_630_094_6),
            (5.0, 0.999_999_713_348_428_1),
        ] {
            assert!((normal_cdf(x) - phi).abs() < 1e-13, "{x}: {}", normal_cdf(x));
        }
        assert!((normal_quantile(0.975) - 1.959_963_984_540_054).abs() < 1e-10);
    }
}
