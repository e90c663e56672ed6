//! Moving between feature maps and token sequences, and the attention pieces the attention
//! fusions share.

use crate::engine::gelu::gelu;
use crate::engine::{InitRng, layer_norm, linear, stable_softmax};
use crate::plugin::parameters;
use burn::module::Module;
use burn::nn::{LayerNorm, Linear};
use burn::tensor::{Device, Tensor};

/// `[B, C, H, W] -> [B, H * W, C]`.
pub fn to_tokens(map: Tensor<4>) -> Tensor<3> {
    let [b, c, h, w] = map.dims();
    map.reshape([b, c, h * w]).swap_dims(1, 2)
}

/// `[B, H * W, C] -> [B, C, H, W]`.
pub fn from_tokens(tokens: Tensor<3>, h: usize, w: usize) -> Tensor<4> {
    let [b, n, c] = tokens.dims();
    assert_eq!(n, h * w, "token count must be h * w");
    tokens.swap_dims(1, 2).reshape([b, c, h, w])
}

/// A position-wise MLP `C -> expansion * C -> GELU -> C`.
#[derive(Module, Debug)]
pub struct TokenMlp {
    up: Linear,
    down: Linear,
}

impl TokenMlp {
    /// For tokens of width `dim`.
    pub fn new(dim: usize, expansion: usize, rng: &mut InitRng, device: &Device) -> Self {
        Self { up: linear(dim, dim * expansion, rng, device), down: linear(dim * expansion, dim, rng, device) }
    }

    /// `[B, N, C] -> [B, N, C]`.
    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        self.down.forward(gelu(self.up.forward(x)))
    }

    /// The parameters of one [`TokenMlp::new`]`(dim, expansion)`.
    pub fn parameter_count(dim: usize, expansion: usize) -> u64 {
        let wide = dim.saturating_mul(expansion);
        parameters::linear(dim, wide).saturating_add(parameters::linear(wide, dim))
    }
}

/// Multi-head self-attention over tokens.
#[derive(Module, Debug)]
pub struct SelfAttention {
    q: Linear,
    k: Linear,
    v: Linear,
    out: Linear,
    #[module(skip)]
    heads: usize,
}

impl SelfAttention {
    /// `heads` heads over tokens of width `dim` (`dim % heads == 0`).
    pub fn new(dim: usize, heads: usize, rng: &mut InitRng, device: &Device) -> Self {
        Self {
            q: linear(dim, dim, rng, device),
            k: linear(dim, dim, rng, device),
            v: linear(dim, dim, rng, device),
            out: linear(dim, dim, rng, device),
            heads,
        }
    }

    /// `[B, N, C] -> [B, N, C]`.
    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        let [b, n, c] = x.dims();
        let dh = c / self.heads;
        let split = |t: Tensor<3>| t.reshape([b, n, self.heads, dh]).swap_dims(1, 2); // [B, h, N, dh]
        let q = split(self.q.forward(x.clone()));
        let k = split(self.k.forward(x.clone()));
        let v = split(self.v.forward(x));
        let scores = q.matmul(k.swap_dims(2, 3)).div_scalar((dh as f64).sqrt());
        let y = stable_softmax(scores, 3).matmul(v); // [B, h, N, dh]
        self.out.forward(y.swap_dims(1, 2).reshape([b, n, c]))
    }
}

/// A pre-LayerNorm transformer block: `x + Attn(LN(x))`, then `x + MLP(LN(x))`.
#[derive(Module, Debug)]
pub struct TransformerBlock {
    norm1: LayerNorm,
    attention: SelfAttention,
    norm2: LayerNorm,
    mlp: TokenMlp,
}

impl TransformerBlock {
    /// A block over tokens of width `dim`.
    pub fn new(dim: usize, heads: usize, expansion: usize, rng: &mut InitRng, device: &Device) -> Self {
        Self {
            norm1: layer_norm(dim, device),
            attention: SelfAttention::new(dim, heads, rng, device),
            norm2: layer_norm(dim, device),
            mlp: TokenMlp::new(dim, expansion, rng, device),
        }
    }

    /// The parameters of one [`TransformerBlock::new`]`(dim, _, expansion)`: two LayerNorms, the
    /// four attention projections and the token MLP.
    pub fn parameter_count(dim: usize, expansion: usize) -> u64 {
        parameters::total([
            parameters::layer_norm(dim).saturating_mul(2),
            parameters::linear(dim, dim).saturating_mul(4),
            TokenMlp::parameter_count(dim, expansion),
        ])
    }

    /// `[B, N, C] -> [B, N, C]`.
    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        let x = x.clone() + self.attention.forward(self.norm1.forward(x));
        x.clone() + self.mlp.forward(self.norm2.forward(x))
    }
}

/// L2-normalise along `dim`: `x / sqrt(sum x^2 + 1e-12)` (the epsilon inside the root keeps
/// the gradient finite at x = 0).
pub fn l2_normalise<const D: usize>(x: Tensor<D>, dim: usize) -> Tensor<D> {
    let norm = x.clone().powi_scalar(2).sum_dim(dim).add_scalar(1e-12).sqrt();
    x / norm
}
