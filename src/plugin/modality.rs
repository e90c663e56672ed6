//! Modality: a named sensor representation (RGB frame, event voxel grid, depth map, state).

use super::{InvalidConfig, ModalitySpec};
use burn::tensor::Tensor;
use std::fmt::Debug;

/// A modality's TOML table (`[[modality]]` with `kind = "rgb"`, ...).
#[typetag::serde(tag = "kind")]
pub trait ModalityConfig: Debug + Send + Sync {
    /// Reject impossible settings (zero sizes, ...).
    fn validate(&self) -> Result<(), InvalidConfig>;
    /// The spec this config describes (name defaults to the kind). A vector modality whose
    /// length only the env knows reports `dim = 0`; the env's spec fills it in.
    fn spec(&self) -> ModalitySpec;
    /// The runtime modality for the env-resolved `spec`.
    fn build(&self, spec: &ModalitySpec) -> Box<dyn Modality>;
}

/// A modality at run time: its spec and how a stored batch becomes network input.
pub trait Modality: Send + Sync {
    /// What it produces.
    fn spec(&self) -> &ModalitySpec;
    /// Stacked stored frames `[B, C * stack, H, W]` (raw values: RGB in 0..=255, ...) ->
    /// network input of the same shape (RGB / 255, events standardised, ...).
    fn preprocess(&self, batch: Tensor<4>) -> Tensor<4>;
}
