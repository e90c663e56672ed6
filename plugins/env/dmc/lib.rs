//! `dmc`: the DeepMind Control tasks of supplement A.4 (`cheetah-run`, `walker-walk`) on real
//! MuJoCo 3.17.0, with `rgb` and `depth` cameras from a software ray caster over the model's
//! geoms (and an optional `state` modality: dm_control's proprioceptive observation).
//!
//! The tasks are the env's conditions, so one study compares methods on both
//! (`conditions = ["cheetah-run", "walker-walk"]`); `task` is the condition used when a study
//! names none.
//!
//! The physics needs the cargo feature `mujoco` and the library from `scripts/setup-mujoco.sh`;
//! without the feature the config still parses and validates (so studies can be checked
//! anywhere) but building the env is an error that says how to enable it. The rewards, the
//! tolerance function and the ray caster are plain Rust and always built.
//!
//! Episode: 1000 control steps (cheetah 10 s at 0.01 s; walker 25 s at 0.025 s with 10 physics
//! steps of 0.0025 s); one env step repeats the action `action_repeat` times and sums the rewards,
//! so an episode is `ceil(1000 / action_repeat)` env steps, ended by truncation only.
//!
//! Files: [`task`] (cheetah-run / walker-walk: timesteps, episode, reward formulas),
//! [`tolerance`] (dm_control's tolerance), [`geometry`] (geoms at their poses; exact ray-plane /
//! sphere / capsule / box hits), [`raycast`] (dm_control's look: skybox, checker floor,
//! headlight, spot shadows; depth), and with `mujoco`: `physics` (model loading, suite resets,
//! legacy stepping, scene and state read-out) and `env` (the [`Env`]: action repeat, rendering,
//! observations). This file: [`DmcConfig`] (tasks are the conditions), validation, model lookup.

#![warn(missing_docs)]

pub mod geometry;
pub mod raycast;
pub mod task;
pub mod tolerance;

#[cfg(feature = "mujoco")]
pub mod env;
#[cfg(feature = "mujoco")]
pub mod physics;

use mmrl_env::error::positive;
use mmrl_env::sensor_config::SensorKind;
use mmrl_env::{ActionSpec, Env, EnvConfig, EnvSpec, FrameShape, InvalidConfig, ModalitySpec, PluginInfo, PluginKind};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
pub use task::Task;

/// The linear depth range (m) the examples and `mmrl render --env dmc` use: the bodies are about
/// 3 m from the camera, and the floor strip runs out to the far plane (100 m).
pub const DEPTH_PREVIEW_RANGE: f32 = 10.0;

/// Why a build without the `mujoco` feature cannot build the env.
pub const NOT_BUILT: &str = "the `dmc` env needs mmrl built with `--features mujoco` after \
     scripts/setup-mujoco.sh (see docs/guides/dmc.md)";

/// Smallest camera side the ray caster renders.
pub const MIN_CAMERA_SIDE: usize = 8;

/// Config of the `dmc` env.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DmcConfig {
    /// The task when a study names no condition (`cheetah-run` by default; the conditions are
    /// the tasks).
    #[serde(default = "default_task")]
    pub task: Task,
    /// Control steps per env step (rewards summed); default 4 for cheetah, 2 for walker.
    #[serde(default)]
    pub action_repeat: Option<usize>,
    /// The directory holding dm_control's `cheetah.xml`, `walker.xml` and `common/`; default
    /// `$MMRL_MUJOCO_DIR/models/suite`, then the setup script's cache next to the library the
    /// build linked, then `~/.cache/mmrl/mujoco-3.17.0/models/suite`.
    #[serde(default)]
    pub model_dir: Option<PathBuf>,
    /// The model camera the image modalities see through (0: dm_control's tracking `side` camera).
    #[serde(default)]
    pub camera: usize,
}

fn default_task() -> Task {
    Task::CheetahRun
}

impl DmcConfig {
    /// A config for `task` with the default action repeat and model lookup.
    pub fn new(task: Task) -> Self {
        Self { task, action_repeat: None, model_dir: None, camera: 0 }
    }

    /// This config with `task` in place of its own (a condition of a study).
    pub fn for_task(&self, task: Task) -> Self {
        Self { task, ..self.clone() }
    }

    /// The action repeat in effect.
    pub fn action_repeat(&self) -> usize {
        self.action_repeat.unwrap_or_else(|| self.task.default_action_repeat())
    }

    /// Env steps per episode.
    pub fn episode_length(&self) -> usize {
        self.task.control_steps_per_episode().div_ceil(self.action_repeat().max(1))
    }

    /// Length of the `state` vector (cheetah 17, walker 24).
    pub fn state_dim(&self) -> usize {
        self.task.state_dim()
    }

    /// Directories searched for the model files, in order.
    pub fn model_dir_candidates(&self) -> Vec<PathBuf> {
        if let Some(dir) = &self.model_dir {
            return vec![dir.clone()];
        }
        let mut out = Vec::new();
        if let Some(dir) = std::env::var_os("MMRL_MUJOCO_DIR") {
            out.push(PathBuf::from(dir).join("models/suite"));
        }
        if let Some(lib) = option_env!("MMRL_MUJOCO_LIB_DIR") {
            out.push(PathBuf::from(lib).join("../models/suite"));
        }
        if let Some(home) = std::env::var_os("HOME") {
            out.push(PathBuf::from(home).join(".cache/mmrl/mujoco-3.17.0/models/suite"));
        }
        out
    }

    /// The first candidate directory that holds the task's model file.
    pub fn suite_dir(&self) -> Result<PathBuf, InvalidConfig> {
        let candidates = self.model_dir_candidates();
        candidates.iter().find(|d| d.join(self.task.model_file()).is_file()).cloned().ok_or_else(|| {
            let tried: Vec<String> = candidates.iter().map(|d| d.display().to_string()).collect();
            InvalidConfig::new(
                "model_dir",
                format!(
                    "no {} in [{}]; run scripts/setup-mujoco.sh (or set model_dir / MMRL_MUJOCO_DIR)",
                    self.task.model_file(),
                    tried.join(", ")
                ),
            )
        })
    }
}

#[typetag::serde(name = "dmc")]
impl EnvConfig for DmcConfig {
    fn validate(&self, modalities: &[ModalitySpec]) -> Result<(), InvalidConfig> {
        if let Some(r) = self.action_repeat {
            positive("action_repeat", r)?;
            if r > self.task.control_steps_per_episode() {
                return Err(InvalidConfig::new(
                    "action_repeat",
                    format!(
                        "must be at most the episode's {} control steps, got {r}",
                        self.task.control_steps_per_episode()
                    ),
                ));
            }
        }
        if modalities.is_empty() {
            return Err(InvalidConfig::new("", "needs at least one modality (rgb, depth or state)"));
        }
        let mut size: Option<(String, usize, usize)> = None;
        for m in modalities {
            let at = format!("modality `{}`", m.name);
            let kind = SensorKind::of(m);
            match (kind, &m.frame) {
                (Some(SensorKind::Rgb | SensorKind::Depth), FrameShape::Image { height, width, channels }) => {
                    if *height < MIN_CAMERA_SIDE || *width < MIN_CAMERA_SIDE {
                        return Err(InvalidConfig::new(
                            at,
                            format!(
                                "the dmc cameras render at least {MIN_CAMERA_SIDE}x{MIN_CAMERA_SIDE}, got {width}x{height}"
                            ),
                        ));
                    }
                    if let Some((other, h, w)) = &size {
                        if (h, w) != (height, width) {
                            return Err(InvalidConfig::new(
                                at,
                                format!(
                                    "all cameras share one render: `{other}` is {w}x{h} but `{}` is {width}x{height}",
                                    m.name
                                ),
                            ));
                        }
                    } else {
                        size = Some((m.name.clone(), *height, *width));
                    }
                    let expected = if kind == Some(SensorKind::Rgb) { 3 } else { 1 };
                    if *channels != expected {
                        return Err(InvalidConfig::new(at, format!("{} frames have {expected} channel(s)", m.kind)));
                    }
                }
                (Some(SensorKind::State), FrameShape::Vector { dim }) => {
                    mmrl_env::sensors::refuse_vehicles(m, "dmc")?;
                    if *dim != 0 && *dim != self.state_dim() {
                        return Err(InvalidConfig::new(
                            at,
                            format!(
                                "{}'s state vector has {} values, the config says {dim}",
                                self.task.name(),
                                self.state_dim()
                            ),
                        ));
                    }
                }
                _ => {
                    return Err(InvalidConfig::new(
                        at,
                        format!("dmc renders rgb, depth and state modalities, not `{}`", m.kind),
                    ));
                }
            }
        }
        Ok(())
    }

    fn conditions(&self) -> Vec<String> {
        task::TASK_NAMES.iter().map(|t| t.to_string()).collect()
    }

    fn default_condition(&self) -> String {
        self.task.name().into()
    }

    fn spec(&self, modalities: &[ModalitySpec]) -> EnvSpec {
        EnvSpec {
            name: format!("dmc/{}", self.task.name()),
            modalities: mmrl_env::spec::fill_open_vector_dims(modalities, self.state_dim()),
            action: ActionSpec::symmetric(6, 1.0),
            conditions: self.conditions(),
            episode_length: self.episode_length(),
        }
    }

    fn preview_cameras(&self, side: usize) -> String {
        format!(
            "[[modality]]\nkind = \"rgb\"\nheight = {side}\nwidth = {side}\n\
             [[modality]]\nkind = \"depth\"\nheight = {side}\nwidth = {side}\nencoding = \"linear\"\nmax_range = {DEPTH_PREVIEW_RANGE}\n"
        )
    }

    fn build(&self, modalities: &[ModalitySpec], condition: &str) -> Result<Box<dyn Env>, InvalidConfig> {
        self.validate(modalities)?;
        let task = Task::from_name(condition).ok_or_else(|| {
            InvalidConfig::new(
                "conditions",
                format!("dmc has no task `{condition}`; expected one of {}", task::TASK_NAMES.join(", ")),
            )
        })?;
        // A state vector sized for this task (already resolved) must match it too.
        self.for_task(task).validate(modalities)?;
        let open_state = modalities.iter().any(|m| m.frame == FrameShape::Vector { dim: 0 });
        if open_state && task.state_dim() != self.state_dim() {
            return Err(InvalidConfig::new(
                "task",
                format!(
                    "the state vector of {} has {} values but the study's networks are sized for {} ({}); \
                     set `task = \"{}\"` in [env] or run the tasks as separate studies",
                    task.name(),
                    task.state_dim(),
                    self.task.name(),
                    self.state_dim(),
                    task.name()
                ),
            ));
        }
        #[cfg(feature = "mujoco")]
        {
            Ok(Box::new(env::Dmc::new(&self.for_task(task), modalities)?))
        }
        #[cfg(not(feature = "mujoco"))]
        {
            let _ = task;
            Err(InvalidConfig::new("kind", NOT_BUILT))
        }
    }

    fn unavailable(&self) -> Option<String> {
        if cfg!(feature = "mujoco") { None } else { Some(NOT_BUILT.into()) }
    }
}

inventory::submit! {
    PluginInfo {
        kind: PluginKind::Env,
        name: "dmc",
        summary: "DeepMind Control cheetah-run / walker-walk on MuJoCo 3.17 (feature `mujoco`), ray-cast rgb / depth cameras",
        example: "kind = \"dmc\"\ntask = \"cheetah-run\"\naction_repeat = 4\n",
    }
}
