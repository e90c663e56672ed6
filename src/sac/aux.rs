//! DeepMDP-style auxiliary models: `Linear(in -> 512) -> LayerNorm -> ReLU -> Linear(512 -> out)`.
//! A transition model per modality and one for the global latent predict the next latent from
//! (latent, action); the reward model predicts r from (f^g, a).

use crate::engine::{InitRng, LinearInit, layer_norm, linear_with};
use burn::module::Module;
use burn::nn::{LayerNorm, Linear};
use burn::tensor::{Device, Tensor, activation::relu};

/// One auxiliary model.
#[derive(Module, Debug)]
pub struct AuxModel {
    fc1: Linear,
    norm: LayerNorm,
    fc2: Linear,
}

impl AuxModel {
    /// `input -> hidden -> output`, its linear layers drawn by `init`.
    pub fn new(
        input: usize,
        hidden: usize,
        output: usize,
        init: LinearInit,
        rng: &mut InitRng,
        device: &Device,
    ) -> Self {
        Self {
            fc1: linear_with(init, input, hidden, rng, device),
            norm: layer_norm(hidden, device),
            fc2: linear_with(init, hidden, output, rng, device),
        }
    }

    /// `latent [B, Z]`, `action [B, |A|]` -> `[B, out]`.
    pub fn forward(&self, latent: Tensor<2>, action: Tensor<2>) -> Tensor<2> {
        let x = Tensor::cat(vec![latent, action], 1);
        self.fc2.forward(relu(self.norm.forward(self.fc1.forward(x))))
    }
}
