//! Statistics for study reports, after Agarwal et al. 2021 ("Deep Reinforcement Learning at the
//! Edge of the Statistical Precipice", the `rliable` library) and Welch (1947).
//!
//! Pure functions of `f64` slices, no I/O, no burn: the report (`experiment::report`) calls them
//! per cell (a variant in a condition, one value per seed) and per pair of variants.
//! Everything random is seeded ([`Bootstrap::seed`]), so a report is deterministic.
//! Reference values for fixed inputs come from `rliable` / `scipy`
//! (`scripts/stats_reference.py` -> `tests/data/stats_reference.json`, checked by
//! `tests/stats_reference.rs`).
//!
//! Files: [`summary`] (mean, sample std, IQM), [`bootstrap`] (rliable's stratified bootstrap,
//! percentile intervals), [`welch`](mod@welch) + [`special`] (Welch's t-test; incomplete beta, Student's t),
//! [`improvement`] (P(X > Y)), [`seeds_needed`](mod@seeds_needed) (seeds per arm for the observed effect),
//! [`equivalence`] (two one-sided tests against a declared margin, and the seeds they need),
//! [`holm`](mod@holm) (Holm's step-down correction across a study's pairs), [`power`] (planning:
//! seeds for an effect, what a budget decides, the sequential plan's simulated power),
//! [`comparison`] (one pair: all of the above and the verdict), [`sequential`] (alpha spent
//! across looks: Pocock / O'Brien-Fleming-type, nothing spent where a look cannot decide).

pub mod bootstrap;
pub mod comparison;
pub mod equivalence;
pub mod holm;
pub mod improvement;
pub mod power;
pub mod seeds_needed;
pub mod sequential;
pub mod special;
pub mod summary;
pub mod welch;

pub use bootstrap::{Bootstrap, Interval};
pub use comparison::{Comparison, Verdict, compare, min_decidable_seeds, smallest_permutation_p, verdict};
pub use equivalence::{Equivalence, equivalence_seeds, tost};
pub use holm::holm;
pub use improvement::probability_of_improvement;
pub use seeds_needed::{SeedsNeeded, seeds_needed};
pub use sequential::{ImpossibleLooks, Look, SequentialPlan, Spending};
pub use summary::{iqm, mean, sample_std};
pub use welch::{Welch, welch};
