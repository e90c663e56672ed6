//! The latent head: flatten a feature map, then Linear -> LayerNorm (-> tanh), the projection every
//! built-in encoder ends in and the fusions that end in a latent reuse. Part of the plugin API, so
//! plugins of every kind share it without importing each other.

use super::{BuildContext, EncodedSpec, Projection, ProjectionModule};
use crate::engine::{InitRng, Net, layer_norm, linear};
use burn::module::Module;
use burn::nn::{LayerNorm, Linear};
use burn::tensor::{Device, Tensor};

/// Flatten -> Linear -> LayerNorm: a feature map to a latent.
#[derive(Module, Debug)]
pub struct LatentHead {
    fc: Linear,
    norm: LayerNorm,
    /// Whether a tanh follows the LayerNorm (SAC-AE / DBC's pixel encoder).
    #[module(skip)]
    tanh: bool,
}

impl LatentHead {
    /// A head for maps of `map` size to `latent` values, with a final tanh if `tanh`.
    pub fn new(map: [usize; 3], latent: usize, tanh: bool, rng: &mut InitRng, device: &Device) -> Self {
        Self { fc: linear(map.iter().product(), latent, rng, device), norm: layer_norm(latent, device), tanh }
    }

    /// `[B, C, h, w]` -> `[B, latent]` (in (-1, 1) with the tanh).
    pub fn forward(&self, map: Tensor<4>) -> Tensor<2> {
        let z = self.norm.forward(self.fc.forward(map.flatten(1, 3)));
        if self.tanh { burn::tensor::activation::tanh(z) } else { z }
    }
}

impl ProjectionModule for LatentHead {
    fn project(&self, map: Tensor<4>) -> Tensor<2> {
        self.forward(map)
    }
}

/// A separate head of the same shape (the actor's), built from its own seed fork.
pub fn projection_head(spec: &EncodedSpec, tanh: bool, ctx: &BuildContext) -> Box<dyn Projection> {
    let head = LatentHead::new(spec.map, spec.latent, tanh, &mut ctx.rng.fork("projection"), &ctx.device);
    Box::new(Net::new(head, ctx.adam))
}
