//! `[env]` of kind `highway`: the config (reward weights, traffic, cameras, weather, episode),
//! its validation against the modalities and the spec it gives them.

use crate::camera::CameraConfig;
use crate::dvs::DvsConfig;
use crate::preset::TaskPreset;
use crate::road::RoadConfig;
use crate::state::{EGO_LANE_FEATURES, LANE_FEATURES, STATE_DIM, VEHICLE_FEATURES, state_dim, state_views};
use crate::traffic_config::TrafficConfig;
use crate::weather::{DynamicConfig, WeatherParams};
use crate::{MIN_CAMERA_SIDE, weather};
use mmrl_env::error::positive;
use mmrl_env::sensor_config::SensorKind;
use mmrl_env::sensors::MIN_SIDE;
use mmrl_env::{ActionSpec, Env, EnvConfig, EnvSpec, FrameShape, InvalidConfig, ModalitySpec};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Reward weights of supplement eq. (1).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardConfig {
    /// lambda_c, per N s of collision impulse.
    pub collision: f32,
    /// lambda_s, per unit |steer|.
    pub steer: f32,
    /// lambda_b, per unit brake.
    pub brake: f32,
    /// dt of the progress term (0.1 in the supplement).
    pub dt: f32,
}

impl Default for RewardConfig {
    fn default() -> Self {
        Self { collision: 0.001, steer: 0.1, brake: 0.1, dt: 0.1 }
    }
}

/// Config of the `highway` env.
///
/// Read through [`crate::preset::expand`]: a `preset` names a task whose values lie under the
/// table's own (the field-wise derive below is serde's `remote = "Self"` form, wrapped by the
/// `Deserialize` impl after the struct).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(remote = "Self", deny_unknown_fields)]
pub struct HighwayConfig {
    /// The named task these values start from (`perception`; unset: the default highway). Keys
    /// set beside it win over the preset's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub preset: Option<TaskPreset>,
    /// Traffic cars: the `released` preset spawns this many (20; the supplement's "increased
    /// vehicles" case uses 30); `persistent` keeps this many in its window (unset: from
    /// `traffic.density`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cars: Option<usize>,
    /// How traffic is placed and kept (`[env.traffic]`).
    #[serde(default)]
    pub traffic: TrafficConfig,
    /// Simulator ticks (0.05 s each) before truncation.
    #[serde(default = "default_episode")]
    pub episode_length: usize,
    /// Simulator ticks per agent step, the action held throughout (1, the supplement's Table
    /// A2). With more, rewards and distance are summed over the ticks, the episode still ends
    /// after `episode_length` ticks (so D stays comparable), the cameras still render every
    /// tick (exposure adapts and the event camera fires as without repeat), and an observation
    /// is the last tick's frames with the events of all the step's ticks.
    #[serde(default = "default_action_repeat")]
    pub action_repeat: usize,
    /// Speed limit (m/s); traffic wants 30-60 % more.
    #[serde(default = "default_speed_limit")]
    pub speed_limit: f32,
    /// Zero-control ticks after reset.
    #[serde(default = "default_warmup")]
    pub warmup_ticks: usize,
    /// Consecutive colliding steps that end an episode.
    #[serde(default = "default_collision_steps")]
    pub collision_steps_to_end: usize,
    /// A crash ends the episode: a step whose collision impulse reaches this many N s (500, about
    /// a 0.6 m/s closing speed on a mid-size car, so a lane change into a car's side ends it as a
    /// rear-end does; 0 turns the rule off, leaving the released code's `collision_steps_to_end`
    /// alone). mmrl's contact model pushes cars apart instead of pinning them as CARLA's does, so
    /// without it a collision would not end anything, and a blind agent could sweep across lanes
    /// and shrug off the side swipes.
    #[serde(default = "default_crash_impulse")]
    pub crash_impulse: f32,
    /// How far (m) the ego's centre may stray beyond the outer lane lines before it has left the
    /// road (0: the episode ends when the centre leaves the driving lanes, as in the DBC-lineage
    /// CARLA env).
    #[serde(default = "default_off_road")]
    pub off_road_margin: f32,
    /// The ego's headlamps are on.
    #[serde(default = "default_true")]
    pub ego_lights: bool,
    /// Reward weights.
    #[serde(default)]
    pub reward: RewardConfig,
    /// Road layout.
    #[serde(default)]
    pub road: RoadConfig,
    /// The camera all image modalities share.
    #[serde(default)]
    pub camera: CameraConfig,
    /// The event camera.
    #[serde(default)]
    pub dvs: DvsConfig,
    /// Custom weather conditions by name (unset parameters take ClearNoon's values).
    #[serde(default)]
    pub weather: BTreeMap<String, WeatherParams>,
    /// Conditions that draw one fixed weather per episode, uniformly from the episode's seed
    /// (`[env.mixed] DayNight = ["ClearNoon", "ClearNight"]`; built-in presets other than
    /// `Dynamic`, or custom weathers), for training across conditions.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub mixed: BTreeMap<String, Vec<String>>,
    /// How the `Dynamic` condition runs (speed factor, start phase).
    #[serde(default)]
    pub dynamic: DynamicConfig,
}

fn default_episode() -> usize {
    1000
}
fn default_action_repeat() -> usize {
    1
}
fn default_speed_limit() -> f32 {
    25.0
}
fn default_warmup() -> usize {
    5
}
fn default_collision_steps() -> usize {
    20
}
fn default_crash_impulse() -> f32 {
    500.0
}
fn default_off_road() -> f32 {
    0.0
}
fn default_true() -> bool {
    true
}

impl<'de> Deserialize<'de> for HighwayConfig {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        let table = toml::Table::deserialize(deserializer)?;
        HighwayConfig::from_table(table).map_err(|(path, message)| {
            D::Error::custom(if path == "." { message } else { format!("{path}: {message}") })
        })
    }
}

impl HighwayConfig {
    /// Read an `[env]` table of kind `highway` (without its `kind`), its `preset` laid under
    /// it. An error is `(path, message)`: the failing key's path inside the table
    /// (`traffic.preset`; `.` for the table itself) and the parser's message, which lists the
    /// allowed names of an unknown field or variant.
    pub fn from_table(table: toml::Table) -> Result<Self, (String, String)> {
        let table = crate::preset::expand(table).map_err(|message| ("preset".to_string(), message))?;
        let mut track = serde_path_to_error::Track::new();
        // The field-wise derive (`remote = "Self"`), through a path tracker.
        let read =
            HighwayConfig::deserialize(serde_path_to_error::Deserializer::new(toml::Value::Table(table), &mut track));
        read.map_err(|e| {
            // toml appends "in `path`", which the path already says.
            let message = e.to_string();
            let message = message.lines().filter(|l| !l.starts_with("in `")).collect::<Vec<_>>().join(" ");
            (track.path().to_string(), message.trim_end().to_string())
        })
    }
}

impl Serialize for HighwayConfig {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        HighwayConfig::serialize(self, serializer)
    }
}

impl Default for HighwayConfig {
    fn default() -> Self {
        toml::from_str("").expect("every field has a default")
    }
}

#[typetag::serde(name = "highway")]
impl EnvConfig for HighwayConfig {
    fn fill_resolved(&self, table: &mut toml::Table) {
        self.traffic.fill_resolved(self.cars, self.road.lanes, table);
    }

    fn validate(&self, modalities: &[ModalitySpec]) -> Result<(), InvalidConfig> {
        positive("episode_length", self.episode_length)?;
        if !(1..=100).contains(&self.action_repeat) {
            return Err(InvalidConfig::new(
                "action_repeat",
                format!("must be a whole number of ticks in 1..=100, got {}", self.action_repeat),
            ));
        }
        positive("collision_steps_to_end", self.collision_steps_to_end)?;
        if let Some(cars) = self.cars
            && cars > 200
        {
            return Err(InvalidConfig::new("cars", format!("must be at most 200, got {cars}")));
        }
        self.traffic.plan(self.cars, self.road.lanes)?;
        if !(self.speed_limit.is_finite() && self.speed_limit > 0.0 && self.speed_limit <= 100.0) {
            return Err(InvalidConfig::new(
                "speed_limit",
                format!("must be a speed in (0, 100] m/s, got {}", self.speed_limit),
            ));
        }
        if !(self.crash_impulse.is_finite() && self.crash_impulse >= 0.0) {
            return Err(InvalidConfig::new(
                "crash_impulse",
                format!("must be a number of N s >= 0 (0: off), got {}", self.crash_impulse),
            ));
        }
        if !(self.off_road_margin.is_finite() && (0.0..=10.0).contains(&self.off_road_margin)) {
            return Err(InvalidConfig::new(
                "off_road_margin",
                format!("must be in 0..=10 m, got {}", self.off_road_margin),
            ));
        }
        for (field, v) in [
            ("collision", self.reward.collision),
            ("steer", self.reward.steer),
            ("brake", self.reward.brake),
            ("dt", self.reward.dt),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(InvalidConfig::new(format!("reward.{field}"), format!("must be a number >= 0, got {v}")));
            }
        }
        self.road.validate()?;
        self.camera.validate()?;
        self.dvs.validate()?;
        self.dynamic.validate()?;
        for (name, w) in &self.weather {
            if weather::BUILT_IN.contains(&name.as_str()) {
                return Err(InvalidConfig::new(
                    format!("weather.{name}"),
                    "is a built-in condition; pick another name",
                ));
            }
            w.validate(&format!("weather.{name}"))?;
        }
        for (name, list) in &self.mixed {
            weather::mixed_members(name, list, &self.weather)?;
        }
        if modalities.is_empty() {
            return Err(InvalidConfig::new("", "needs at least one modality (rgb, events, depth or state)"));
        }
        let mut size: Option<(String, usize, usize)> = None;
        for m in modalities {
            match (SensorKind::of(m), &m.frame) {
                (
                    Some(SensorKind::Rgb | SensorKind::Events | SensorKind::Depth),
                    FrameShape::Image { height, width, channels },
                ) => {
                    if *height < MIN_CAMERA_SIDE.max(MIN_SIDE) || *width < MIN_CAMERA_SIDE {
                        return Err(InvalidConfig::new(
                            format!("modality `{}`", m.name),
                            format!(
                                "the driving cameras render at least {MIN_CAMERA_SIDE}x{MIN_CAMERA_SIDE}, got {width}x{height}"
                            ),
                        ));
                    }
                    if let Some((other, h, w)) = &size {
                        if (h, w) != (height, width) {
                            return Err(InvalidConfig::new(
                                format!("modality `{}`", m.name),
                                format!(
                                    "all cameras share one render: `{other}` is {w}x{h} but `{}` is {width}x{height}",
                                    m.name
                                ),
                            ));
                        }
                    } else {
                        size = Some((m.name.clone(), *height, *width));
                    }
                    if SensorKind::of(m) == Some(SensorKind::Rgb) && *channels != 3 {
                        return Err(InvalidConfig::new(format!("modality `{}`", m.name), "rgb frames have 3 channels"));
                    }
                }
                (Some(SensorKind::State), FrameShape::Vector { dim }) => {
                    let views = state_views(m)?;
                    let vehicles = views.vehicles;
                    let want = state_dim(views, self.road.lanes);
                    if *dim != 0 && *dim != want {
                        return Err(InvalidConfig::new(
                            format!("modality `{}`", m.name),
                            format!(
                                "highway's state vector with {vehicles} vehicles has {want} values \
                                 ({STATE_DIM} + {VEHICLE_FEATURES} per vehicle, + {LANE_FEATURES} per lane \
                                 with `lanes`, + {EGO_LANE_FEATURES} with `ego_lanes`), the config says {dim}"
                            ),
                        ));
                    }
                }
                _ => {
                    return Err(InvalidConfig::new(
                        format!("modality `{}`", m.name),
                        format!("highway renders rgb, events, depth and state modalities, not `{}`", m.kind),
                    ));
                }
            }
        }
        if let Some((name, height, width)) = size {
            self.camera
                .check_pitch(height, width)
                .map_err(|msg| InvalidConfig::new("camera.pitch", format!("{msg} (modality `{name}`)")))?;
        }
        Ok(())
    }

    fn conditions(&self) -> Vec<String> {
        weather::condition_names(&self.weather, &self.mixed)
    }

    fn default_condition(&self) -> String {
        "ClearNoon".into()
    }

    fn spec(&self, modalities: &[ModalitySpec]) -> EnvSpec {
        let modalities = modalities
            .iter()
            .map(|m| match m.frame {
                FrameShape::Vector { dim: 0 } => ModalitySpec {
                    frame: FrameShape::Vector { dim: state_dim(state_views(m).unwrap_or_default(), self.road.lanes) },
                    ..m.clone()
                },
                _ => m.clone(),
            })
            .collect();
        EnvSpec {
            name: "highway".into(),
            modalities,
            action: ActionSpec::symmetric(2, 1.0),
            conditions: self.conditions(),
            episode_length: self.episode_length.div_ceil(self.action_repeat.max(1)),
        }
    }

    fn build(&self, modalities: &[ModalitySpec], condition: &str) -> Result<Box<dyn Env>, InvalidConfig> {
        Ok(Box::new(self.build_highway(modalities, condition)?))
    }
}
