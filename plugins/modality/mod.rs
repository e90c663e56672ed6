//! Modality plugins: `rgb`, `events`, `depth`, `state`.
//!
//! - [`rgb`], [`events`], [`depth`], [`state`]: one plugin each (the settings live in the env
//!   API's `sensor_config`; these files add the preprocessing and storage).
//! - [`image`]: what the image modalities share (a helper).

pub mod depth;
pub mod events;
pub mod image;
pub mod rgb;
pub mod state;
