//! `[report]`: what a study's claims are judged on (read by `mmrl report`, through `mmrl run`).
//!
//! ```toml
//! [report]
//! metric = "auc"   # or "final" (the default): the measure the comparisons decide on
//! focus = "HAVE"   # compare this variant with each other one (default: every pair)
//! ```
//!
//! Not part of any run's resolved config: it changes no training, so two studies that differ
//! only here still share runs (`--reuse`).

use serde::{Deserialize, Serialize};

/// The measure a study's comparisons decide on.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ClaimMetric {
    /// The final evaluation (its episodes' mean), as the supplement's tables report.
    #[default]
    Final,
    /// The area under the evaluation curve: the mean of every evaluation over the run (the
    /// sample-efficiency measure; a run still rising at the end counts what it took to get there).
    Auc,
}

/// `[report]`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReportSettings {
    /// The measure the comparisons decide on.
    #[serde(default)]
    pub metric: ClaimMetric,
    /// Compare this variant with every other one; `None`: every pair of variants.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub focus: Option<String>,
}
