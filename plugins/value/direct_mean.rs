//! `direct-mean`: GVE and LVE re-fused statically (Table A1's "direct"): Q = (Q_GVE + Q_LVE) / 2,
//! or with `learned_weight = true`, Q = w Q_GVE + (1 - w) Q_LVE with one learnable
//! w = sigmoid(logit), logit starting at 0 (w = 0.5).
//!
//! Shapes: as `have`; weights: `global` (w, `[B, 1]`) and `w^{M_i}` per modality.

use super::local_estimator::{LocalEstimator, validate_local};
use super::mixer_config::MixerConfig;
use super::twin_q::{TwinQ, default_hidden};
use crate::engine::Net;
use crate::plugin::parameters;
use crate::plugin::{
    BranchTargets, BuildContext, InvalidConfig, PluginInfo, PluginKind, ValueConfig, ValueEstimator, ValueInput,
    ValueModule, ValueOutput, ValueRole, ValueSpec, branch_target,
};
use burn::module::{Module, Param, ParamId};
use burn::tensor::{Tensor, activation::sigmoid};
use serde::{Deserialize, Serialize};

/// Config of the `direct-mean` value estimator.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DirectMeanConfig {
    /// Hidden widths of every Q head (256-256).
    #[serde(default = "default_hidden")]
    pub hidden: Vec<usize>,
    /// LVE attention mixer widths.
    #[serde(default)]
    pub mixer: MixerConfig,
    /// One learnable static weight instead of the plain mean.
    #[serde(default)]
    pub learned_weight: bool,
}

/// The `direct-mean` module.
#[derive(Module, Debug)]
pub struct DirectMean {
    global: TwinQ,
    local: LocalEstimator,
    logit: Option<Param<Tensor<1>>>,
}

impl DirectMean {
    /// The static re-fusion: `q_gve`, `q_lve` `[B, 1]` -> `[B, 1]`, and the weight on Q_GVE.
    pub fn refuse(&self, q_gve: Tensor<2>, q_lve: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
        match &self.logit {
            None => {
                let w = q_gve.zeros_like().add_scalar(0.5);
                ((q_gve + q_lve).div_scalar(2.0), w)
            }
            Some(logit) => {
                let w = sigmoid(logit.val()).unsqueeze::<2>(); // [1, 1]
                let one_minus = w.clone().neg().add_scalar(1.0);
                let q = q_gve.clone() * w.clone() + q_lve * one_minus;
                (q, q_gve.zeros_like() + w)
            }
        }
    }
}

impl ValueModule for DirectMean {
    fn estimate(&self, input: &ValueInput) -> ValueOutput {
        let gve = self.global.forward(input.global.clone(), input.action.clone());
        let lv = self.local.values(input);
        let (q1, w) = self.refuse(gve.0.clone(), lv.mixed.0.clone());
        let (q2, _) = self.refuse(gve.1.clone(), lv.mixed.1.clone());
        let mut weights = vec![("global".to_string(), w)];
        weights.extend(self.local.named_weights(&lv));
        ValueOutput { q1, q2, branches: self.local.bi_level_branches(&gve, &lv), weights }
    }

    /// y = static re-fusion of y_global and W'(y_1..y_d).
    fn mix_targets(&self, input: &ValueInput, targets: &BranchTargets) -> Tensor<2> {
        let local = self.local.mix_local_targets(input, targets);
        self.refuse(branch_target(targets, "global"), local).0
    }

    /// `global.*`: GVE's heads; `local.*`: the local half; `logit`: the learned re-fusion weight.
    fn role(path: &str) -> ValueRole {
        match path.split_once('.') {
            Some(("local", rest)) => LocalEstimator::role_of(rest),
            _ if path == "logit" => ValueRole::Refusion,
            _ => ValueRole::GlobalHead,
        }
    }
}

impl DirectMeanConfig {
    /// Build the module itself (tests use it directly).
    pub fn module(&self, spec: &ValueSpec, ctx: &BuildContext) -> Result<DirectMean, InvalidConfig> {
        self.validate(spec)?;
        let logit = self
            .learned_weight
            .then(|| Param::initialized(ParamId::new(), Tensor::<1>::zeros([1], &ctx.device).require_grad()));
        Ok(DirectMean {
            global: TwinQ::new(spec.global, spec.action, &self.hidden, &mut ctx.rng.fork("global"), &ctx.device),
            local: LocalEstimator::new(spec, &self.hidden, &self.mixer, ctx),
            logit,
        })
    }
}

#[typetag::serde(name = "direct-mean")]
impl ValueConfig for DirectMeanConfig {
    fn validate(&self, spec: &ValueSpec) -> Result<(), InvalidConfig> {
        validate_local(&self.hidden, &self.mixer, spec)
    }

    fn build(&self, spec: &ValueSpec, ctx: &BuildContext) -> Result<Box<dyn ValueEstimator>, InvalidConfig> {
        Ok(Box::new(Net::new(self.module(spec, ctx)?, ctx.adam)))
    }

    fn parameter_count(&self, spec: &ValueSpec) -> Option<u64> {
        Some(parameters::total([
            TwinQ::parameter_count(spec.global, spec.action, &self.hidden),
            LocalEstimator::parameter_count(spec, &self.hidden, &self.mixer)?,
            u64::from(self.learned_weight),
        ]))
    }
}

inventory::submit! {
    PluginInfo {
        kind: PluginKind::Value,
        name: "direct-mean",
        summary: "GVE and LVE re-fused by their mean (Table A1's direct), or one learnable static weight",
        example: "kind = \"direct-mean\"\nhidden = [256, 256]\nlearned_weight = false\nmixer = { embed = 32, hidden = 64, init = \"pytorch\" }\n",
    }
}
