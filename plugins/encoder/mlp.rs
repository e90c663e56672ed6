//! `mlp`: the encoder for vector observations. Trunk: an MLP with ReLU after every layer
//! (none when `hidden` is empty: the trunk passes the observation through); head:
//! FC -> latent -> LayerNorm.
//!
//! Shapes: `[B, D * stack, 1, 1] -> [B, hidden_last, 1, 1] -> [B, latent]`.

use crate::engine::Net;
use crate::engine::layers::linear;
use crate::plugin::error::width;
use crate::plugin::parameters;
use crate::plugin::{
    BuildContext, EncodedSpec, Encoder, EncoderConfig, EncoderModule, FrameShape, InvalidConfig, LatentHead,
    ModalitySpec, PluginInfo, PluginKind, Projection, projection_head,
};
use burn::module::Module;
use burn::nn::Linear;
use burn::tensor::{Tensor, activation::relu};
use serde::{Deserialize, Serialize};

/// Config of the `mlp` encoder.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MlpEncoderConfig {
    /// Hidden widths of the trunk.
    #[serde(default = "default_hidden")]
    pub hidden: Vec<usize>,
    /// Latent width.
    #[serde(default = "default_latent")]
    pub latent: usize,
}

fn default_hidden() -> Vec<usize> {
    vec![256]
}
fn default_latent() -> usize {
    50
}

impl Default for MlpEncoderConfig {
    fn default() -> Self {
        Self { hidden: default_hidden(), latent: default_latent() }
    }
}

/// The `mlp` encoder's module.
#[derive(Module, Debug)]
pub struct MlpEncoder {
    trunk: Vec<Linear>,
    head: LatentHead,
    #[module(skip)]
    spec: EncodedSpec,
}

impl EncoderModule for MlpEncoder {
    fn spec(&self) -> &EncodedSpec {
        &self.spec
    }
    fn features(&self, obs: Tensor<4>) -> Tensor<4> {
        let [b, _, _, _] = obs.dims();
        let x = self.trunk.iter().fold(obs.flatten::<2>(1, 3), |x, l| relu(l.forward(x)));
        let d = x.dims()[1];
        x.reshape([b, d, 1, 1])
    }
    fn project(&self, map: Tensor<4>) -> Tensor<2> {
        self.head.forward(map)
    }
}

#[typetag::serde(name = "mlp")]
impl EncoderConfig for MlpEncoderConfig {
    fn encoded(&self, modality: &ModalitySpec) -> Result<EncodedSpec, InvalidConfig> {
        width("latent", self.latent)?;
        for (i, &h) in self.hidden.iter().enumerate() {
            width(&format!("hidden[{i}]"), h)?;
        }
        if !matches!(modality.frame, FrameShape::Vector { .. }) {
            return Err(InvalidConfig::new(
                "",
                format!(
                    "`mlp` encodes vector modalities; `{}` is an image (use kind = \"conv4\" or \"sac-ae\")",
                    modality.name
                ),
            ));
        }
        let d = self.hidden.last().copied().unwrap_or(modality.observation_shape()[0]);
        Ok(EncodedSpec { name: modality.name.clone(), map: [d, 1, 1], latent: self.latent })
    }

    fn build(&self, modality: &ModalitySpec, ctx: &BuildContext) -> Result<Box<dyn Encoder>, InvalidConfig> {
        let spec = self.encoded(modality)?;
        let mut rng = ctx.rng.fork("trunk");
        let mut d_in = modality.observation_shape()[0];
        let trunk = self
            .hidden
            .iter()
            .map(|&h| {
                let l = linear(d_in, h, &mut rng, &ctx.device);
                d_in = h;
                l
            })
            .collect();
        let head = LatentHead::new(spec.map, spec.latent, false, &mut ctx.rng.fork("head"), &ctx.device);
        Ok(Box::new(Net::new(MlpEncoder { trunk, head, spec }, ctx.adam)))
    }

    fn build_projection(
        &self,
        modality: &ModalitySpec,
        ctx: &BuildContext,
    ) -> Result<Box<dyn Projection>, InvalidConfig> {
        Ok(projection_head(&self.encoded(modality)?, false, ctx))
    }

    fn parameter_count(&self, modality: &ModalitySpec) -> Option<u64> {
        let spec = self.encoded(modality).ok()?;
        let mut d_in = modality.observation_shape()[0];
        let trunk = parameters::total(self.hidden.iter().map(|&h| {
            let n = parameters::linear(d_in, h);
            d_in = h;
            n
        }));
        Some(trunk.saturating_add(parameters::latent_head(spec.map, spec.latent)))
    }

    fn projection_parameter_count(&self, modality: &ModalitySpec) -> Option<u64> {
        let spec = self.encoded(modality).ok()?;
        Some(parameters::latent_head(spec.map, spec.latent))
    }
}

inventory::submit! {
    PluginInfo {
        kind: PluginKind::Encoder,
        name: "mlp",
        summary: "vector-observation encoder: MLP trunk (ReLU) + FC latent + LayerNorm",
        example: "kind = \"mlp\"\nhidden = [256]\nlatent = 50\n",
    }
}
