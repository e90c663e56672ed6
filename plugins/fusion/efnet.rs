//! `efnet`: EFNet-like event-image cross-modal attention (one "EICA" block per key/value
//! modality) on the last feature maps, then FC -> `latent` -> LayerNorm: one fused latent.
//!
//! EICA(img, evt): `fused = img + MutualAttention(LN(img), LN(evt))`, then
//! `fused += MLP(LN(fused))` (expansion 4, GELU). MutualAttention: 1x1 projections q from the
//! query map, k and v from the key/value map; q and k L2-normalised over the spatial axis;
//! attention = softmax over channels of q k^T times a learnable per-head temperature (a
//! `C/h x C/h` matrix per head); out = attn v, then a 1x1 projection.
//!
//! Which modality is the query (`query`, default the first) and which are key/value
//! (`key_value`, default all others) is configurable. With more than two modalities the query
//! map passes through one EICA block per key/value modality, in the listed order (the events of
//! each sensor refine the image in turn). With one modality the block attends to itself.
//!
//! Shapes: maps `[B, C_i, h, w]` (one h, w) -> f^g `[B, latent]`.

use super::spatial::common_spatial;
use super::tokens::{TokenMlp, from_tokens, l2_normalise, to_tokens};
use crate::engine::{InitRng, Net, layer_norm, linear, stable_softmax};
use crate::plugin::LatentHead;
use crate::plugin::parameters;
use crate::plugin::{
    BuildContext, EncodedSpec, Fusion, FusionConfig, FusionModule, InvalidConfig, PluginInfo, PluginKind,
};
use burn::module::{Module, Param, ParamId};
use burn::nn::{LayerNorm, Linear};
use burn::tensor::{Device, Tensor};
use serde::{Deserialize, Serialize};

/// Config of the `efnet` fusion.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EfnetConfig {
    /// Attention heads (4).
    #[serde(default = "default_heads")]
    pub heads: usize,
    /// MLP expansion (4).
    #[serde(default = "default_expansion")]
    pub expansion: usize,
    /// Width of the fused latent (50).
    #[serde(default = "default_latent")]
    pub latent: usize,
    /// The query modality (the image); default: the first modality.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub query: Option<String>,
    /// The key/value modalities (the events), in order; default: all the others.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub key_value: Option<Vec<String>>,
}

fn default_heads() -> usize {
    4
}
fn default_expansion() -> usize {
    4
}
fn default_latent() -> usize {
    50
}

/// One EICA block.
#[derive(Module, Debug)]
pub struct Eica {
    norm_query: LayerNorm,
    norm_kv: LayerNorm,
    q: Linear,
    k: Linear,
    v: Linear,
    out: Linear,
    temperature: Param<Tensor<1>>,
    norm_mlp: LayerNorm,
    mlp: TokenMlp,
    #[module(skip)]
    heads: usize,
}

impl Eica {
    fn new(c: usize, c_kv: usize, heads: usize, expansion: usize, rng: &mut InitRng, device: &Device) -> Self {
        Self {
            norm_query: layer_norm(c, device),
            norm_kv: layer_norm(c_kv, device),
            q: linear(c, c, rng, device),
            k: linear(c_kv, c, rng, device),
            v: linear(c_kv, c, rng, device),
            out: linear(c, c, rng, device),
            temperature: Param::initialized(ParamId::new(), Tensor::ones([heads], device).require_grad()),
            norm_mlp: layer_norm(c, device),
            mlp: TokenMlp::new(c, expansion, rng, device),
            heads,
        }
    }

    /// The parameters of one [`Eica::new`]`(c, c_kv, heads, expansion)`.
    fn parameter_count(c: usize, c_kv: usize, heads: usize, expansion: usize) -> u64 {
        parameters::total([
            parameters::layer_norm(c).saturating_mul(2),
            parameters::layer_norm(c_kv),
            parameters::linear(c, c).saturating_mul(2),
            parameters::linear(c_kv, c).saturating_mul(2),
            heads as u64,
            TokenMlp::parameter_count(c, expansion),
        ])
    }

    /// `query [B, C, h, w]`, `kv [B, C_kv, h, w]` -> `[B, C, h, w]`.
    pub fn forward(&self, query: Tensor<4>, kv: Tensor<4>) -> Tensor<4> {
        let [b, c, h, w] = query.dims();
        let (n, dh) = (h * w, c / self.heads);
        let tq = to_tokens(query);
        let tkv = self.norm_kv.forward(to_tokens(kv));
        // [B, N, C] -> [B, heads, C/heads, N]: channels are the attended axis.
        let split = |t: Tensor<3>| t.swap_dims(1, 2).reshape([b, self.heads, dh, n]);
        let q = l2_normalise(split(self.q.forward(self.norm_query.forward(tq.clone()))), 3);
        let k = l2_normalise(split(self.k.forward(tkv.clone())), 3);
        let v = split(self.v.forward(tkv));
        let temp = self.temperature.val().reshape([1, self.heads, 1, 1]);
        let attn = stable_softmax(q.matmul(k.swap_dims(2, 3)) * temp, 3); // [B, heads, dh, dh]
        let y = attn.matmul(v).reshape([b, c, n]).swap_dims(1, 2); // [B, N, C]
        let fused = tq + self.out.forward(y);
        let fused = fused.clone() + self.mlp.forward(self.norm_mlp.forward(fused));
        from_tokens(fused, h, w)
    }
}

/// The `efnet` module.
#[derive(Module, Debug)]
pub struct Efnet {
    blocks: Vec<Eica>,
    head: LatentHead,
    #[module(skip)]
    query: usize,
    #[module(skip)]
    key_value: Vec<usize>,
}

impl FusionModule for Efnet {
    fn fuse(&self, maps: &[Tensor<4>], _latents: &[Tensor<2>]) -> Tensor<2> {
        let fused = self
            .blocks
            .iter()
            .zip(&self.key_value)
            .fold(maps[self.query].clone(), |x, (block, &j)| block.forward(x, maps[j].clone()));
        self.head.forward(fused)
    }
}

impl EfnetConfig {
    /// The query index and the key/value indices, checked against the modality names.
    fn roles(&self, inputs: &[EncodedSpec]) -> Result<(usize, Vec<usize>), InvalidConfig> {
        let names: Vec<&str> = inputs.iter().map(|s| s.name.as_str()).collect();
        let find = |field: &str, n: &str| {
            names.iter().position(|m| *m == n).ok_or_else(|| {
                InvalidConfig::new(field, format!("no modality named `{n}`; modalities are {}", names.join(", ")))
            })
        };
        let query = match &self.query {
            Some(n) => find("query", n)?,
            None => 0,
        };
        let kv = match &self.key_value {
            Some(list) => list.iter().map(|n| find("key_value", n)).collect::<Result<Vec<_>, _>>()?,
            None if inputs.len() == 1 => vec![0],
            None => (0..inputs.len()).filter(|&i| i != query).collect(),
        };
        if kv.is_empty() {
            return Err(InvalidConfig::new("key_value", "needs at least one key/value modality"));
        }
        Ok((query, kv))
    }

    fn check(&self, inputs: &[EncodedSpec]) -> Result<(usize, Vec<usize>), InvalidConfig> {
        use crate::plugin::error::{MAX_EXPANSION, at_most, width};
        width("heads", self.heads)?;
        at_most("expansion", self.expansion, MAX_EXPANSION)?;
        width("latent", self.latent)?;
        common_spatial("efnet", inputs)?;
        let roles = self.roles(inputs)?;
        let c = inputs[roles.0].map[0];
        if !c.is_multiple_of(self.heads) {
            return Err(InvalidConfig::new(
                "heads",
                format!("must divide the query's {c} channels, got {}", self.heads),
            ));
        }
        Ok(roles)
    }
}

#[typetag::serde(name = "efnet")]
impl FusionConfig for EfnetConfig {
    fn reads_latents(&self) -> bool {
        false
    }

    fn output_dim(&self, inputs: &[EncodedSpec]) -> Result<usize, InvalidConfig> {
        self.check(inputs)?;
        Ok(self.latent)
    }

    fn build(&self, inputs: &[EncodedSpec], ctx: &BuildContext) -> Result<Box<dyn Fusion>, InvalidConfig> {
        let (query, key_value) = self.check(inputs)?;
        let device = &ctx.device;
        let c = inputs[query].map[0];
        let mut rng = ctx.rng.fork("eica");
        let blocks = key_value
            .iter()
            .map(|&j| Eica::new(c, inputs[j].map[0], self.heads, self.expansion, &mut rng, device))
            .collect();
        let head = LatentHead::new(inputs[query].map, self.latent, false, &mut ctx.rng.fork("head"), device);
        Ok(Box::new(Net::new(Efnet { blocks, head, query, key_value }, ctx.adam)))
    }

    fn parameter_count(&self, inputs: &[EncodedSpec]) -> Option<u64> {
        let (query, key_value) = self.check(inputs).ok()?;
        let c = inputs[query].map[0];
        let blocks = key_value.iter().map(|&j| Eica::parameter_count(c, inputs[j].map[0], self.heads, self.expansion));
        Some(parameters::total(blocks).saturating_add(parameters::latent_head(inputs[query].map, self.latent)))
    }
}

inventory::submit! {
    PluginInfo {
        kind: PluginKind::Fusion,
        name: "efnet",
        summary: "EFNet-like: channel-wise cross-modal attention (image query, events key/value) + MLP, one fused latent",
        example: "kind = \"efnet\"\nheads = 4\nexpansion = 4\nlatent = 50\n",
    }
}
