//! `lve`: local value estimation — a twin critic per modality on (f^{M_i}, a), mixed by
//! state-dependent attention weights: Q_LVE = sum_i w^{M_i}(f^g, f^{M_i}) Q_i + c(f^g)
//! (see [`super::lve_mixer`]). The same weights serve both twins.
//!
//! Shapes: f^g `[B, G]`, f^{M_i} `[B, L]`, a `[B, |A|]` -> q1, q2 `[B, 1]`; branches: one per
//! modality; weights: `w^{M_i}` `[B, 1]` per modality.

use super::gve::{check_hidden, default_hidden};
use super::lve_mixer::{AttentionMixer, named_columns};
use super::mixer_config::{MixerConfig, shared_latent_width};
use super::twin_q::{LocalHeads, Twin};
use crate::engine::Net;
use crate::plugin::{
    BranchTargets, BranchValue, BuildContext, InvalidConfig, PluginInfo, PluginKind, ValueConfig, ValueEstimator,
    ValueInput, ValueModule, ValueOutput, ValueSpec, branch_target,
};
use burn::module::Module;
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

/// What the local half computes: the mixed twin, each modality's twin and the weights `[B, d]`.
#[derive(Clone, Debug)]
pub struct LocalValues {
    /// Q_LVE for both twins.
    pub mixed: Twin,
    /// Q_i per modality.
    pub locals: Vec<Twin>,
    /// w^{M_i}, `[B, d]`.
    pub weights: Tensor<2>,
}

/// Local critics plus their attention mixer (LVE; also the local half of HAVE and direct-mean).
#[derive(Module, Debug)]
pub struct LocalEstimator {
    heads: LocalHeads,
    mixer: AttentionMixer,
    #[module(skip)]
    names: Vec<String>,
}

impl LocalEstimator {
    /// Build for `spec` (latent widths checked equal by [`shared_latent_width`]).
    pub fn new(spec: &ValueSpec, hidden: &[usize], mixer: &MixerConfig, ctx: &BuildContext) -> Self {
        let widths: Vec<usize> = spec.locals.iter().map(|(_, w)| *w).collect();
        Self {
            heads: LocalHeads::new(&widths, spec.action, hidden, &ctx.rng.fork("locals"), &ctx.device),
            mixer: AttentionMixer::new(spec.global, widths[0], mixer.attention(), &ctx.rng.fork("mixer"), &ctx.device),
            names: spec.locals.iter().map(|(n, _)| n.clone()).collect(),
        }
    }

    /// The parameters of one [`LocalEstimator::new`]`(spec, hidden, mixer)`.
    pub fn parameter_count(spec: &ValueSpec, hidden: &[usize], mixer: &MixerConfig) -> Option<u64> {
        let widths: Vec<usize> = spec.locals.iter().map(|(_, w)| *w).collect();
        let first = *widths.first()?;
        Some(LocalHeads::parameter_count(&widths, spec.action, hidden).saturating_add(AttentionMixer::parameter_count(
            spec.global,
            first,
            mixer.attention(),
        )))
    }

    /// The local half on `input`.
    pub fn values(&self, input: &ValueInput) -> LocalValues {
        let locals = self.heads.forward(&input.locals, &input.action);
        let weights = self.mixer.weights(input.global.clone(), &input.locals);
        let q1s: Vec<Tensor<2>> = locals.iter().map(|t| t.0.clone()).collect();
        let q2s: Vec<Tensor<2>> = locals.iter().map(|t| t.1.clone()).collect();
        let mixed = (
            self.mixer.mix(input.global.clone(), &weights, &q1s),
            self.mixer.mix(input.global.clone(), &weights, &q2s),
        );
        LocalValues { mixed, locals, weights }
    }

    /// W'(y_1..y_d; f^g) = sum_i w_i y_i + c(f^g) on per-modality targets.
    pub fn mix_local_targets(&self, input: &ValueInput, targets: &BranchTargets) -> Tensor<2> {
        let w = self.mixer.weights(input.global.clone(), &input.locals);
        let ys: Vec<Tensor<2>> = self.names.iter().map(|n| branch_target(targets, n)).collect();
        self.mixer.mix(input.global.clone(), &w, &ys)
    }

    /// The mixer, for tests of its invariants.
    pub fn mixer(&self) -> &AttentionMixer {
        &self.mixer
    }

    /// Branch values named by modality.
    pub fn branches(&self, v: &LocalValues) -> Vec<BranchValue> {
        self.names
            .iter()
            .zip(&v.locals)
            .map(|(n, (q1, q2))| BranchValue { name: n.clone(), q1: q1.clone(), q2: q2.clone() })
            .collect()
    }

    /// The branches of a bi-level estimator: `global` (GVE), `lve`, then each modality.
    pub fn bi_level_branches(&self, gve: &Twin, v: &LocalValues) -> Vec<BranchValue> {
        let mut branches = vec![
            BranchValue { name: "global".into(), q1: gve.0.clone(), q2: gve.1.clone() },
            BranchValue { name: "lve".into(), q1: v.mixed.0.clone(), q2: v.mixed.1.clone() },
        ];
        branches.extend(self.branches(v));
        branches
    }

    /// Weights as named `[B, 1]` columns.
    pub fn named_weights(&self, v: &LocalValues) -> Vec<(String, Tensor<2>)> {
        named_columns(&v.weights, &self.names)
    }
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
}

/// Checks shared by every plugin with a local half.
pub fn validate_local(hidden: &[usize], mixer: &MixerConfig, spec: &ValueSpec) -> Result<(), InvalidConfig> {
    check_hidden("hidden", hidden)?;
    mixer.validate("mixer")?;
    shared_latent_width(spec).map(|_| ())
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
