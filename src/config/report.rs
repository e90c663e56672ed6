//! `[report]`: what a study's claims are judged on (read by `mmrl report`, through `mmrl run`).
//!
//! ```toml
//! [report]
//! metric = "auc"   # or "final" (the default): the measure the comparisons decide on
//! focus = "HAVE"   # compare this variant with each other one (default: every pair)
//! margin = 20.0    # equivalence margin: "level" means |X - Y| < 20 on the claim measure (shown
//!                  # by two one-sided tests); without it no pair is ever called level
//! margin_of = "blind"  # optional: the margin is this fraction of that variant's mean, per condition
//! margin_reason = "a car length at 25 m/s"   # printed beside the margin in the report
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
    /// The equivalence margin, declared before the runs: in the claim measure's units, or with
    /// [`ReportSettings::margin_of`] a fraction of that variant's mean. `None`: no pair is
    /// called level.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub margin: Option<f64>,
    /// The variant whose mean (per condition, on the claim measure) the margin is a fraction of.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub margin_of: Option<String>,
    /// Why this margin: printed beside it in the report.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub margin_reason: Option<String>,
}

/// The largest fraction `margin` may be with `margin_of`.
pub const MAX_MARGIN_FRACTION: f64 = 10.0;

impl ReportSettings {
    /// Check the margin keys (the variants are checked by the study's loader): `(key, message)`.
    pub fn check_margin(&self) -> Result<(), (String, String)> {
        match (self.margin, &self.margin_of) {
            (None, Some(_)) => Err((
                "report.margin_of".into(),
                "needs report.margin (the fraction of that variant's mean, e.g. margin = 0.1)".into(),
            )),
            (None, None) if self.margin_reason.is_some() => {
                Err(("report.margin_reason".into(), "needs report.margin (the margin it explains)".into()))
            }
            (Some(m), _) if !(m.is_finite() && m > 0.0) => {
                Err(("report.margin".into(), format!("must be a positive finite number, got {m}")))
            }
            (Some(m), Some(_)) if m > MAX_MARGIN_FRACTION => Err((
                "report.margin".into(),
                format!(
                    "with margin_of it is a fraction of that variant's mean: at most {MAX_MARGIN_FRACTION}, got {m}"
                ),
            )),
            _ => Ok(()),
        }
    }

    /// The margin in one condition: the declared one, or that fraction of `|mean|` of
    /// [`ReportSettings::margin_of`]'s values there (`reference_mean` is asked for it); `None`
    /// without a margin, or where that mean is missing, zero or not finite.
    pub fn margin_given(&self, reference_mean: impl FnOnce(&str) -> Option<f64>) -> Option<f64> {
        let m = self.margin?;
        match &self.margin_of {
            None => Some(m),
            Some(of) => {
                let mean = reference_mean(of)?.abs();
                (mean.is_finite() && mean > 0.0).then_some(m * mean)
            }
        }
    }

    /// The margin in words: `+-20.0` or `+-10 % of blind's mean`, with the reason where given;
    /// `None` without a margin.
    pub fn margin_text(&self) -> Option<String> {
        let m = self.margin?;
        let what = match &self.margin_of {
            Some(v) => format!("+-{} % of {v}'s mean", m * 100.0),
            None => format!("+-{m}"),
        };
        Some(match &self.margin_reason {
            Some(r) => format!("{what} ({r})"),
            None => what,
        })
    }
}
