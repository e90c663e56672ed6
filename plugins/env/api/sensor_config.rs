//! The settings of the four built-in sensors (`rgb`, `events`, `depth`, `state`): the
//! `[[modality]]` tables of a study file, their checks and the [`ModalitySpec`] each gives.
//!
//! They live in the env API so that anything that drives a simulator without the learning stack
//! (the Python package, a tool) reads a `[[modality]]` table exactly as a study file does; mmrl's
//! modality plugins register these same types and add the network-side preprocessing.

use crate::error::{MAX_STACK, at_most, positive};
use crate::sensors::{MIN_SIDE, TimeNormalisation};
use crate::{FrameShape, FrameStorage, InvalidConfig, ModalitySpec};
use serde::{Deserialize, Serialize};

/// Check an image modality's sizes.
pub fn validate_image(height: usize, width: usize, stack: usize) -> Result<(), InvalidConfig> {
    for (field, v) in [("height", height), ("width", width)] {
        if v < MIN_SIDE {
            return Err(InvalidConfig::new(field, format!("must be at least {MIN_SIDE} pixels, got {v}")));
        }
    }
    at_most("stack", stack, MAX_STACK)
}

/// The spec of an image modality.
pub fn image_spec(
    name: &str,
    kind: &str,
    channels: usize,
    (height, width, stack): (usize, usize, usize),
    storage: FrameStorage,
) -> ModalitySpec {
    ModalitySpec {
        name: name.to_string(),
        kind: kind.to_string(),
        frame: FrameShape::Image { channels, height, width },
        stack,
        storage,
        options: Default::default(),
    }
}

/// Serde default: 128 pixels (the paper's resolution).
pub fn default_side() -> usize {
    128
}

/// Serde default: 3 stacked frames (the paper's stack).
pub fn default_stack() -> usize {
    3
}

/// Config of the `rgb` modality: 3-channel 8-bit camera frames.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RgbConfig {
    /// Name in configs and metrics (default `rgb`).
    #[serde(default = "default_rgb_name")]
    pub name: String,
    /// Image rows.
    #[serde(default = "default_side")]
    pub height: usize,
    /// Image columns.
    #[serde(default = "default_side")]
    pub width: usize,
    /// Frames stacked per observation.
    #[serde(default = "default_stack")]
    pub stack: usize,
}

fn default_rgb_name() -> String {
    "rgb".into()
}

impl RgbConfig {
    /// Reject impossible sizes.
    pub fn validate(&self) -> Result<(), InvalidConfig> {
        validate_image(self.height, self.width, self.stack)
    }

    /// `[3, H, W]` frames stored as bytes.
    pub fn spec(&self) -> ModalitySpec {
        image_spec(&self.name, "rgb", 3, (self.height, self.width, self.stack), FrameStorage::U8)
    }
}

/// Config of the `events` modality: an event camera (DVS). `representation = "voxel"`
/// (default): a voxel grid of `bins` temporal bins per frame; `"polarity"`: a 2-channel frame
/// counting positive (channel 0) and negative (channel 1) events. The env does the binning.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EventsConfig {
    /// Name in configs and metrics (default `events`).
    #[serde(default = "default_events_name")]
    pub name: String,
    /// Image rows.
    #[serde(default = "default_side")]
    pub height: usize,
    /// Image columns.
    #[serde(default = "default_side")]
    pub width: usize,
    /// Frames stacked per observation.
    #[serde(default = "default_stack")]
    pub stack: usize,
    /// Temporal bins of the voxel grid per frame.
    #[serde(default = "default_bins")]
    pub bins: usize,
    /// `voxel` (E2VID-style grid of `bins` channels, default) or `polarity` (2 channels).
    #[serde(default = "default_representation")]
    pub representation: EventRepresentation,
    /// How the voxel grid spreads a step's events over its bins: `span` (default: over the
    /// events' own first..last timestamps, E2VID's `events_to_voxel_grid`, which the released
    /// code builds) or `window` (over the whole step, t0..t1, so an event's bin says when in the
    /// step it fired).
    #[serde(default)]
    pub time_normalisation: TimeNormalisation,
}

/// How one step's events become a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EventRepresentation {
    /// `bins` temporal bins with bilinear splatting of each event's polarity.
    Voxel,
    /// Per-pixel counts of positive and of negative events.
    Polarity,
}

impl EventRepresentation {
    /// The option value carried in the spec.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Voxel => "voxel",
            Self::Polarity => "polarity",
        }
    }
}

fn default_representation() -> EventRepresentation {
    EventRepresentation::Voxel
}
fn default_events_name() -> String {
    "events".into()
}
fn default_bins() -> usize {
    5
}

impl EventsConfig {
    /// Reject impossible sizes and bin counts, and voxel-grid options set beside
    /// `representation = "polarity"`, where they have no effect (the option at its default is
    /// accepted: resolved configs write every field).
    pub fn validate(&self) -> Result<(), InvalidConfig> {
        at_most("bins", self.bins, 64)?;
        if self.representation == EventRepresentation::Polarity {
            if self.bins != default_bins() {
                return Err(InvalidConfig::new(
                    "bins",
                    format!(
                        "has no effect with representation = \"polarity\" (2 channels: positive and negative counts), \
                         got {}; remove it, or use representation = \"voxel\"",
                        self.bins
                    ),
                ));
            }
            if self.time_normalisation != TimeNormalisation::default() {
                return Err(InvalidConfig::new(
                    "time_normalisation",
                    format!(
                        "has no effect with representation = \"polarity\" (counts have no time bins), got \"{}\"; \
                         remove it, or use representation = \"voxel\"",
                        self.time_normalisation.as_str()
                    ),
                ));
            }
        }
        validate_image(self.height, self.width, self.stack)
    }

    /// `[bins or 2, H, W]` frames stored sparsely, the representation in the spec's options.
    pub fn spec(&self) -> ModalitySpec {
        let channels = match self.representation {
            EventRepresentation::Voxel => self.bins,
            EventRepresentation::Polarity => 2,
        };
        let mut spec =
            image_spec(&self.name, "events", channels, (self.height, self.width, self.stack), FrameStorage::Sparse);
        spec.options.insert("representation".into(), self.representation.as_str().into());
        spec.options.insert("time_normalisation".into(), self.time_normalisation.as_str().into());
        spec
    }
}

/// How depth in metres becomes network input (the env always renders metres).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DepthEncoding {
    /// CARLA's logarithmic grey in [0, 1].
    Log,
    /// Metres / `max_range`, clipped to [0, 1].
    Linear,
}

/// Config of the `depth` modality: metric depth maps (1 channel per frame, metres).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DepthConfig {
    /// Name in configs and metrics (default `depth`).
    #[serde(default = "default_depth_name")]
    pub name: String,
    /// Image rows.
    #[serde(default = "default_side")]
    pub height: usize,
    /// Image columns.
    #[serde(default = "default_side")]
    pub width: usize,
    /// Frames stacked per observation.
    #[serde(default = "default_stack")]
    pub stack: usize,
    /// `log` (CARLA's logarithmic grey, default) or `linear`.
    #[serde(default = "default_encoding")]
    pub encoding: DepthEncoding,
    /// Depth (metres) that maps to 1 with the linear encoding; farther is clipped.
    #[serde(default = "default_range")]
    pub max_range: f32,
}

fn default_depth_name() -> String {
    "depth".into()
}
fn default_range() -> f32 {
    100.0
}
fn default_encoding() -> DepthEncoding {
    DepthEncoding::Log
}

impl DepthConfig {
    /// Reject impossible sizes and ranges, and a `max_range` beside `encoding = "log"`, where it
    /// has no effect (at its default it is accepted: resolved configs write every field).
    pub fn validate(&self) -> Result<(), InvalidConfig> {
        if !(self.max_range.is_finite() && self.max_range > 0.0) {
            return Err(InvalidConfig::new(
                "max_range",
                format!("must be a positive number of metres, got {}", self.max_range),
            ));
        }
        if self.encoding == DepthEncoding::Log && self.max_range != default_range() {
            return Err(InvalidConfig::new(
                "max_range",
                format!(
                    "has no effect with encoding = \"log\" (CARLA's fixed logarithmic scale), got {}; remove it, \
                     or use encoding = \"linear\"",
                    self.max_range
                ),
            ));
        }
        validate_image(self.height, self.width, self.stack)
    }

    /// `[1, H, W]` frames in metres stored at 1/64 m, the encoding in the spec's options.
    pub fn spec(&self) -> ModalitySpec {
        let mut spec = image_spec(&self.name, "depth", 1, (self.height, self.width, self.stack), FrameStorage::U16);
        // For tools that show depth the way the agent sees it (`mmrl render`).
        let encoding = match self.encoding {
            DepthEncoding::Log => "log",
            DepthEncoding::Linear => "linear",
        };
        spec.options.insert("encoding".into(), encoding.into());
        spec.options.insert("max_range".into(), self.max_range.to_string());
        spec
    }
}

/// Config of the `state` modality: a low-dimensional state vector. Its length comes from the
/// env unless `dim` pins it. On the driving env, `vehicles = N` adds the N nearest cars,
/// `lanes = true` the nearest car ahead and behind in every lane and `ego_lanes = true` the same
/// for the lanes right of, at and left of the ego.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StateConfig {
    /// Name in configs and metrics (default `state`).
    #[serde(default = "default_state_name")]
    pub name: String,
    /// Vector length; omitted, the env decides. Given, the env must agree.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dim: Option<usize>,
    /// Vectors stacked per observation.
    #[serde(default = "default_state_stack")]
    pub stack: usize,
    /// Other vehicles the env appends to the vector (the driving env only; unset: none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vehicles: Option<usize>,
    /// The driving env only: also append, for every lane (rightmost first), the nearest car
    /// ahead and the nearest behind within 150 m, each `[present, ds / 100 m, dv / 30 m/s]`
    /// (a lane-relative view of the traffic, 6 values per lane).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub lanes: bool,
    /// The driving env only: also append the same traffic in the ego's frame: its offset from
    /// its lane's centre, then for the lane to its right, its own and the one to its left
    /// `[lane exists, ahead: present, ds, dv, behind: present, ds, dv]` (22 values), so that
    /// the car ahead in the ego's own lane always sits in the same place.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub ego_lanes: bool,
}

fn default_state_name() -> String {
    "state".into()
}
fn default_state_stack() -> usize {
    1
}

impl StateConfig {
    /// Reject a zero length and impossible stacks.
    pub fn validate(&self) -> Result<(), InvalidConfig> {
        if let Some(d) = self.dim {
            positive("dim", d)?;
        }
        at_most("stack", self.stack, MAX_STACK)
    }

    /// A vector spec (`dim = 0` when the env decides), the traffic views in the options.
    pub fn spec(&self) -> ModalitySpec {
        let mut options = std::collections::BTreeMap::new();
        if let Some(n) = self.vehicles {
            options.insert("vehicles".to_string(), n.to_string());
        }
        if self.lanes {
            options.insert("lanes".to_string(), "true".to_string());
        }
        if self.ego_lanes {
            options.insert("ego_lanes".to_string(), "true".to_string());
        }
        ModalitySpec {
            name: self.name.clone(),
            kind: "state".into(),
            frame: FrameShape::Vector { dim: self.dim.unwrap_or(0) },
            stack: self.stack,
            storage: FrameStorage::F32,
            options,
        }
    }
}

/// Which of the four sensors a spec is (`None`: another kind, e.g. a plugin's own).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SensorKind {
    /// `rgb`.
    Rgb,
    /// `events`.
    Events,
    /// `depth`.
    Depth,
    /// `state`.
    State,
}

impl SensorKind {
    /// The kind of `spec`, if it is one of the four.
    pub fn of(spec: &ModalitySpec) -> Option<Self> {
        match spec.kind.as_str() {
            "rgb" => Some(Self::Rgb),
            "events" => Some(Self::Events),
            "depth" => Some(Self::Depth),
            "state" => Some(Self::State),
            _ => None,
        }
    }
}

/// The event camera's settings, as [`EventsConfig::spec`] put them into a spec's options (the
/// typed reading of those strings: simulators and tools use this, never the strings).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EventOptions {
    /// Voxel grid or polarity frame.
    pub representation: EventRepresentation,
    /// The voxel grid's time axis.
    pub time_normalisation: TimeNormalisation,
}

impl EventOptions {
    /// The settings `spec` carries (the defaults where it carries none).
    pub fn of(spec: &ModalitySpec) -> Self {
        let representation = match spec.options.get("representation").map(String::as_str) {
            Some("polarity") => EventRepresentation::Polarity,
            _ => EventRepresentation::Voxel,
        };
        let time_normalisation =
            TimeNormalisation::from_option(spec.options.get("time_normalisation").map(String::as_str));
        Self { representation, time_normalisation }
    }
}

/// The depth camera's encoding for the network, as [`DepthConfig::spec`] put it into a spec.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DepthOptions {
    /// Log or linear.
    pub encoding: DepthEncoding,
    /// Metres that map to 1 under the linear encoding.
    pub max_range: f32,
}

impl DepthOptions {
    /// The settings `spec` carries (the defaults where it carries none).
    pub fn of(spec: &ModalitySpec) -> Self {
        let encoding = match spec.options.get("encoding").map(String::as_str) {
            Some("linear") => DepthEncoding::Linear,
            _ => DepthEncoding::Log,
        };
        let max_range = spec.options.get("max_range").and_then(|r| r.parse::<f32>().ok()).unwrap_or_else(default_range);
        Self { encoding, max_range }
    }
}

/// The traffic views a `state` spec asks for, as [`StateConfig::spec`] put them into it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct StateViews {
    /// Nearest cars appended (0: none).
    pub vehicles: usize,
    /// The per-lane view.
    pub lanes: bool,
    /// The ego-lane view.
    pub ego_lanes: bool,
}

impl StateViews {
    /// The views `spec` asks for; an unreadable `vehicles` is an error naming the modality.
    pub fn of(spec: &ModalitySpec) -> Result<Self, InvalidConfig> {
        let vehicles = match spec.options.get("vehicles") {
            None => 0,
            Some(v) => v.parse::<usize>().map_err(|_| {
                InvalidConfig::new(
                    format!("modality `{}`.vehicles", spec.name),
                    format!("must be a whole number, got {v}"),
                )
            })?,
        };
        let flag = |key: &str| spec.options.get(key).is_some_and(|v| v == "true");
        Ok(Self { vehicles, lanes: flag("lanes"), ego_lanes: flag("ego_lanes") })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_parse_with_the_study_files_defaults_and_refuse_unknown_fields() {
        let e: EventsConfig = toml::from_str("representation = \"polarity\"\nheight = 32\nwidth = 32").unwrap();
        let spec = e.spec();
        assert_eq!(spec.frame, FrameShape::Image { channels: 2, height: 32, width: 32 });
        assert_eq!(spec.stack, 3);
        assert_eq!(spec.options["representation"], "polarity");
        let err = toml::from_str::<RgbConfig>("hieght = 3").unwrap_err().to_string();
        assert!(err.contains("unknown field `hieght`") && err.contains("height"), "{err}");
        let small: RgbConfig = toml::from_str("height = 4").unwrap();
        assert_eq!(small.validate().unwrap_err().field, "height");
        let s: StateConfig = toml::from_str("vehicles = 3\nlanes = true").unwrap();
        assert_eq!(s.spec().options.len(), 2);
        assert_eq!(s.spec().frame, FrameShape::Vector { dim: 0 });
        let d: DepthConfig = toml::from_str("max_range = -1.0").unwrap();
        assert_eq!(d.validate().unwrap_err().field, "max_range");
    }

    #[test]
    fn the_typed_readers_return_what_the_configs_wrote() {
        for text in ["", "representation = \"polarity\"", "time_normalisation = \"window\""] {
            let e: EventsConfig = toml::from_str(text).unwrap();
            let read = EventOptions::of(&e.spec());
            assert_eq!((read.representation, read.time_normalisation), (e.representation, e.time_normalisation));
        }
        for text in ["", "encoding = \"linear\"\nmax_range = 37.5"] {
            let d: DepthConfig = toml::from_str(text).unwrap();
            assert_eq!(DepthOptions::of(&d.spec()), DepthOptions { encoding: d.encoding, max_range: d.max_range });
        }
        for text in ["", "vehicles = 7", "lanes = true\nego_lanes = true"] {
            let c: StateConfig = toml::from_str(text).unwrap();
            let v = StateViews::of(&c.spec()).unwrap();
            assert_eq!(v, StateViews { vehicles: c.vehicles.unwrap_or(0), lanes: c.lanes, ego_lanes: c.ego_lanes });
        }
        let mut bad = StateConfig { vehicles: Some(1), ..toml::from_str("").unwrap() }.spec();
        bad.options.insert("vehicles".into(), "many".into());
        assert_eq!(StateViews::of(&bad).unwrap_err().field, "modality `state`.vehicles");
        let rgb: RgbConfig = toml::from_str("").unwrap();
        assert_eq!(SensorKind::of(&rgb.spec()), Some(SensorKind::Rgb));
    }
}
