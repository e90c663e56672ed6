//! Encoder: one per modality; observation stack -> feature map (trunk) -> latent f^{M_i} (head).
//!
//! The trunk (convolutions) is shared by actor and critic; each has its own projection head
//! (FC + LayerNorm), which is why the config builds the two separately.

use super::{BuildContext, EncodedSpec, InvalidConfig, ModalitySpec};
use crate::engine::{Net, Trainable};
use burn::module::Module;
use burn::tensor::Tensor;
use std::fmt::Debug;

/// An encoder's TOML table (`[encoder]` with `kind = "conv4"`, ...).
#[typetag::serde(tag = "kind")]
pub trait EncoderConfig: Debug + Send + Sync {
    /// Check the settings against the modality and return the sizes it will produce
    /// (an image too small for the conv stack is an error here).
    fn encoded(&self, modality: &ModalitySpec) -> Result<EncodedSpec, InvalidConfig>;
    /// Trunk plus the critic's projection head.
    fn build(&self, modality: &ModalitySpec, ctx: &BuildContext) -> Result<Box<dyn Encoder>, InvalidConfig>;
    /// A further projection head of the same shape (the actor's own).
    fn build_projection(
        &self,
        modality: &ModalitySpec,
        ctx: &BuildContext,
    ) -> Result<Box<dyn Projection>, InvalidConfig>;
    /// The parameters of one encoder `build` makes for `modality` (trunk and head, one copy; see
    /// [`super::parameters`]), for the memory estimate. `None` (the default): not known, and the
    /// estimate says it left this encoder out.
    fn parameter_count(&self, _modality: &ModalitySpec) -> Option<u64> {
        None
    }
    /// The parameters of one head `build_projection` makes; `None` (the default): not known.
    fn projection_parameter_count(&self, _modality: &ModalitySpec) -> Option<u64> {
        None
    }
}

/// An encoder at run time.
pub trait Encoder: Trainable {
    /// Its sizes.
    fn spec(&self) -> &EncodedSpec;
    /// Trunk: preprocessed observations `[B, C * stack, H, W]` -> feature map `[B, C', h, w]`.
    fn features(&self, obs: Tensor<4>) -> Tensor<4>;
    /// Head: feature map `[B, C', h, w]` -> latent `[B, latent]`.
    fn project(&self, map: Tensor<4>) -> Tensor<2>;
    /// Whether, under [`crate::engine::kernel_choice::with_itemwise_convs`], `features` of a batch
    /// gives each item exactly the bits `features` of that item alone gives (true for a trunk of
    /// the conv layer and element-wise ops). `false`, the default (a matmul's rounding depends on
    /// its row count), makes a batched evaluation run the trunk one item at a time.
    fn features_itemwise(&self) -> bool {
        false
    }
    /// A target copy (same values, no gradients, no optimiser).
    fn boxed_target(&self) -> Box<dyn Encoder>;
}

/// The forward pass an encoder's burn module provides; [`Net`] makes it an [`Encoder`].
pub trait EncoderModule: Module + 'static {
    /// See [`Encoder::spec`].
    fn spec(&self) -> &EncodedSpec;
    /// See [`Encoder::features`].
    fn features(&self, obs: Tensor<4>) -> Tensor<4>;
    /// See [`Encoder::project`].
    fn project(&self, map: Tensor<4>) -> Tensor<2>;
    /// See [`Encoder::features_itemwise`].
    fn features_itemwise(&self) -> bool {
        false
    }
}

impl<M: EncoderModule> Encoder for Net<M> {
    fn spec(&self) -> &EncodedSpec {
        self.module().spec()
    }
    fn features(&self, obs: Tensor<4>) -> Tensor<4> {
        self.module().features(obs)
    }
    fn project(&self, map: Tensor<4>) -> Tensor<2> {
        self.module().project(map)
    }
    fn features_itemwise(&self) -> bool {
        self.module().features_itemwise()
    }
    fn boxed_target(&self) -> Box<dyn Encoder> {
        Box::new(self.target_copy())
    }
}

/// A projection head at run time: feature map -> latent.
pub trait Projection: Trainable {
    /// `[B, C', h, w]` -> `[B, latent]`.
    fn project(&self, map: Tensor<4>) -> Tensor<2>;
    /// A target copy.
    fn boxed_target(&self) -> Box<dyn Projection>;
}

/// The forward pass of a projection head's burn module.
pub trait ProjectionModule: Module + 'static {
    /// See [`Projection::project`].
    fn project(&self, map: Tensor<4>) -> Tensor<2>;
}

impl<M: ProjectionModule> Projection for Net<M> {
    fn project(&self, map: Tensor<4>) -> Tensor<2> {
        self.module().project(map)
    }
    fn boxed_target(&self) -> Box<dyn Projection> {
        Box::new(self.target_copy())
    }
}
