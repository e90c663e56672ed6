//! `gve`: global value estimation — one twin critic on (f^g, a).
//!
//! Q_i = MLP_i([f^g, a]) with hidden 256-256, i = 1, 2. Shapes: f^g `[B, G]`, a `[B, |A|]`
//! -> q1, q2 `[B, 1]`; one branch named `global`, no weights.

use super::twin_q::{TwinQ, check_hidden, default_hidden};
use crate::engine::Net;
use crate::plugin::error::positive;
use crate::plugin::{
    BranchTargets, BranchValue, BuildContext, InvalidConfig, PluginInfo, PluginKind, ValueConfig, ValueEstimator,
    ValueInput, ValueModule, ValueOutput, ValueSpec, branch_target,
};
use burn::module::Module;
use burn::tensor::Tensor;
use serde::{Deserialize, Serialize};

/// Config of the `gve` value estimator.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GveConfig {
    /// Hidden widths of each Q head (256-256 in the paper).
    #[serde(default = "default_hidden")]
    pub hidden: Vec<usize>,
}

impl Default for GveConfig {
    fn default() -> Self {
        Self { hidden: default_hidden() }
    }
}

/// The `gve` module: one twin critic on the global latent.
#[derive(Module, Debug)]
pub struct Gve {
    critic: TwinQ,
}

impl ValueModule for Gve {
    fn estimate(&self, input: &ValueInput) -> ValueOutput {
        let (q1, q2) = self.critic.forward(input.global.clone(), input.action.clone());
        ValueOutput {
            q1: q1.clone(),
            q2: q2.clone(),
            branches: vec![BranchValue { name: "global".into(), q1, q2 }],
            weights: Vec::new(),
        }
    }

    /// y = y_global.
    fn mix_targets(&self, _input: &ValueInput, targets: &BranchTargets) -> Tensor<2> {
        branch_target(targets, "global")
    }
}

#[typetag::serde(name = "gve")]
impl ValueConfig for GveConfig {
    fn validate(&self, spec: &ValueSpec) -> Result<(), InvalidConfig> {
        check_hidden("hidden", &self.hidden)?;
        positive("global", spec.global).map_err(|_| InvalidConfig::new("", "f^g has width 0"))
    }

    fn build(&self, spec: &ValueSpec, ctx: &BuildContext) -> Result<Box<dyn ValueEstimator>, InvalidConfig> {
        self.validate(spec)?;
        let critic = TwinQ::new(spec.global, spec.action, &self.hidden, &mut ctx.rng.fork("critic"), &ctx.device);
        Ok(Box::new(Net::new(Gve { critic }, ctx.adam)))
    }

    fn parameter_count(&self, spec: &ValueSpec) -> Option<u64> {
        Some(TwinQ::parameter_count(spec.global, spec.action, &self.hidden))
    }
    fn reads_locals(&self) -> bool {
        false
    }
}

inventory::submit! {
    PluginInfo {
        kind: PluginKind::Value,
        name: "gve",
        summary: "global value estimation: one twin critic (256-256-1) on (f^g, a)",
        example: "kind = \"gve\"\nhidden = [256, 256]\n",
    }
}
