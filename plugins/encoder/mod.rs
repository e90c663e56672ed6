//! Encoder plugins: `conv4` (the paper's), `sac-ae` (DBC / SAC-AE's), `mlp` (vectors).

pub mod conv4;
pub mod conv_stack;
pub mod mlp;
pub mod sac_ae;
