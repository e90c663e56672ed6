//! What the sensor modalities and the simulators that render them agree on: the smallest image
//! side, CARLA's logarithmic depth encoding, the event camera's time axis, and the check that a simulator without traffic refuses a
//! `state` modality that asks for other vehicles.

use crate::{InvalidConfig, ModalitySpec};
use serde::{Deserialize, Serialize};

/// The smallest image side the sensors render (the driving cameras' documented floor).
pub const MIN_SIDE: usize = 8;

/// CARLA's logarithmic depth constant: `ln(1000 / 3.33...)`.
pub const LOG_DEPTH_SCALE: f32 = 5.70378;

/// CARLA's logarithmic depth of `metres`, in [0, 1].
pub fn log_depth(metres: f32) -> f32 {
    (1.0 + (metres.max(1e-6) / 1000.0).ln() / LOG_DEPTH_SCALE).clamp(0.0, 1.0)
}

/// The time axis of the event camera's voxel grid.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TimeNormalisation {
    /// Timestamps normalised over the events' own span (E2VID; dT = 0 counts as 1).
    #[default]
    Span,
    /// Timestamps normalised over the step's window [t0, t1].
    Window,
}

impl TimeNormalisation {
    /// The option value carried in the spec.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Span => "span",
            Self::Window => "window",
        }
    }

    /// From a spec option (`None`: the default).
    pub fn from_option(value: Option<&str>) -> Self {
        match value {
            Some("window") => Self::Window,
            _ => Self::Span,
        }
    }
}

/// For envs without other vehicles: refuse a `state` modality that asks for them.
pub fn refuse_vehicles(m: &ModalitySpec, env: &str) -> Result<(), InvalidConfig> {
    for key in ["vehicles", "lanes", "ego_lanes"] {
        if m.kind == "state" && m.options.contains_key(key) {
            return Err(InvalidConfig::new(
                format!("modality `{}`.{key}", m.name),
                format!("`{env}` has no other vehicles; `{key}` applies to the `highway` env only"),
            ));
        }
    }
    Ok(())
}
