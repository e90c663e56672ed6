//! `conv4`: the paper's encoder. Four unpadded convs with ReLU — 5x5 s2 -> 64, 3x3 s2 -> 128,
//! 3x3 s2 -> 256, 3x3 s2 -> 256 — so 128x128 gives a 256x6x6 map (supplement C.1); then
//! flatten -> FC -> 50 -> LayerNorm. Other resolutions get their own map size; one that
//! vanishes is rejected.
//!
//! Shapes: `[B, C * stack, H, W] -> [B, 256, h, w] -> [B, latent]`.

use super::conv_stack::{ConvEncoder, ConvLayer, stack_output, trunk_parameters};
use crate::engine::Net;
use crate::plugin::error::width;
use crate::plugin::parameters;
use crate::plugin::{
    BuildContext, EncodedSpec, Encoder, EncoderConfig, InvalidConfig, ModalitySpec, PluginInfo, PluginKind, Projection,
    projection_head,
};
use serde::{Deserialize, Serialize};

/// Config of the `conv4` encoder.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Conv4Config {
    /// Latent width f^{M_i} (50 in the paper).
    #[serde(default = "default_latent")]
    pub latent: usize,
}

fn default_latent() -> usize {
    50
}

impl Default for Conv4Config {
    fn default() -> Self {
        Self { latent: default_latent() }
    }
}

/// The paper's layers.
pub const LAYERS: [ConvLayer; 4] = [
    ConvLayer { channels: 64, kernel: 5, stride: 2 },
    ConvLayer { channels: 128, kernel: 3, stride: 2 },
    ConvLayer { channels: 256, kernel: 3, stride: 2 },
    ConvLayer { channels: 256, kernel: 3, stride: 2 },
];

#[typetag::serde(name = "conv4")]
impl EncoderConfig for Conv4Config {
    fn encoded(&self, modality: &ModalitySpec) -> Result<EncodedSpec, InvalidConfig> {
        width("latent", self.latent)?;
        let map = stack_output("conv4", &LAYERS, modality)?;
        Ok(EncodedSpec { name: modality.name.clone(), map, latent: self.latent })
    }

    fn build(&self, modality: &ModalitySpec, ctx: &BuildContext) -> Result<Box<dyn Encoder>, InvalidConfig> {
        let spec = self.encoded(modality)?;
        Ok(Box::new(Net::new(ConvEncoder::new(&LAYERS, spec, false, modality, ctx), ctx.adam)))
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
        Some(trunk_parameters(&LAYERS, modality).saturating_add(parameters::latent_head(spec.map, spec.latent)))
    }

    fn projection_parameter_count(&self, modality: &ModalitySpec) -> Option<u64> {
        let spec = self.encoded(modality).ok()?;
        Some(parameters::latent_head(spec.map, spec.latent))
    }
}

inventory::submit! {
    PluginInfo {
        kind: PluginKind::Encoder,
        name: "conv4",
        summary: "the paper's 4-conv encoder (5x5/2->64, 3x3/2->128, 3x3/2->256, 3x3/2->256) + FC 50 + LayerNorm",
        example: "kind = \"conv4\"\nlatent = 50\n",
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plugin::FrameStorage;
    use crate::plugins::modality::image;

    fn image(side: usize) -> ModalitySpec {
        image::spec("rgb", "rgb", 3, (side, side, 3), FrameStorage::U8)
    }

    #[test]
    fn paper_resolution_gives_256x6x6() {
        let spec = Conv4Config::default().encoded(&image(128)).unwrap();
        assert_eq!(spec.map, [256, 6, 6]);
        assert_eq!(spec.latent, 50);
        assert_eq!(Conv4Config::default().encoded(&image(64)).unwrap().map, [256, 2, 2]);
    }

    #[test]
    fn vanishing_maps_are_rejected_with_the_resolution() {
        let err = Conv4Config::default().encoded(&image(32)).unwrap_err();
        assert!(err.message.contains("32x32") && err.message.contains("vanishes"), "{err}");
    }
}
