//! Modality plugins: `rgb`, `events`, `depth`, `state`.

pub mod depth;
pub mod events;
pub mod image;
pub mod rgb;
pub mod state;
