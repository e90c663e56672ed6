//! Value-level plugins.

pub mod gve;
pub mod twin_q;
