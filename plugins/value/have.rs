//! `have`: hierarchical adaptive value estimation. GVE (a twin critic on (f^g, a)) and LVE
//! (local critics + attention mixer) re-fused by the hypernetwork H conditioned on f^g:
//! Q_HAVE = H([Q_GVE, Q_LVE]; f^g) (see [`super::hyper_mixer`]); the same H serves both twins.
//! `monotonic = true` takes |W1| and |w2| (QMIX), making Q_HAVE non-decreasing in Q_GVE and Q_LVE.
//!
//! Shapes: f^g `[B, G]`, f^{M_i} `[B, L]`, a `[B, |A|]` -> q1, q2 `[B, 1]`; branches `global`,
//! `lve` and one per modality; weights: `w^{M_i}` per modality.

use super::hyper_mixer::HyperMixer;
use super::local_estimator::{LocalEstimator, validate_local};
use super::mixer_config::MixerConfig;
use super::twin_q::{TwinQ, check_hidden, default_hidden};
use crate::engine::Net;
use crate::plugin::parameters;
use crate::plugin::{
    BranchTargets, BuildContext, InvalidConfig, PluginInfo, PluginKind, ValueConfig, ValueEstimator, ValueInput,
    ValueModule, ValueOutput, ValueRole, ValueSpec, branch_target,
};
use burn::module::Module;
use burn::tensor::Tensor;
use serde::{Deserialize, Serialize};

/// Config of the `have` value estimator.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HaveConfig {
    /// Hidden widths of every Q head (256-256).
    #[serde(default = "default_hidden")]
    pub hidden: Vec<usize>,
    /// LVE attention mixer widths (embed 32, query hidden 64).
    #[serde(default)]
    pub mixer: MixerConfig,
    /// Hypernetwork widths (mixing width 32, hyper-weight hidden 64).
    #[serde(default)]
    pub hyper: MixerConfig,
    /// Absolute hyper-weights (QMIX monotonicity); the released code has none.
    #[serde(default)]
    pub monotonic: bool,
}

/// The `have` module.
#[derive(Module, Debug)]
pub struct Have {
    global: TwinQ,
    local: LocalEstimator,
    hyper: HyperMixer,
}

impl Have {
    /// H on given branch values: `global [B, G]`, `q_gve [B, 1]`, `q_lve [B, 1]` -> `[B, 1]`.
    pub fn refuse(&self, global: Tensor<2>, q_gve: Tensor<2>, q_lve: Tensor<2>) -> Tensor<2> {
        self.hyper.mix(global, Tensor::cat(vec![q_gve, q_lve], 1))
    }

    /// The local half, for tests.
    pub fn local(&self) -> &LocalEstimator {
        &self.local
    }
}

impl ValueModule for Have {
    fn estimate(&self, input: &ValueInput) -> ValueOutput {
        let gve = self.global.forward(input.global.clone(), input.action.clone());
        let lv = self.local.values(input);
        let q1 = self.refuse(input.global.clone(), gve.0.clone(), lv.mixed.0.clone());
        let q2 = self.refuse(input.global.clone(), gve.1.clone(), lv.mixed.1.clone());
        ValueOutput {
            q1,
            q2,
            branches: self.local.bi_level_branches(&gve, &lv),
            weights: self.local.named_weights(&lv),
        }
    }

    /// y = H'([y_global, W'(y_1..y_d)]; f^g).
    fn mix_targets(&self, input: &ValueInput, targets: &BranchTargets) -> Tensor<2> {
        let local = self.local.mix_local_targets(input, targets);
        self.refuse(input.global.clone(), branch_target(targets, "global"), local)
    }

    /// `global.*`: GVE's heads; `local.*`: the local half; `hyper.*`: H.
    fn role(path: &str) -> ValueRole {
        match path.split_once('.') {
            Some(("local", rest)) => LocalEstimator::role_of(rest),
            Some(("hyper", _)) => ValueRole::Refusion,
            _ => ValueRole::GlobalHead,
        }
    }
}

impl HaveConfig {
    /// Build the module itself (tests use it directly).
    pub fn module(&self, spec: &ValueSpec, ctx: &BuildContext) -> Result<Have, InvalidConfig> {
        self.validate(spec)?;
        Ok(Have {
            global: TwinQ::new(spec.global, spec.action, &self.hidden, &mut ctx.rng.fork("global"), &ctx.device),
            local: LocalEstimator::new(spec, &self.hidden, &self.mixer, ctx),
            hyper: HyperMixer::new(spec.global, 2, &self.hyper, self.monotonic, &ctx.rng.fork("hyper"), &ctx.device),
        })
    }
}

impl Default for HaveConfig {
    fn default() -> Self {
        Self {
            hidden: default_hidden(),
            mixer: MixerConfig::default(),
            hyper: MixerConfig::default(),
            monotonic: false,
        }
    }
}

#[typetag::serde(name = "have")]
impl ValueConfig for HaveConfig {
    fn validate(&self, spec: &ValueSpec) -> Result<(), InvalidConfig> {
        check_hidden("hidden", &self.hidden)?;
        self.hyper.validate("hyper")?;
        validate_local(&self.hidden, &self.mixer, spec)
    }

    fn build(&self, spec: &ValueSpec, ctx: &BuildContext) -> Result<Box<dyn ValueEstimator>, InvalidConfig> {
        Ok(Box::new(Net::new(self.module(spec, ctx)?, ctx.adam)))
    }

    fn parameter_count(&self, spec: &ValueSpec) -> Option<u64> {
        Some(parameters::total([
            TwinQ::parameter_count(spec.global, spec.action, &self.hidden),
            LocalEstimator::parameter_count(spec, &self.hidden, &self.mixer)?,
            HyperMixer::parameter_count(spec.global, 2, &self.hyper),
        ]))
    }
}

inventory::submit! {
    PluginInfo {
        kind: PluginKind::Value,
        name: "have",
        summary: "HAVE: GVE and LVE re-fused by a hypernetwork conditioned on f^g (optionally monotonic)",
        example: "kind = \"have\"\nhidden = [256, 256]\nmonotonic = false\nmixer = { embed = 32, hidden = 64, init = \"pytorch\" }\nhyper = { embed = 32, hidden = 64, init = \"pytorch\" }\n",
    }
}
