//! # mmrl: multi-modal visual reinforcement learning
//!
//! A framework for HAVE (Hierarchical Adaptive Value Estimation, NeurIPS 2023) and the
//! baselines it is compared with, as plugins assembled from one TOML file.
//!
//! Module map:
//! - [`engine`]: burn glue — device choice, seeded init, layers, [`engine::Net`] (trainable
//!   modules behind `Box<dyn ...>`), checkpoints.
//! - [`plugin`]: the four core traits (Modality, Encoder, Fusion, ValueEstimator), Env, specs,
//!   the registry and the compliance suite.
//! - [`config`]: the study file: raw TOML -> variants merged -> validated, built-ready runs.
//! - [`cli`]: the `mmrl` command line as a library entry point ([`cli::main`]), for plugin
//!   crates' own binaries.
//! - [`stats`]: the report's statistics (bootstrap intervals, IQM, Welch, probability of
//!   improvement, seeds needed), pure functions.
//! - [`plugins`]: the built-in plugins (source in `plugins/`), registered through `inventory`.
//! - [`replay`]: the replay buffer: compact frame rings, stacks rebuilt by index, augmentation.
//! - [`sac`]: the shared Soft Actor-Critic agent and its update, in algorithm order.
//! - [`experiment`]: one run (the training loop), a study's matrix, reports, pictures.

#![warn(missing_docs)]

pub mod cli;
pub mod config;
pub mod engine;
pub mod experiment;
pub mod plugin;
#[path = "../plugins/mod.rs"]
pub mod plugins;
pub mod replay;
pub mod sac;
pub mod stats;
