//! `sac-ae`: the DBC / SAC-AE pixel encoder. Four unpadded 3x3 convs of 32 filters with ReLU,
//! the first with stride 2, the rest stride 1; then flatten -> FC -> 50 -> LayerNorm -> tanh
//! (`tanh = false` drops the tanh, as mmrl's builds before it had).
//!
//! Shapes: `[B, C * stack, H, W] -> [B, 32, (H - 3) / 2 - 5, ..] -> [B, latent]` (84 -> 35).

use super::conv_stack::{ConvEncoder, ConvLayer, stack_output, trunk_parameters};
use crate::engine::Net;
use crate::plugin::error::width;
use crate::plugin::parameters;
use crate::plugin::{
    BuildContext, EncodedSpec, Encoder, EncoderConfig, InvalidConfig, ModalitySpec, PluginInfo, PluginKind, Projection,
    projection_head,
};
use serde::{Deserialize, Serialize};

/// Config of the `sac-ae` encoder.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SacAeConfig {
    /// Filters per conv (32 in SAC-AE).
    #[serde(default = "default_filters")]
    pub filters: usize,
    /// Latent width (50).
    #[serde(default = "default_latent")]
    pub latent: usize,
    /// A tanh after the LayerNorm, as SAC-AE / DBC's pixel encoder (true).
    #[serde(default = "default_tanh")]
    pub tanh: bool,
}

fn default_tanh() -> bool {
    true
}

fn default_filters() -> usize {
    32
}
fn default_latent() -> usize {
    50
}

impl SacAeConfig {
    fn layers(&self) -> [ConvLayer; 4] {
        let c = self.filters;
        [
            ConvLayer { channels: c, kernel: 3, stride: 2 },
            ConvLayer { channels: c, kernel: 3, stride: 1 },
            ConvLayer { channels: c, kernel: 3, stride: 1 },
            ConvLayer { channels: c, kernel: 3, stride: 1 },
        ]
    }
}

#[typetag::serde(name = "sac-ae")]
impl EncoderConfig for SacAeConfig {
    fn encoded(&self, modality: &ModalitySpec) -> Result<EncodedSpec, InvalidConfig> {
        width("filters", self.filters)?;
        width("latent", self.latent)?;
        let map = stack_output("sac-ae", &self.layers(), modality)?;
        Ok(EncodedSpec { name: modality.name.clone(), map, latent: self.latent })
    }

    fn build(&self, modality: &ModalitySpec, ctx: &BuildContext) -> Result<Box<dyn Encoder>, InvalidConfig> {
        let spec = self.encoded(modality)?;
        Ok(Box::new(Net::new(ConvEncoder::new(&self.layers(), spec, self.tanh, modality, ctx), ctx.adam)))
    }

    fn build_projection(
        &self,
        modality: &ModalitySpec,
        ctx: &BuildContext,
    ) -> Result<Box<dyn Projection>, InvalidConfig> {
        Ok(projection_head(&self.encoded(modality)?, self.tanh, ctx))
    }

    fn parameter_count(&self, modality: &ModalitySpec) -> Option<u64> {
        let spec = self.encoded(modality).ok()?;
        Some(trunk_parameters(&self.layers(), modality).saturating_add(parameters::latent_head(spec.map, spec.latent)))
    }

    fn projection_parameter_count(&self, modality: &ModalitySpec) -> Option<u64> {
        let spec = self.encoded(modality).ok()?;
        Some(parameters::latent_head(spec.map, spec.latent))
    }
}

inventory::submit! {
    PluginInfo {
        kind: PluginKind::Encoder,
        name: "sac-ae",
        summary: "DBC/SAC-AE pixel encoder: 4 convs of 32 3x3 filters (first stride 2) + FC 50 + LayerNorm + tanh",
        example: "kind = \"sac-ae\"\nfilters = 32\nlatent = 50\ntanh = true\n",
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plugin::FrameStorage;
    use crate::plugins::modality::image;

    #[test]
    fn dmc_resolution_gives_35x35() {
        let m = image::spec("rgb", "rgb", 3, (84, 84, 3), FrameStorage::U8);
        let cfg = SacAeConfig { filters: 32, latent: 50, tanh: true };
        assert_eq!(cfg.encoded(&m).unwrap().map, [32, 35, 35]);
        let zero = SacAeConfig { filters: 0, latent: 50, tanh: true };
        assert_eq!(zero.encoded(&m).unwrap_err().field, "filters");
    }

    #[test]
    fn the_latent_ends_in_a_tanh_unless_turned_off() {
        use crate::engine::device::cpu;
        use crate::engine::init::InitRng;
        use burn::tensor::{Tensor, TensorData};
        let m = image::spec("rgb", "rgb", 3, (16, 16, 1), FrameStorage::U8);
        let latent = |tanh: bool| {
            let cfg = SacAeConfig { filters: 4, latent: 8, tanh };
            let spec = cfg.encoded(&m).unwrap();
            let head = crate::plugin::LatentHead::new(spec.map, 8, tanh, &mut InitRng::new(1), &cpu());
            let shape = [2, spec.map[0], spec.map[1], spec.map[2]];
            let values: Vec<f32> =
                (0..shape.iter().product::<usize>()).map(|i| ((i * 37 % 101) as f32 - 50.0) / 10.0).collect();
            let map = Tensor::<4>::from_data(TensorData::new(values, shape), &cpu());
            head.forward(map).into_data().try_to_vec::<f32>().unwrap()
        };
        let (with, without) = (latent(true), latent(false));
        assert!(with.iter().all(|v| v.abs() < 1.0), "{with:?}");
        // LayerNorm output has unit variance: some entries exceed 1 without the tanh, and the
        // tanh maps each one exactly.
        assert!(without.iter().any(|v| v.abs() > 1.0), "{without:?}");
        for (a, b) in with.iter().zip(&without) {
            assert!((a - b.tanh()).abs() < 1e-5, "{a} vs tanh({b})");
        }
    }
}
