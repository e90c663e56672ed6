//! Value-level plugins: `gve`, `lve`, `have`, `direct-mean`, `uni-level`, and the parts they
//! share (twin Q heads, the LVE attention mixer, the re-fusion hypernetwork).
//!
//! - [`gve`]: `gve`, one global critic on the fused features.
//! - [`lve`]: `lve`, local critics mixed by attention.
//! - [`have`]: `have`, local and global critics re-fused by a hypernetwork (the paper's method).
//! - [`direct_mean`]: `direct-mean`, HAVE's ablation with the mean in place of H.
//! - [`uni_level`]: `uni-level`, one modality's critic alone.
//! - Helpers: [`twin_q`] (twin critics and their sizes), [`local_estimator`] (the local half of
//!   lve / have / direct-mean), [`lve_mixer`] (Qatten-style weights), [`hyper_mixer`] (the
//!   re-fusion hypernetwork H), [`mixer_config`] (the mixers' config pieces).

pub mod direct_mean;
pub mod gve;
pub mod have;
pub mod hyper_mixer;
pub mod local_estimator;
pub mod lve;
pub mod lve_mixer;
pub mod mixer_config;
pub mod twin_q;
pub mod uni_level;
