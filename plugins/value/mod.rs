//! Value-level plugins: `gve`, `lve`, `have`, `direct-mean`, `uni-level`, and the parts they
//! share (twin Q heads, the LVE attention mixer, the re-fusion hypernetwork).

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
