//! `rgb`: 3-channel 8-bit camera frames. Preprocessing divides by 255 (the paper's code).
//!
//! Shapes: stored `[B, 3 * stack, H, W]` in 0..=255 -> `[B, 3 * stack, H, W]` in [0, 1].

pub use crate::plugin::sensor_config::RgbConfig;
use crate::plugin::{InvalidConfig, Modality, ModalityConfig, ModalitySpec, PluginInfo, PluginKind};
use burn::tensor::Tensor;

/// The runtime `rgb` modality.
pub struct Rgb(ModalitySpec);

impl Modality for Rgb {
    fn spec(&self) -> &ModalitySpec {
        &self.0
    }
    fn preprocess(&self, batch: Tensor<4>) -> Tensor<4> {
        batch.div_scalar(255.0)
    }
}

#[typetag::serde(name = "rgb")]
impl ModalityConfig for RgbConfig {
    fn validate(&self) -> Result<(), InvalidConfig> {
        RgbConfig::validate(self)
    }
    fn spec(&self) -> ModalitySpec {
        RgbConfig::spec(self)
    }
    fn build(&self, spec: &ModalitySpec) -> Box<dyn Modality> {
        Box::new(Rgb(spec.clone()))
    }
}

inventory::submit! {
    PluginInfo {
        kind: PluginKind::Modality,
        name: "rgb",
        summary: "8-bit RGB camera frames (3 channels per frame), scaled to [0, 1]",
        example: "kind = \"rgb\"\nname = \"rgb\"\nheight = 128\nwidth = 128\nstack = 3\n",
    }
}
