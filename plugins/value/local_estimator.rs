//! The local half shared by `lve`, `have` and `direct-mean`: a twin critic per modality on
//! (f^{M_i}, a), mixed by state-dependent attention weights,
//! Q_LVE = sum_i w^{M_i}(f^g, f^{M_i}) Q_i + c(f^g) ([`super::lve_mixer`]).
//!
//! Shapes: f^g `[B, G]`, f^{M_i} `[B, L]`, a `[B, |A|]` -> the mixed twin `[B, 1]` each, one twin
//! per modality, weights `[B, d]`.

use super::lve_mixer::{AttentionMixer, named_columns};
use super::mixer_config::{MixerConfig, shared_latent_width};
use super::twin_q::{LocalHeads, Twin, check_hidden};
use crate::plugin::{
    BranchTargets, BranchValue, BuildContext, InvalidConfig, ValueInput, ValueRole, ValueSpec, branch_target,
};
use burn::module::Module;
use burn::tensor::Tensor;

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

    /// The part of the local half the parameter at `path` (inside it) belongs to: `heads.*` are
    /// the per-modality Q heads, the rest the attention mixer.
    pub fn role_of(path: &str) -> ValueRole {
        if path.starts_with("heads.") { ValueRole::LocalHead } else { ValueRole::Mixer }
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

/// Checks shared by every plugin with a local half.
pub fn validate_local(hidden: &[usize], mixer: &MixerConfig, spec: &ValueSpec) -> Result<(), InvalidConfig> {
    check_hidden("hidden", hidden)?;
    mixer.validate("mixer")?;
    shared_latent_width(spec).map(|_| ())
}
