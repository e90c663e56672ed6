//! What the image modalities share: the size settings and their checks.

use crate::plugin::error::at_most;
use crate::plugin::sensors::MIN_SIDE;
use crate::plugin::{FrameShape, FrameStorage, InvalidConfig, ModalitySpec};

/// Check an image modality's sizes.
pub fn validate(height: usize, width: usize, stack: usize) -> Result<(), InvalidConfig> {
    for (field, v) in [("height", height), ("width", width)] {
        if v < MIN_SIDE {
            return Err(InvalidConfig::new(field, format!("must be at least {MIN_SIDE} pixels, got {v}")));
        }
    }
    at_most("stack", stack, crate::plugin::error::MAX_STACK)
}

/// The spec of an image modality.
pub fn spec(
    name: &str,
    kind: &str,
    channels: usize,
    (height, width, stack): (usize, usize, usize),
    storage: FrameStorage,
) -> ModalitySpec {
    ModalitySpec {
        name: name.to_string(),
        kind: kind.to_string(),
        frame: FrameShape::Image { channels, height, width },
        stack,
        storage,
        options: Default::default(),
    }
}

/// Serde default: 128 pixels (the paper's resolution).
pub fn default_side() -> usize {
    128
}

/// Serde default: 3 stacked frames (the paper's stack).
pub fn default_stack() -> usize {
    3
}
