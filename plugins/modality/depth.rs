//! `depth`: metric depth maps (1 channel per frame), scaled to [0, 1] by `max_range` metres.
//!
//! Shapes: `[B, stack, H, W]` in metres -> `[B, stack, H, W]` in [0, 1].

use super::image;
use crate::plugin::{FrameStorage, InvalidConfig, Modality, ModalityConfig, ModalitySpec, PluginInfo, PluginKind};
use burn::tensor::Tensor;
use serde::{Deserialize, Serialize};

/// Config of the `depth` modality.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DepthConfig {
    /// Name in configs and metrics (default `depth`).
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
    /// Depth (metres) that maps to 1; farther is clipped.
    #[serde(default = "default_range")]
    pub max_range: f32,
}

fn default_name() -> String {
    "depth".into()
}
fn default_range() -> f32 {
    100.0
}

/// The runtime `depth` modality.
pub struct Depth {
    spec: ModalitySpec,
    max_range: f32,
}

impl Modality for Depth {
    fn spec(&self) -> &ModalitySpec {
        &self.spec
    }
    fn preprocess(&self, batch: Tensor<4>) -> Tensor<4> {
        batch.div_scalar(self.max_range).clamp(0.0, 1.0)
    }
}

#[typetag::serde(name = "depth")]
impl ModalityConfig for DepthConfig {
    fn validate(&self) -> Result<(), InvalidConfig> {
        if !(self.max_range.is_finite() && self.max_range > 0.0) {
            return Err(InvalidConfig::new(
                "max_range",
                format!("must be a positive number of metres, got {}", self.max_range),
            ));
        }
        image::validate(self.height, self.width, self.stack)
    }
    fn spec(&self) -> ModalitySpec {
        image::spec(&self.name, "depth", 1, (self.height, self.width, self.stack), FrameStorage::U16)
    }
    fn build(&self, spec: &ModalitySpec) -> Box<dyn Modality> {
        Box::new(Depth { spec: spec.clone(), max_range: self.max_range })
    }
}

inventory::submit! {
    PluginInfo {
        kind: PluginKind::Modality,
        name: "depth",
        summary: "metric depth maps (1 channel per frame), scaled to [0, 1] by max_range",
        example: "kind = \"depth\"\nname = \"depth\"\nheight = 128\nwidth = 128\nstack = 3\nmax_range = 100.0\n",
    }
}
