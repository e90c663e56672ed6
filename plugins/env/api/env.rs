//! Env: reset(seed) -> observation; step(action) -> observation, reward, terminated, truncated, info.

use crate::{EnvSpec, InvalidConfig, ModalitySpec};
use std::collections::BTreeMap;
use std::fmt::Debug;

/// An environment's TOML table (`[env]` with `kind = "pendulum"`, ...).
#[typetag::serde(tag = "kind")]
pub trait EnvConfig: Debug + Send + Sync {
    /// Reject settings it cannot honour, including modalities it cannot render.
    fn validate(&self, modalities: &[ModalitySpec]) -> Result<(), InvalidConfig>;
    /// Every condition name it accepts (weathers, ...), in a stable order.
    fn conditions(&self) -> Vec<String>;
    /// The condition used when a study names none.
    fn default_condition(&self) -> String;
    /// The spec for these modalities.
    fn spec(&self, modalities: &[ModalitySpec]) -> EnvSpec;
    /// An env rendering `modalities` under `condition` (one of [`EnvConfig::conditions`]).
    fn build(&self, modalities: &[ModalitySpec], condition: &str) -> Result<Box<dyn Env>, InvalidConfig>;
    /// Write into `table` (this config as serialised: `[env]` of a run's `config.toml`) the values
    /// it leaves unset because their defaults depend on other fields (a preset's), so that
    /// `config.toml` names every value the run used and a run made under another default is
    /// recognised as another config. Default: nothing is left unset.
    fn fill_resolved(&self, _table: &mut toml::Table) {}
    /// Why this binary cannot build the env (a cargo feature it was compiled without), if so;
    /// `build` then fails with this message. `None` (the default): it can.
    fn unavailable(&self) -> Option<String> {
        None
    }
    /// The `[[modality]]` tables (TOML) `mmrl render --env` shows at `side` pixels: every camera
    /// the env has, with settings that read well as pictures. Default: rgb, events and depth.
    fn preview_cameras(&self, side: usize) -> String {
        format!(
            "[[modality]]\nkind = \"rgb\"\nheight = {side}\nwidth = {side}\n\
             [[modality]]\nkind = \"events\"\nheight = {side}\nwidth = {side}\n\
             [[modality]]\nkind = \"depth\"\nheight = {side}\nwidth = {side}\n"
        )
    }
}

/// One frame per modality, in spec order, each row-major with raw values.
#[derive(Clone, Debug, PartialEq)]
pub struct Observation {
    /// `frames[i]` has `spec.modalities[i].frame_len()` values.
    pub frames: Vec<Vec<f32>>,
}

/// What one step returns.
#[derive(Clone, Debug, PartialEq)]
pub struct Transition {
    /// The next observation.
    pub observation: Observation,
    /// The reward for the step.
    pub reward: f32,
    /// True termination: no bootstrap.
    pub terminated: bool,
    /// Time-limit end: bootstrap.
    pub truncated: bool,
    /// Named diagnostics (distance, collision impulse, ...).
    pub info: BTreeMap<String, f64>,
}

/// An environment at run time.
pub trait Env: Send {
    /// What it produces and accepts.
    fn spec(&self) -> &EnvSpec;
    /// Start an episode; the same seed gives the same episode.
    fn reset(&mut self, seed: u64) -> Observation;
    /// Apply `action` (length |A|, within the spec's bounds; clipped otherwise).
    fn step(&mut self, action: &[f32]) -> Transition;
}
