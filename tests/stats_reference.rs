//! The report's statistics against reference values from `rliable` and `scipy`
//! (`scripts/stats_reference.py` -> `tests/data/stats_reference.json`, computed once; no Python
//! here).
//!
//! Exact quantities match to rounding. Bootstrap intervals are Monte Carlo on both sides (numpy
//! there, ChaCha8 here, different draws), so their ends must agree within a tolerance: 4 % of the
//! pooled range for means and differences, 0.06 for the probability of improvement. With 3 to
//! 10 runs the bootstrap distributions are lumpy, so an end can sit on either side of a lump.

use mmrl::stats::bootstrap::pooled_mean;
use mmrl::stats::{Bootstrap, Interval, iqm, mean, probability_of_improvement, sample_std, welch};
use serde_json::Value;

fn cases() -> Vec<Value> {
    let text = include_str!("data/stats_reference.json");
    let v: Value = serde_json::from_str(text).expect("reference JSON");
    v["cases"].as_array().expect("cases").clone()
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array().expect("array").iter().map(|x| x.as_f64().expect("number")).collect()
}

fn close(what: &str, got: f64, want: f64, tol: f64) {
    assert!((got - want).abs() <= tol, "{what}: got {got}, reference {want} (tolerance {tol})");
}

fn close_interval(what: &str, got: Interval, want: &Value, tol: f64) {
    close(&format!("{what} point"), got.point, want["point"].as_f64().unwrap(), 1e-9);
    close(&format!("{what} lower end"), got.lo, want["lo"].as_f64().unwrap(), tol);
    close(&format!("{what} upper end"), got.hi, want["hi"].as_f64().unwrap(), tol);
}

#[test]
fn exact_statistics_match_scipy_and_rliable() {
    for case in cases() {
        let name = case["name"].as_str().unwrap();
        let (x, y) = (floats(&case["x"]), floats(&case["y"]));
        close(&format!("{name}: mean"), mean(&x), case["mean_x"].as_f64().unwrap(), 1e-9);
        close(&format!("{name}: sample std"), sample_std(&x), case["std_x"].as_f64().unwrap(), 1e-9);
        close(&format!("{name}: IQM"), iqm(&x), case["iqm_x"].as_f64().unwrap(), 1e-9);
        let w = welch(&x, &y);
        close(&format!("{name}: Welch t"), w.t, case["welch_t"].as_f64().unwrap(), 1e-9);
        close(&format!("{name}: Welch df"), w.df, case["welch_df"].as_f64().unwrap(), 1e-9);
        close(&format!("{name}: Welch p"), w.p, case["welch_p"].as_f64().unwrap(), 1e-9);
        let poi = probability_of_improvement(std::slice::from_ref(&x), std::slice::from_ref(&y));
        close(&format!("{name}: P(X > Y)"), poi, case["improvement"].as_f64().unwrap(), 1e-12);
    }
}

#[test]
fn bootstrap_intervals_match_rliable_within_monte_carlo_error() {
    let b = Bootstrap { reps: 50_000, ..Bootstrap::default() };
    for case in cases() {
        let name = case["name"].as_str().unwrap();
        let (x, y) = (floats(&case["x"]), floats(&case["y"]));
        let pooled: Vec<f64> = x.iter().chain(&y).copied().collect();
        let range = pooled.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
            - pooled.iter().cloned().fold(f64::INFINITY, f64::min);
        let tol = 0.04 * range;
        close_interval(&format!("{name}: mean CI"), b.ci(&[&x], pooled_mean), &case["mean_ci_x"], tol);
        close_interval(
            &format!("{name}: difference CI"),
            b.ci_two(&[&x], &[&y], |a, c| pooled_mean(a) - pooled_mean(c)),
            &case["difference_ci"],
            tol,
        );
        close_interval(
            &format!("{name}: P(X > Y) CI"),
            b.ci_two(&[&x], &[&y], probability_of_improvement),
            &case["improvement_ci"],
            0.06,
        );
        if let Some(want) = case.get("iqm_ci_x") {
            close_interval(&format!("{name}: IQM CI"), b.ci(&[&x], |s| iqm(&s[0])), want, tol);
        }
    }
}
