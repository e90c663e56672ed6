//! The plugin API: the four core traits (Modality, Encoder, Fusion, ValueEstimator), Env, the
//! specs that flow between them, and the registry.
//!
//! Every plugin kind has the same three parts:
//! - a config struct (`#[serde(deny_unknown_fields)]`, paper defaults) implementing the kind's
//!   `#[typetag::serde(tag = "kind")]` config trait, with `validate` and `build`;
//! - for tensor plugins, a burn module implementing the kind's module trait (`EncoderModule`,
//!   `FusionModule`, `ValueModule`), which [`crate::engine::Net`] turns into the runtime trait
//!   object (`Box<dyn Encoder>`, ...), trainable, soft-updatable and saveable;
//! - a [`PluginInfo`] submitted to the registry with `inventory::submit!`.
//!
//! Files: [`modality`], [`encoder`], [`fusion`], [`value`] (config trait + runtime trait per
//! kind), [`context`] (what every `build` receives besides the specs), [`latent_head`] (flatten
//! -> FC -> LayerNorm and the actor's projection head, shared by encoders and fusions),
//! [`parameters`] (parameter counts of the standard layers, for the memory estimate),
//! [`compliance`] (the check every registered plugin must pass); the env API's modules
//! re-exported.

pub mod compliance;
pub mod context;
pub mod encoder;
pub mod fusion;
pub mod latent_head;
pub mod modality;
pub mod parameters;
pub mod value;

// The env API (its own crate, `mmrl-env`, so simulators build without the learning stack).
pub use mmrl_env::{env, error, picture, registry, sensor_config, sensors, spec};

pub use context::BuildContext;
pub use encoder::{Encoder, EncoderConfig, EncoderModule, Projection, ProjectionModule};
pub use env::{Env, EnvConfig, Observation, Transition};
pub use error::InvalidConfig;
pub use fusion::{Fusion, FusionConfig, FusionModule};
pub use latent_head::{LatentHead, projection_head};
pub use modality::{Modality, ModalityConfig};
pub use registry::{PluginInfo, PluginKind, plugins, plugins_of};
pub use spec::{ActionSpec, EncodedSpec, EnvSpec, FrameShape, FrameStorage, ModalitySpec, ValueSpec};
pub use value::{
    BranchTargets, BranchValue, ValueConfig, ValueEstimator, ValueInput, ValueModule, ValueOutput, ValueRole,
    branch_target,
};
