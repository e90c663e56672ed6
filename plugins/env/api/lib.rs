//! mmrl's env API: what a simulator plugin needs and nothing of the learning stack (no burn).
//!
//! The [`Env`] and [`EnvConfig`] traits, the observations and transitions an env returns, the
//! specs that describe its modalities and actions, the [`InvalidConfig`] error with the bounds
//! every plugin's `validate` uses, the plugin registry ([`PluginInfo`], submitted with
//! `inventory::submit!`), and the sensor conventions the modalities and simulators share.
//! `mmrl` re-exports all of it as `mmrl::plugin`, so a plugin names the same items either way;
//! a simulator crate (`mmrl-highway`, `mmrl-dmc`) depends on this crate alone and builds and
//! tests without burn.
//!
//! - [`env`](mod@env): [`Env`], [`EnvConfig`] (typetag), [`Observation`], [`Transition`].
//! - [`spec`]: `ModalitySpec`, `ActionSpec`, `EnvSpec`, `EncodedSpec`, `ValueSpec`.
//! - [`registry`]: [`PluginInfo`] through inventory, sorted listings.
//! - [`error`]: [`InvalidConfig`] and the bounds every `validate` uses.
//! - [`sensors`]: what sensors and simulators share: `MIN_SIDE`, log depth, the DVS time axis,
//!   `refuse_vehicles` (envs without traffic).
//! - [`sensor_config`]: the `[[modality]]` tables of rgb / events / depth / state (serde,
//!   validate, spec) and the typed readers of a spec's options; mmrl's modality plugins register
//!   these types, the Python package reads the same tables.
//! - [`memory`]: the cameras' render buffers and the machine's memory, for the size checks every
//!   front end makes before building an env.
//! - [`presets`]: named presets laid under a study's table (`lay_under`, `find`).
//! - [`picture`]: frames as pictures (RGB, events red / blue, depth grey), side by side, GIF;
//!   `rgb_byte`, the exact U8 rounding.

#![warn(missing_docs)]

pub mod env;
pub mod error;
pub mod memory;
pub mod picture;
pub mod presets;
pub mod registry;
pub mod sensor_config;
pub mod sensors;
pub mod spec;

pub use env::{Env, EnvConfig, Observation, Transition};
pub use error::InvalidConfig;
pub use registry::{PluginInfo, PluginKind, plugins, plugins_of};
pub use spec::{ActionSpec, EncodedSpec, EnvSpec, FrameShape, FrameStorage, ModalitySpec, ValueSpec};

// `inventory::submit!` and `#[typetag::serde]` in a plugin crate expand to paths of these crates.
pub use inventory;
pub use typetag;
