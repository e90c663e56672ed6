//! The LVE mixer (Qatten-style attention weights).
//!
//! query q = MLP(f^g): G -> 64 -> ReLU -> 32; key k_i = K f^{M_i} with one `Linear(L -> 32)`
//! shared by all modalities and no gradient into the latents; w = softmax_i(q . k_i / sqrt(32));
//! state bias c(f^g): G -> 32 -> ReLU -> 1. Q_LVE = sum_i w_i Q_i + c(f^g).

use crate::engine::{InitRng, LinearInit, Mlp, MlpConfig, linear_with, stable_softmax};
use crate::plugin::parameters;
use burn::module::Module;
use burn::nn::Linear;
use burn::tensor::{Device, Tensor};

/// Sizes of the mixer (paper: embed 32, query hidden 64, bias hidden 32).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MixerSizes {
    /// Query / key width.
    pub embed: usize,
    /// Hidden width of the query MLP.
    pub query_hidden: usize,
    /// Hidden width of the state-bias MLP.
    pub bias_hidden: usize,
    /// How every layer starts.
    pub init: LinearInit,
}

impl Default for MixerSizes {
    fn default() -> Self {
        Self { embed: 32, query_hidden: 64, bias_hidden: 32, init: LinearInit::Pytorch }
    }
}

/// The attention mixer's parameters.
#[derive(Module, Debug)]
pub struct AttentionMixer {
    query: Mlp,
    key: Linear,
    bias: Mlp,
    #[module(skip)]
    embed: usize,
}

impl AttentionMixer {
    /// A mixer reading f^g of width `global` and latents of width `latent`.
    pub fn new(global: usize, latent: usize, sizes: MixerSizes, rng: &InitRng, device: &Device) -> Self {
        Self {
            query: MlpConfig::new(global, &[sizes.query_hidden], sizes.embed)
                .with_init(sizes.init)
                .init(&mut rng.fork("query"), device),
            key: linear_with(sizes.init, latent, sizes.embed, &mut rng.fork("key"), device),
            bias: MlpConfig::new(global, &[sizes.bias_hidden], 1)
                .with_init(sizes.init)
                .init(&mut rng.fork("bias"), device),
            embed: sizes.embed,
        }
    }

    /// The parameters of one [`AttentionMixer::new`]`(global, latent, sizes)`.
    pub fn parameter_count(global: usize, latent: usize, sizes: MixerSizes) -> u64 {
        parameters::total([
            parameters::mlp(global, &[sizes.query_hidden], sizes.embed),
            parameters::linear(latent, sizes.embed),
            parameters::mlp(global, &[sizes.bias_hidden], 1),
        ])
    }

    /// `global [B, G]`, `latents[i] [B, L]` -> weights `[B, d]`, each row on the simplex.
    pub fn weights(&self, global: Tensor<2>, latents: &[Tensor<2>]) -> Tensor<2> {
        let q = self.query.forward(global);
        let scale = (self.embed as f64).sqrt();
        let logits = latents
            .iter()
            .map(|z| (q.clone() * self.key.forward(z.clone().detach())).sum_dim(1).div_scalar(scale))
            .collect();
        stable_softmax(Tensor::cat(logits, 1), 1)
    }

    /// The state bias c(f^g): `[B, G] -> [B, 1]`.
    pub fn state_bias(&self, global: Tensor<2>) -> Tensor<2> {
        self.bias.forward(global)
    }

    /// `sum_i w_i q_i`: weights `[B, d]`, `qs[i] [B, 1]` -> `[B, 1]`.
    pub fn weighted_sum(weights: &Tensor<2>, qs: &[Tensor<2>]) -> Tensor<2> {
        weights.clone().mul(Tensor::cat(qs.to_vec(), 1)).sum_dim(1)
    }

    /// Q_LVE for one twin: `sum_i w_i qs[i] + c(f^g)`, `[B, 1]`.
    pub fn mix(&self, global: Tensor<2>, weights: &Tensor<2>, qs: &[Tensor<2>]) -> Tensor<2> {
        Self::weighted_sum(weights, qs) + self.state_bias(global)
    }
}

/// Split weights `[B, d]` into named `[B, 1]` columns.
pub fn named_columns(weights: &Tensor<2>, names: &[String]) -> Vec<(String, Tensor<2>)> {
    names
        .iter()
        .enumerate()
        .map(|(i, n)| (n.clone(), weights.clone().slice([0..weights.dims()[0], i..i + 1])))
        .collect()
}
