//! `lve`: local value estimation — a twin critic per modality on (f^{M_i}, a), mixed by
//! state-dependent attention weights: Q_LVE = sum_i w^{M_i}(f^g, f^{M_i}) Q_i + c(f^g)
//! (see [`super::lve_mixer`]). The same weights serve both twins.
//!
//! Shapes: f^g `[B, G]`, f^{M_i} `[B, L]`, a `[B, |A|]` -> q1, q2 `[B, 1]`; branches: one per
//! modality; weights: `w^{M_i}` `[B, 1]` per modality.

use super::local_estimator::{LocalEstimator, validate_local};
use super::mixer_config::MixerConfig;
use super::twin_q::default_hidden;
use crate::engine::Net;
use crate::plugin::{
    BranchTargets, BuildContext, InvalidConfig, PluginInfo, PluginKind, ValueConfig, ValueEstimator, ValueInput,
    ValueModule, ValueOutput, ValueRole, ValueSpec,
};
use burn::tensor::Tensor;
use serde::{Deserialize, Serialize};

/// Config of the `lve` value estimator.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LveConfig {
    /// Hidden widths of each Q head (256-256).
    #[serde(default = "default_hidden")]
    pub hidden: Vec<usize>,
    /// Attention mixer widths (embed 32, query hidden 64).
    #[serde(default)]
    pub mixer: MixerConfig,
}

impl ValueModule for LocalEstimator {
    fn estimate(&self, input: &ValueInput) -> ValueOutput {
        let v = self.values(input);
        ValueOutput {
            q1: v.mixed.0.clone(),
            q2: v.mixed.1.clone(),
            branches: self.branches(&v),
            weights: self.named_weights(&v),
        }
    }

    fn mix_targets(&self, input: &ValueInput, targets: &BranchTargets) -> Tensor<2> {
        self.mix_local_targets(input, targets)
    }

    /// `heads.*`: local heads; `mixer.*`: the mixer.
    fn role(path: &str) -> ValueRole {
        LocalEstimator::role_of(path)
    }
}

#[typetag::serde(name = "lve")]
impl ValueConfig for LveConfig {
    fn validate(&self, spec: &ValueSpec) -> Result<(), InvalidConfig> {
        validate_local(&self.hidden, &self.mixer, spec)
    }

    fn build(&self, spec: &ValueSpec, ctx: &BuildContext) -> Result<Box<dyn ValueEstimator>, InvalidConfig> {
        self.validate(spec)?;
        Ok(Box::new(Net::new(LocalEstimator::new(spec, &self.hidden, &self.mixer, ctx), ctx.adam)))
    }

    fn parameter_count(&self, spec: &ValueSpec) -> Option<u64> {
        LocalEstimator::parameter_count(spec, &self.hidden, &self.mixer)
    }
}

inventory::submit! {
    PluginInfo {
        kind: PluginKind::Value,
        name: "lve",
        summary: "local value estimation: a twin critic per modality, mixed by attention weights + state bias",
        example: "kind = \"lve\"\nhidden = [256, 256]\nmixer = { embed = 32, hidden = 64, init = \"pytorch\" }\n",
    }
}
