//! `rgb`: 3-channel 8-bit camera frames. Preprocessing divides by 255 (the paper's code).
//!
//! Shapes: stored `[B, 3 * stack, H, W]` in 0..=255 -> `[B, 3 * stack, H, W]` in [0, 1].

use super::image;
use crate::plugin::{FrameStorage, InvalidConfig, Modality, ModalityConfig, ModalitySpec, PluginInfo, PluginKind};
use burn::tensor::Tensor;
use serde::{Deserialize, Serialize};

/// Config of the `rgb` modality.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RgbConfig {
    /// Name in configs and metrics (default `rgb`).
    #[serde(default = "default_name")]
    pub name: String,
    /// Image rows.
    #[serde(default = "image::default_side")]
    pub height: usize,
    /// Image columns.
    #[serde(default = "image::default_side")]
    pub width: usize,
    /// Frames stacked per observation.
    #[serde(default = "image::default_stack")]
    pub stack: usize,
}

fn default_name() -> String {
    "rgb".into()
}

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
        image::validate(self.height, self.width, self.stack)
    }
    fn spec(&self) -> ModalitySpec {
        image::spec(&self.name, "rgb", 3, (self.height, self.width, self.stack), FrameStorage::U8)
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
