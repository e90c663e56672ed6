//! `fc-concat`: the supplement's wording of the global state — the per-modality feature maps
//! concatenated along channels, flattened, then FC -> `latent` -> LayerNorm.
//!
//! Shapes: maps `[B, C_i, h, w]` (same h, w) -> `[B, sum C_i, h, w]` -> `[B, latent]`.

use super::spatial::common_spatial;
use crate::engine::Net;
use crate::plugin::LatentHead;
use crate::plugin::error::width;
use crate::plugin::parameters;
use crate::plugin::{
    BuildContext, EncodedSpec, Fusion, FusionConfig, FusionModule, InvalidConfig, PluginInfo, PluginKind,
};
use burn::module::Module;
use burn::tensor::Tensor;
use serde::{Deserialize, Serialize};

/// Config of the `fc-concat` fusion.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FcConcatConfig {
    /// Width of f^g.
    #[serde(default = "default_latent")]
    pub latent: usize,
}

fn default_latent() -> usize {
    50
}

/// The `fc-concat` module.
#[derive(Module, Debug)]
pub struct FcConcat {
    head: LatentHead,
}

impl FusionModule for FcConcat {
    fn fuse(&self, maps: &[Tensor<4>], _latents: &[Tensor<2>]) -> Tensor<2> {
        self.head.forward(Tensor::cat(maps.to_vec(), 1))
    }
}

#[typetag::serde(name = "fc-concat")]
impl FusionConfig for FcConcatConfig {
    fn reads_latents(&self) -> bool {
        false
    }

    fn output_dim(&self, inputs: &[EncodedSpec]) -> Result<usize, InvalidConfig> {
        width("latent", self.latent)?;
        common_spatial("fc-concat", inputs)?;
        Ok(self.latent)
    }

    fn build(&self, inputs: &[EncodedSpec], ctx: &BuildContext) -> Result<Box<dyn Fusion>, InvalidConfig> {
        self.output_dim(inputs)?;
        let [h, w] = common_spatial("fc-concat", inputs)?;
        let channels = inputs.iter().map(|s| s.map[0]).sum();
        let head = LatentHead::new([channels, h, w], self.latent, false, &mut ctx.rng.fork("fc"), &ctx.device);
        Ok(Box::new(Net::new(FcConcat { head }, ctx.adam)))
    }

    fn parameter_count(&self, inputs: &[EncodedSpec]) -> Option<u64> {
        let [h, w] = common_spatial("fc-concat", inputs).ok()?;
        let channels = inputs.iter().map(|s| s.map[0]).sum();
        Some(parameters::latent_head([channels, h, w], self.latent))
    }
}

inventory::submit! {
    PluginInfo {
        kind: PluginKind::Fusion,
        name: "fc-concat",
        summary: "FC + LayerNorm over the channel-concatenated feature maps (the supplement's global state)",
        example: "kind = \"fc-concat\"\nlatent = 50\n",
    }
}
