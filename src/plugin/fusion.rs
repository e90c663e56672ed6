//! Fusion (feature level): per-modality maps and latents -> the global state f^g.

use super::{BuildContext, EncodedSpec, InvalidConfig};
use crate::engine::{Net, Trainable};
use burn::module::Module;
use burn::tensor::Tensor;
use std::fmt::Debug;

/// A fusion's TOML table (`[fusion]` with `kind = "concat"`, ...).
#[typetag::serde(tag = "kind")]
pub trait FusionConfig: Debug + Send + Sync {
    /// Check the settings against the encoders' outputs and return the width of f^g.
    fn output_dim(&self, inputs: &[EncodedSpec]) -> Result<usize, InvalidConfig>;
    /// The runtime fusion.
    fn build(&self, inputs: &[EncodedSpec], ctx: &BuildContext) -> Result<Box<dyn Fusion>, InvalidConfig>;
    /// Whether `fuse` reads the per-modality latents (true) or only the feature maps (false).
    /// The agent gives the actor its own projection heads only when the latents are read.
    fn reads_latents(&self) -> bool {
        true
    }
    /// The parameters of one fusion `build` makes for `inputs` (one copy; see
    /// [`super::parameters`]), for the memory estimate. `None` (the default): not known, and the
    /// estimate says it left the fusion out.
    fn parameter_count(&self, _inputs: &[EncodedSpec]) -> Option<u64> {
        None
    }
    /// The activations one sample's fusion keeps for the backward pass, in `f32` values, beyond
    /// the feature maps and latents themselves (attention tokens, scores, MLP layers), for the
    /// memory estimate. The default 0 suits fusions that only reshape, concatenate or project.
    fn activation_floats(&self, _inputs: &[EncodedSpec]) -> u64 {
        0
    }
}

/// A fusion at run time.
pub trait Fusion: Trainable {
    /// `maps[i]`: `[B, C_i, h_i, w_i]`, `latents[i]`: `[B, L_i]`, in modality order
    /// -> f^g `[B, G]`.
    fn fuse(&self, maps: &[Tensor<4>], latents: &[Tensor<2>]) -> Tensor<2>;
    /// A target copy.
    fn boxed_target(&self) -> Box<dyn Fusion>;
}

/// The forward pass of a fusion's burn module; [`Net`] makes it a [`Fusion`].
pub trait FusionModule: Module + 'static {
    /// See [`Fusion::fuse`].
    fn fuse(&self, maps: &[Tensor<4>], latents: &[Tensor<2>]) -> Tensor<2>;
}

impl<M: FusionModule> Fusion for Net<M> {
    fn fuse(&self, maps: &[Tensor<4>], latents: &[Tensor<2>]) -> Tensor<2> {
        self.module().fuse(maps, latents)
    }
    fn boxed_target(&self) -> Box<dyn Fusion> {
        Box::new(self.target_copy())
    }
}
