//! Replay: each frame stored once, compactly; observation stacks rebuilt by index.
//!
//! - [`frames`]: per-modality frame rings in the modality's [`crate::plugin::FrameStorage`]
//!   (u8 RGB, u16 depth, sparse events, f32 vectors).
//! - [`buffer`]: the transition ring. A transition points at its observation's frame and its
//!   next observation's frame; a stack of k frames is the k frames ending there, with frames
//!   before the episode's first frame replaced by that first frame (never crossing an episode
//!   boundary, exactly what [`FrameStacker`] shows the agent while acting). `terminated` and
//!   `truncated` are stored apart.
//! - [`stacker`]: acting-time frame stacks ([`FrameStacker`]).
//! - [`augment`]: `[sac.augment]`'s random shift of update batches, in place.

pub mod augment;
pub mod buffer;
pub mod frames;
pub mod stacker;

pub use augment::{AugmentConfig, AugmentKind};
pub use buffer::{Batch, ReplayBuffer};
pub use frames::FrameRing;
pub use stacker::FrameStacker;
