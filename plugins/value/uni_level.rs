//! `uni-level`: one attention weighting over [Q_g, Q_1, ..., Q_d] at a single level (Fig. A7),
//! instead of weighting the locals first and re-fusing with the global.
//!
//! query q = MLP(f^g): G -> 64 -> ReLU -> 32; keys k_g = K_g f^g and k_i = K_l f^{M_i} (one
//! projection for the global branch, one shared by the modalities; no gradient into the
//! latents); w = softmax over the d + 1 branches of q . k / sqrt(32);
//! Q = w_g Q_g + sum_i w_i Q_i + c(f^g), c: G -> 32 -> ReLU -> 1.
//!
//! Shapes: f^g `[B, G]`, f^{M_i} `[B, L]`, a `[B, |A|]` -> q1, q2 `[B, 1]`; weights `global` and
//! one per modality, `[B, 1]` each, summing to 1.

use super::lve_mixer::{AttentionMixer, named_columns};
use super::mixer_config::{MixerConfig, shared_latent_width};
use super::twin_q::{LocalHeads, TwinQ, check_hidden, default_hidden};
use crate::engine::{Mlp, MlpConfig, Net, linear_with, stable_softmax};
use crate::plugin::parameters;
use crate::plugin::{
    BranchTargets, BranchValue, BuildContext, InvalidConfig, PluginInfo, PluginKind, ValueConfig, ValueEstimator,
    ValueInput, ValueModule, ValueOutput, ValueRole, ValueSpec, branch_target,
};
use burn::module::Module;
use burn::nn::Linear;
use burn::tensor::Tensor;
use serde::{Deserialize, Serialize};

/// Config of the `uni-level` value estimator.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UniLevelConfig {
    /// Hidden widths of every Q head (256-256).
    #[serde(default = "default_hidden")]
    pub hidden: Vec<usize>,
    /// Attention widths (embed 32, query hidden 64).
    #[serde(default)]
    pub mixer: MixerConfig,
}

/// The `uni-level` module.
#[derive(Module, Debug)]
pub struct UniLevel {
    global: TwinQ,
    heads: LocalHeads,
    query: Mlp,
    global_key: Linear,
    local_key: Linear,
    bias: Mlp,
    #[module(skip)]
    embed: usize,
    #[module(skip)]
    names: Vec<String>,
}

impl UniLevel {
    /// Weights over [global, m_1..m_d]: `global [B, G]`, `latents[i] [B, L]` -> `[B, d + 1]`.
    pub fn weights(&self, global: Tensor<2>, latents: &[Tensor<2>]) -> Tensor<2> {
        let q = self.query.forward(global.clone());
        let scale = (self.embed as f64).sqrt();
        let logit = |k: Tensor<2>| (q.clone() * k).sum_dim(1).div_scalar(scale);
        let mut logits = vec![logit(self.global_key.forward(global.detach()))];
        logits.extend(latents.iter().map(|z| logit(self.local_key.forward(z.clone().detach()))));
        stable_softmax(Tensor::cat(logits, 1), 1)
    }

    /// `sum_j w_j qs[j] + c(f^g)` with `qs = [Q_g, Q_1, .., Q_d]`, each `[B, 1]`.
    pub fn mix(&self, global: Tensor<2>, weights: &Tensor<2>, qs: &[Tensor<2>]) -> Tensor<2> {
        AttentionMixer::weighted_sum(weights, qs) + self.bias.forward(global)
    }
}

impl ValueModule for UniLevel {
    fn estimate(&self, input: &ValueInput) -> ValueOutput {
        let (g1, g2) = self.global.forward(input.global.clone(), input.action.clone());
        let locals = self.heads.forward(&input.locals, &input.action);
        let w = self.weights(input.global.clone(), &input.locals);
        let mut q1s = vec![g1.clone()];
        let mut q2s = vec![g2.clone()];
        q1s.extend(locals.iter().map(|t| t.0.clone()));
        q2s.extend(locals.iter().map(|t| t.1.clone()));
        let q1 = self.mix(input.global.clone(), &w, &q1s);
        let q2 = self.mix(input.global.clone(), &w, &q2s);
        let mut branches = vec![BranchValue { name: "global".into(), q1: g1, q2: g2 }];
        branches.extend(self.names.iter().zip(locals).map(|(n, (q1, q2))| BranchValue { name: n.clone(), q1, q2 }));
        let mut names = vec!["global".to_string()];
        names.extend(self.names.iter().cloned());
        ValueOutput { q1, q2, branches, weights: named_columns(&w, &names) }
    }

    /// y = w_g y_global + sum_i w_i y_i + c(f^g).
    fn mix_targets(&self, input: &ValueInput, targets: &BranchTargets) -> Tensor<2> {
        let w = self.weights(input.global.clone(), &input.locals);
        let mut ys = vec![branch_target(targets, "global")];
        ys.extend(self.names.iter().map(|n| branch_target(targets, n)));
        self.mix(input.global.clone(), &w, &ys)
    }

    /// `global.*`: the global heads; `heads.*`: the local heads; the rest is the attention.
    fn role(path: &str) -> ValueRole {
        match path.split_once('.') {
            Some(("global", _)) => ValueRole::GlobalHead,
            Some(("heads", _)) => ValueRole::LocalHead,
            _ => ValueRole::Mixer,
        }
    }
}

impl UniLevelConfig {
    /// Build the module itself (tests use it directly).
    pub fn module(&self, spec: &ValueSpec, ctx: &BuildContext) -> Result<UniLevel, InvalidConfig> {
        self.validate(spec)?;
        let latent = shared_latent_width(spec)?;
        let widths: Vec<usize> = spec.locals.iter().map(|(_, w)| *w).collect();
        let (e, h, init) = (self.mixer.embed, self.mixer.hidden, self.mixer.init);
        let device = &ctx.device;
        Ok(UniLevel {
            global: TwinQ::new(spec.global, spec.action, &self.hidden, &mut ctx.rng.fork("global"), device),
            heads: LocalHeads::new(&widths, spec.action, &self.hidden, &ctx.rng.fork("locals"), device),
            query: MlpConfig::new(spec.global, &[h], e).with_init(init).init(&mut ctx.rng.fork("query"), device),
            global_key: linear_with(init, spec.global, e, &mut ctx.rng.fork("global_key"), device),
            local_key: linear_with(init, latent, e, &mut ctx.rng.fork("local_key"), device),
            bias: MlpConfig::new(spec.global, &[e], 1).with_init(init).init(&mut ctx.rng.fork("bias"), device),
            embed: e,
            names: spec.locals.iter().map(|(n, _)| n.clone()).collect(),
        })
    }
}

#[typetag::serde(name = "uni-level")]
impl ValueConfig for UniLevelConfig {
    fn validate(&self, spec: &ValueSpec) -> Result<(), InvalidConfig> {
        check_hidden("hidden", &self.hidden)?;
        self.mixer.validate("mixer")?;
        shared_latent_width(spec).map(|_| ())
    }

    fn build(&self, spec: &ValueSpec, ctx: &BuildContext) -> Result<Box<dyn ValueEstimator>, InvalidConfig> {
        Ok(Box::new(Net::new(self.module(spec, ctx)?, ctx.adam)))
    }

    fn parameter_count(&self, spec: &ValueSpec) -> Option<u64> {
        let latent = shared_latent_width(spec).ok()?;
        let widths: Vec<usize> = spec.locals.iter().map(|(_, w)| *w).collect();
        let (e, h) = (self.mixer.embed, self.mixer.hidden);
        Some(parameters::total([
            TwinQ::parameter_count(spec.global, spec.action, &self.hidden),
            LocalHeads::parameter_count(&widths, spec.action, &self.hidden),
            parameters::mlp(spec.global, &[h], e),
            parameters::linear(spec.global, e),
            parameters::linear(latent, e),
            parameters::mlp(spec.global, &[e], 1),
        ]))
    }
}

inventory::submit! {
    PluginInfo {
        kind: PluginKind::Value,
        name: "uni-level",
        summary: "one attention weighting over [Q_g, Q_1..Q_d] at a single level (Fig. A7), plus state bias",
        example: "kind = \"uni-level\"\nhidden = [256, 256]\nmixer = { embed = 32, hidden = 64, init = \"pytorch\" }\n",
    }
}
