//! `transfuser`: Transfuser-like feature fusion by self-attention (small-scale, fused once at
//! the last conv scale).
//!
//! Each branch's map `[B, C, h, w]` is average-pooled to a `grid x grid` token grid; the d
//! grids are concatenated into `d * grid^2` tokens of width C, a learnable positional embedding
//! is added, `layers` pre-LayerNorm transformer blocks (`heads` heads, MLP expansion
//! `expansion`, no dropout) and a final LayerNorm run over them; the tokens are split, resized
//! back to `h x w` (adaptive average pooling) and added to their branch as a residual; each
//! branch then goes through its own FC -> `latent` -> LayerNorm, and the latents are concatenated.
//!
//! Shapes: maps `[B, C, h, w]` (one C for all branches) -> f^g `[B, d * latent]`.

use super::tokens::{TransformerBlock, from_tokens, to_tokens};
use crate::engine::Net;
use crate::engine::layer_norm;
use crate::plugin::LatentHead;
use crate::plugin::parameters;
use crate::plugin::{
    BuildContext, EncodedSpec, Fusion, FusionConfig, FusionModule, InvalidConfig, PluginInfo, PluginKind,
};
use burn::module::{Module, Param, ParamId};
use burn::nn::LayerNorm;
use burn::tensor::module::adaptive_avg_pool2d;
use burn::tensor::{Tensor, TensorData};
use serde::{Deserialize, Serialize};

/// Config of the `transfuser` fusion.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TransfuserConfig {
    /// Transformer blocks (2).
    #[serde(default = "default_layers")]
    pub layers: usize,
    /// Attention heads (2).
    #[serde(default = "default_heads")]
    pub heads: usize,
    /// MLP expansion (2).
    #[serde(default = "default_expansion")]
    pub expansion: usize,
    /// Side of each branch's pooled token grid (8).
    #[serde(default = "default_grid")]
    pub grid: usize,
    /// Latent width per branch (50).
    #[serde(default = "default_latent")]
    pub latent: usize,
}

fn default_layers() -> usize {
    2
}
fn default_heads() -> usize {
    2
}
fn default_expansion() -> usize {
    2
}
fn default_grid() -> usize {
    8
}
fn default_latent() -> usize {
    50
}

impl Default for TransfuserConfig {
    fn default() -> Self {
        Self { layers: 2, heads: 2, expansion: 2, grid: 8, latent: 50 }
    }
}

/// The `transfuser` module.
#[derive(Module, Debug)]
pub struct Transfuser {
    position: Param<Tensor<2>>,
    blocks: Vec<TransformerBlock>,
    norm: LayerNorm,
    heads: Vec<LatentHead>,
    #[module(skip)]
    grid: usize,
}

impl FusionModule for Transfuser {
    fn fuse(&self, maps: &[Tensor<4>], _latents: &[Tensor<2>]) -> Tensor<2> {
        let g = self.grid;
        let tokens: Vec<Tensor<3>> = maps.iter().map(|m| to_tokens(adaptive_avg_pool2d(m.clone(), [g, g]))).collect();
        let x = Tensor::cat(tokens, 1) + self.position.val().unsqueeze::<3>();
        let x = self.norm.forward(self.blocks.iter().fold(x, |x, block| block.forward(x)));
        let [b, _, c] = x.dims();
        let latents = maps
            .iter()
            .enumerate()
            .map(|(i, m)| {
                let [_, _, h, w] = m.dims();
                let part = x.clone().slice([0..b, i * g * g..(i + 1) * g * g, 0..c]);
                let residual = adaptive_avg_pool2d(from_tokens(part, g, g), [h, w]);
                self.heads[i].forward(m.clone() + residual)
            })
            .collect();
        Tensor::cat(latents, 1)
    }
}

impl TransfuserConfig {
    fn check(&self, inputs: &[EncodedSpec]) -> Result<usize, InvalidConfig> {
        use crate::plugin::error::{MAX_EXPANSION, MAX_GRID, MAX_LAYERS, MAX_WIDTH, at_most};
        for (f, v, max) in [
            ("layers", self.layers, MAX_LAYERS),
            ("heads", self.heads, MAX_WIDTH),
            ("expansion", self.expansion, MAX_EXPANSION),
            ("grid", self.grid, MAX_GRID),
            ("latent", self.latent, MAX_WIDTH),
        ] {
            at_most(f, v, max)?;
        }
        let Some(first) = inputs.first() else { return Err(InvalidConfig::new("", "needs at least one modality")) };
        let c = first.map[0];
        if let Some(other) = inputs.iter().find(|s| s.map[0] != c) {
            return Err(InvalidConfig::new(
                "",
                format!(
                    "tokens of all branches share one width: `{}` has {c} channels, `{}` has {}",
                    first.name, other.name, other.map[0]
                ),
            ));
        }
        if c % self.heads != 0 {
            return Err(InvalidConfig::new("heads", format!("must divide the token width {c}, got {}", self.heads)));
        }
        Ok(c)
    }
}

#[typetag::serde(name = "transfuser")]
impl FusionConfig for TransfuserConfig {
    fn reads_latents(&self) -> bool {
        false
    }

    fn output_dim(&self, inputs: &[EncodedSpec]) -> Result<usize, InvalidConfig> {
        self.check(inputs)?;
        Ok(self.latent * inputs.len())
    }

    fn build(&self, inputs: &[EncodedSpec], ctx: &BuildContext) -> Result<Box<dyn Fusion>, InvalidConfig> {
        let c = self.check(inputs)?;
        let device = &ctx.device;
        let n = inputs.len() * self.grid * self.grid;
        let mut rng = ctx.rng.fork("position");
        let pos: Vec<f32> = (0..n * c).map(|_| (0.02 * rng.normal()) as f32).collect();
        let position = Param::initialized(
            ParamId::new(),
            Tensor::<2>::from_data(TensorData::new(pos, [n, c]), device).require_grad(),
        );
        let mut rng = ctx.rng.fork("blocks");
        let blocks =
            (0..self.layers).map(|_| TransformerBlock::new(c, self.heads, self.expansion, &mut rng, device)).collect();
        let heads = inputs
            .iter()
            .map(|s| LatentHead::new(s.map, self.latent, false, &mut ctx.rng.fork(&format!("head.{}", s.name)), device))
            .collect();
        let module = Transfuser { position, blocks, norm: layer_norm(c, device), heads, grid: self.grid };
        Ok(Box::new(Net::new(module, ctx.adam)))
    }

    fn parameter_count(&self, inputs: &[EncodedSpec]) -> Option<u64> {
        let c = self.check(inputs).ok()?;
        let tokens = (inputs.len() as u64).saturating_mul((self.grid as u64).saturating_pow(2));
        Some(parameters::total([
            tokens.saturating_mul(c as u64),
            TransformerBlock::parameter_count(c, self.expansion).saturating_mul(self.layers as u64),
            parameters::layer_norm(c),
            parameters::total(inputs.iter().map(|s| parameters::latent_head(s.map, self.latent))),
        ]))
    }

    /// Per block, about 12 token-by-width tensors (layer norms, q, k, v, the attention output,
    /// residuals and their gradients' saved inputs), 3 score-sized tensors per head (scores,
    /// softmax, its gradient) and 4 of the MLP's hidden width (pre- and post-GELU): at 64 px,
    /// 2 branches of 8 x 8 tokens of width 256, this is what made the estimate half the measured
    /// peak (tests/memory_estimate.rs).
    fn activation_floats(&self, inputs: &[EncodedSpec]) -> u64 {
        let Ok(c) = self.check(inputs) else { return 0 };
        let tokens = (inputs.len() as u64).saturating_mul((self.grid as u64).saturating_pow(2));
        let width = tokens.saturating_mul(c as u64);
        let scores = (self.heads as u64).saturating_mul(tokens.saturating_mul(tokens));
        let per_block = 12u64
            .saturating_mul(width)
            .saturating_add(3u64.saturating_mul(scores))
            .saturating_add(4u64.saturating_mul(width).saturating_mul(self.expansion as u64));
        per_block.saturating_mul(self.layers as u64)
    }
}

inventory::submit! {
    PluginInfo {
        kind: PluginKind::Fusion,
        name: "transfuser",
        summary: "Transfuser-like: self-attention over pooled tokens of all branches, residual back, per-branch FC",
        example: "kind = \"transfuser\"\nlayers = 2\nheads = 2\nexpansion = 2\ngrid = 8\nlatent = 50\n",
    }
}
