//! The raw shape of a study file, as serde reads it.

use super::sac::SacConfig;
use crate::plugin::{EncoderConfig, EnvConfig, FusionConfig, ModalityConfig, ValueConfig};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The sections a study file may have, in order (for error messages).
pub const SECTIONS: [&str; 11] =
    ["study", "env", "modality", "encoder", "encoders", "fusion", "value", "sac", "variant", "grid", "report"];

/// The sections a `[[variant]]` may override.
pub const OVERRIDABLE: [&str; 7] = ["env", "modality", "encoder", "encoders", "fusion", "value", "sac"];

/// `[study]`: what to run and where results go.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudySettings {
    /// The study's name (its directory under `output`).
    pub name: String,
    /// How many seeds per (variant, condition); seeds are `first_seed ..`.
    #[serde(default = "default_seeds")]
    pub seeds: usize,
    /// The first seed.
    #[serde(default)]
    pub first_seed: u64,
    /// Environment steps per run (120,000 in the paper).
    #[serde(default = "default_steps")]
    pub steps: usize,
    /// Conditions to run (weathers, ...); empty: the env's default condition.
    #[serde(default)]
    pub conditions: Vec<String>,
    /// Evaluate every this many env steps (and at the end).
    #[serde(default = "default_eval_every")]
    pub eval_every: usize,
    /// Episodes per periodic evaluation (10).
    #[serde(default = "default_eval_episodes")]
    pub eval_episodes: usize,
    /// Episodes of the final evaluation (20).
    #[serde(default = "default_final_episodes")]
    pub final_eval_episodes: usize,
    /// Root directory of run outputs.
    #[serde(default = "default_output")]
    pub output: String,
    /// Checkpoint at the first episode end after every this many env steps (and at the end).
    #[serde(default = "default_checkpoint_every")]
    pub checkpoint_every: usize,
    /// Include the replay buffer in checkpoints (needed for a resumed run to match an
    /// uninterrupted one exactly).
    #[serde(default = "default_true")]
    pub checkpoint_replay: bool,
    /// Episodes an evaluation runs at once, as envs side by side with one batched forward of the
    /// conv trunks per tick (`experiment::evaluate::evaluate_batched`). 1 (the default): one
    /// episode after another. Its episodes are those of 1 bit for bit (`tests/batched_actions.rs`),
    /// so it changes the cost, not the numbers (measured on the perception task it costs more
    /// than 1: docs/guides/statistics.md).
    #[serde(default = "default_eval_batch", skip_serializing_if = "is_default_eval_batch")]
    pub eval_batch: usize,
}

/// The most episodes one evaluation batch may hold.
pub const MAX_EVAL_BATCH: usize = 256;

fn default_eval_batch() -> usize {
    1
}
fn is_default_eval_batch(n: &usize) -> bool {
    *n == default_eval_batch()
}

fn default_checkpoint_every() -> usize {
    10_000
}
fn default_true() -> bool {
    true
}

fn default_seeds() -> usize {
    5
}
fn default_steps() -> usize {
    120_000
}
fn default_eval_every() -> usize {
    50_000
}
fn default_eval_episodes() -> usize {
    10
}
fn default_final_episodes() -> usize {
    20
}
fn default_output() -> String {
    "runs".into()
}

/// A whole study file. The sections after `study` describe one run; each `[[variant]]` table
/// has a `name` and overrides some of them.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudyFile {
    /// `[study]`.
    pub study: StudySettings,
    /// `[env]`.
    pub env: Box<dyn EnvConfig>,
    /// `[[modality]]`, in order.
    pub modality: Vec<Box<dyn ModalityConfig>>,
    /// `[encoder]`: the encoder of every modality (default: `conv4` for images, `mlp` for vectors).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub encoder: Option<Box<dyn EncoderConfig>>,
    /// `[encoders.NAME]`: per-modality encoder overrides.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub encoders: BTreeMap<String, Box<dyn EncoderConfig>>,
    /// `[fusion]` (default `concat`).
    #[serde(default = "default_fusion")]
    pub fusion: Box<dyn FusionConfig>,
    /// `[value]` (default `gve`).
    #[serde(default = "default_value")]
    pub value: Box<dyn ValueConfig>,
    /// `[sac]`.
    #[serde(default)]
    pub sac: SacConfig,
    /// `[[variant]]`: raw override tables, merged in [`super::variant`].
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub variant: Vec<toml::Table>,
    /// `[grid]`: axes of partial overrides, expanded in [`super::grid`] into more variants.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grid: Option<toml::Table>,
    /// `[report]`: what the study's claims are judged on. Never written into a run's resolved
    /// config (it reaches no training).
    #[serde(default, skip_serializing)]
    pub report: super::report::ReportSettings,
}

fn default_fusion() -> Box<dyn FusionConfig> {
    super::defaults::plugin(super::defaults::FUSION)
}

fn default_value() -> Box<dyn ValueConfig> {
    super::defaults::plugin(super::defaults::VALUE)
}
