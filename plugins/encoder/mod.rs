//! Encoder plugins: `conv4` (the paper's), `sac-ae` (DBC / SAC-AE's), `mlp` (vectors).
//!
//! - [`conv4`]: `conv4`, the paper's four-layer conv encoder.
//! - [`sac_ae`]: `sac-ae`, DBC / SAC-AE's encoder (the mini studies' default at 32 px).
//! - [`mlp`]: `mlp`, for vector modalities.
//! - [`conv_stack`]: the conv trunk the two conv encoders share (a helper, not a plugin).

pub mod conv4;
pub mod conv_stack;
pub mod mlp;
pub mod sac_ae;
