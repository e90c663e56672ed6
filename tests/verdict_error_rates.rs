//! How often the report's verdicts are wrong, on simulated studies with known truth (tens of
//! thousands each, seconds in release): the fixed-sample rule (`stats::verdict`: Welch's test at
//! alpha decides) and the sequential rule (`stats::SequentialPlan`, looks that cannot decide spend
//! nothing) must decide a difference that is not there at most alpha of the time, at 3..20 seeds
//! per arm, with normal, unequal-variance and skewed (lognormal) data; the equivalence verdict
//! must call a difference of exactly the margin "level" at most alpha of the time; Holm's
//! correction must hold a study's family of pairs at alpha; and each rule must decide a large
//! effect. "At most alpha" allows three standard errors of the simulation (0.0046 at 20,000
//! studies). Run with `--nocapture` for the table in docs/guides/statistics.md.

use mmrl::stats::{ImpossibleLooks, SequentialPlan, Spending, Verdict, holm, verdict};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, LogNormal, Normal};

const ALPHA: f64 = 0.05;
const STUDIES: usize = 20_000;

/// The largest simulated rate that is still "at most alpha": alpha plus 3 standard errors.
fn bound(studies: usize) -> f64 {
    ALPHA + 3.0 * (ALPHA * (1.0 - ALPHA) / studies as f64).sqrt()
}

/// The data-generating cases: both arms from one distribution but for the stated difference.
#[derive(Clone, Copy, Debug)]
enum Data {
    /// N(0, 1) in both arms.
    Normal,
    /// N(0, 1) in X, N(0, 3^2) in Y.
    UnequalVariance,
    /// LogNormal(0, 1) in both arms (skewness 6.2).
    Lognormal,
}

impl Data {
    const ALL: [Data; 3] = [Data::Normal, Data::UnequalVariance, Data::Lognormal];

    /// `n` values of arm X (`x = true`) or Y, X shifted by `shift`.
    fn draw(self, rng: &mut ChaCha8Rng, n: usize, x: bool, shift: f64) -> Vec<f64> {
        let normal = Normal::new(0.0, 1.0).unwrap();
        let lognormal = LogNormal::new(0.0, 1.0).unwrap();
        let shift = if x { shift } else { 0.0 };
        (0..n)
            .map(|_| {
                shift
                    + match self {
                        Data::Normal => normal.sample(rng),
                        Data::UnequalVariance => normal.sample(rng) * if x { 1.0 } else { 3.0 },
                        Data::Lognormal => lognormal.sample(rng),
                    }
            })
            .collect()
    }
}

/// The share of `STUDIES` simulated n-v-n studies (X shifted by `shift`) whose verdict `hit` says.
fn rate(data: Data, n: usize, shift: f64, margin: Option<f64>, hit: impl Fn(Verdict) -> bool) -> f64 {
    let mut rng = ChaCha8Rng::seed_from_u64(20_261_225 + n as u64);
    let hits = (0..STUDIES)
        .filter(|_| {
            let x = data.draw(&mut rng, n, true, shift);
            let y = data.draw(&mut rng, n, false, 0.0);
            hit(verdict(&x, &y, ALPHA, margin))
        })
        .count();
    hits as f64 / STUDIES as f64
}

const SEEDS: [usize; 8] = [3, 4, 5, 7, 10, 12, 15, 20];

#[test]
fn the_fixed_sample_rule_decides_a_difference_that_is_not_there_at_most_alpha_of_the_time() {
    let wrong = |v: Verdict| matches!(v, Verdict::Ahead | Verdict::Behind);
    eprintln!("fixed-sample rule, no true difference: share of {STUDIES} studies decided ahead / behind");
    eprintln!("| n per arm | normal | unequal variances (1 vs 3) | lognormal |");
    for n in SEEDS {
        let rates: Vec<f64> = Data::ALL.iter().map(|&d| rate(d, n, 0.0, None, wrong)).collect();
        eprintln!("| {n} | {:.4} | {:.4} | {:.4} |", rates[0], rates[1], rates[2]);
        for (d, r) in Data::ALL.iter().zip(&rates) {
            assert!(*r <= bound(STUDIES), "{d:?} at n = {n}: {r}");
        }
        if n == 3 {
            assert!(rates.iter().all(|&r| r == 0.0), "3 v 3 cannot decide: {rates:?}");
        }
    }
    // It does decide a large effect (2 sd at 10 v 10: Welch's power is about 0.99).
    let power = rate(Data::Normal, 10, 2.0, None, |v| v == Verdict::Ahead);
    eprintln!("power at 2 sd, 10 v 10: {power:.4}");
    assert!(power > 0.95, "{power}");
}

#[test]
fn the_equivalence_verdict_calls_a_difference_of_the_margin_level_at_most_alpha_of_the_time() {
    let level = |v: Verdict| matches!(v, Verdict::Level { .. });
    eprintln!("equivalence (TOST at alpha), true difference = the margin (1 sd): share called level");
    eprintln!("| n per arm | normal | unequal variances (1 vs 3) | lognormal |");
    for n in SEEDS {
        let rates: Vec<f64> = Data::ALL.iter().map(|&d| rate(d, n, 1.0, Some(1.0), level)).collect();
        eprintln!("| {n} | {:.4} | {:.4} | {:.4} |", rates[0], rates[1], rates[2]);
        for (d, r) in Data::ALL.iter().zip(&rates) {
            assert!(*r <= bound(STUDIES), "{d:?} at n = {n}: {r}");
        }
    }
    // ... and the other side of the margin.
    let below = rate(Data::Normal, 10, -1.0, Some(1.0), level);
    assert!(below <= bound(STUDIES), "{below}");
    // Equal arms are shown level within 1 sd at 20 v 20 most of the time (about 0.85).
    let power = rate(Data::Normal, 20, 0.0, Some(1.0), level);
    eprintln!("equivalence power, no difference, margin 1 sd, 20 v 20: {power:.4}");
    assert!(power > 0.7, "{power}");
}

/// The share of `STUDIES` simulated sequential studies (X shifted by `shift`) decided ahead or
/// behind at any look of `plan`.
fn sequential_rate(plan: &SequentialPlan, data: Data, shift: f64) -> f64 {
    let mut rng = ChaCha8Rng::seed_from_u64(20_261_226);
    let n = *plan.stages.last().unwrap();
    let decided = (0..STUDIES)
        .filter(|_| {
            let x = data.draw(&mut rng, n, true, shift);
            let y = data.draw(&mut rng, n, false, 0.0);
            plan.stages.iter().enumerate().any(|(k, &s)| plan.look(k, &x[..s], &y[..s]).decided.is_some())
        })
        .count();
    decided as f64 / STUDIES as f64
}

#[test]
fn the_sequential_rule_holds_alpha_over_its_looks_and_spends_nothing_where_it_cannot_decide() {
    eprintln!("sequential rule, no true difference: share of {STUDIES} studies decided at any look");
    eprintln!("| looks | spending | normal | unequal variances (1 vs 3) | lognormal |");
    for stages in [vec![3, 5, 7, 10], vec![3, 4, 5], vec![5, 10, 15, 20]] {
        for spending in [Spending::Pocock, Spending::OBrienFleming] {
            let plan = SequentialPlan::new(stages.clone(), ALPHA, spending).unwrap();
            let rates: Vec<f64> = Data::ALL.iter().map(|&d| sequential_rate(&plan, d, 0.0)).collect();
            eprintln!("| {stages:?} | {} | {:.4} | {:.4} | {:.4} |", spending.name(), rates[0], rates[1], rates[2]);
            for (d, r) in Data::ALL.iter().zip(&rates) {
                // Welch's test itself is slightly liberal at 5 v 5 with 9:1 variances (its
                // Satterthwaite df overstates the information; about 0.053 at alpha 0.05). A plan
                // whose only decidable look is 5 v 5 (3, 4, 5 with O'Brien-Fleming: 3 v 3 and 4 v 4
                // cannot reach their levels and carry them on) inherits it: that one case is held
                // to 0.06 and named in docs/guides/statistics.md, every other to alpha.
                let limit = match (d, stages.as_slice(), spending) {
                    (Data::UnequalVariance, [3, 4, 5], Spending::OBrienFleming) => 0.06,
                    _ => bound(STUDIES),
                };
                assert!(*r <= limit, "{stages:?} {spending:?} {d:?}: {r}");
            }
        }
    }
    // Carrying the first look's alpha (3 v 3 cannot decide) buys power at the later looks.
    let carry = SequentialPlan::new(vec![3, 5, 7, 10], ALPHA, Spending::Pocock).unwrap();
    let spend = carry.clone().with_impossible(ImpossibleLooks::Spend);
    let (with_carry, with_spend) =
        (sequential_rate(&carry, Data::Normal, 1.2), sequential_rate(&spend, Data::Normal, 1.2));
    eprintln!("power at 1.2 sd by look 4 (3, 5, 7, 10; Pocock): carry {with_carry:.4}, spend {with_spend:.4}");
    assert!(with_carry > with_spend, "{with_carry} vs {with_spend}");
    assert!(carry.level(0) == 0.0 && spend.level(0) > 0.0);
}

#[test]
fn holm_holds_a_study_of_pairs_at_alpha_where_per_pair_verdicts_do_not() {
    // A focus arm against four others, no true difference anywhere, 10 v 10: a study with any
    // false decision among its four pairs.
    let mut rng = ChaCha8Rng::seed_from_u64(20_261_227);
    let n = 10;
    let (mut any_per_pair, mut any_holm) = (0usize, 0usize);
    for _ in 0..STUDIES {
        let focus = Data::Lognormal.draw(&mut rng, n, true, 0.0);
        let mut ps = Vec::new();
        let mut decided = Vec::new();
        for _ in 0..4 {
            let other = Data::Lognormal.draw(&mut rng, n, false, 0.0);
            ps.push(mmrl::stats::welch(&focus, &other).p);
            decided.push(matches!(verdict(&focus, &other, ALPHA, None), Verdict::Ahead | Verdict::Behind));
        }
        any_per_pair += usize::from(decided.iter().any(|&d| d));
        any_holm += usize::from(holm(&ps).iter().any(|&p| p < ALPHA));
    }
    let (per_pair, with_holm) = (any_per_pair as f64 / STUDIES as f64, any_holm as f64 / STUDIES as f64);
    eprintln!(
        "four null pairs with one focus, 10 v 10 lognormal: any false decision {per_pair:.4}, with Holm {with_holm:.4}"
    );
    assert!(with_holm <= bound(STUDIES), "{with_holm}");
    assert!(per_pair > 0.08, "four pairs at alpha each make more false decisions: {per_pair}");
}
