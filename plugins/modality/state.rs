//! `state`: a low-dimensional state vector (e.g. pendulum's [cos, sin, velocity]), passed
//! through unchanged. Its length comes from the env unless `dim` pins it. On the driving env,
//! `vehicles = N` adds the N nearest cars (relative position and velocity, with a presence
//! flag), `lanes = true` the nearest car ahead and behind in every lane and `ego_lanes = true`
//! the same for the lanes right of, at and left of the ego: the privileged states of
//! reference agents.
//!
//! Shapes: `[B, dim * stack, 1, 1] -> [B, dim * stack, 1, 1]`.

use crate::plugin::error::{at_most, positive};
use crate::plugin::{
    FrameShape, FrameStorage, InvalidConfig, Modality, ModalityConfig, ModalitySpec, PluginInfo, PluginKind,
};
use burn::tensor::Tensor;
use serde::{Deserialize, Serialize};

/// Config of the `state` modality.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StateConfig {
    /// Name in configs and metrics (default `state`).
    #[serde(default = "default_name")]
    pub name: String,
    /// Vector length; omitted, the env decides. Given, the env must agree.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dim: Option<usize>,
    /// Vectors stacked per observation.
    #[serde(default = "default_stack")]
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

fn default_name() -> String {
    "state".into()
}
fn default_stack() -> usize {
    1
}

/// The runtime `state` modality.
pub struct State(ModalitySpec);

impl Modality for State {
    fn spec(&self) -> &ModalitySpec {
        &self.0
    }
    fn preprocess(&self, batch: Tensor<4>) -> Tensor<4> {
        batch
    }
}

#[typetag::serde(name = "state")]
impl ModalityConfig for StateConfig {
    fn validate(&self) -> Result<(), InvalidConfig> {
        if let Some(d) = self.dim {
            positive("dim", d)?;
        }
        at_most("stack", self.stack, crate::plugin::error::MAX_STACK)
    }
    fn spec(&self) -> ModalitySpec {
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
    fn build(&self, spec: &ModalitySpec) -> Box<dyn Modality> {
        Box::new(State(spec.clone()))
    }
}

inventory::submit! {
    PluginInfo {
        kind: PluginKind::Modality,
        name: "state",
        summary: "low-dimensional state vector from the env, unchanged (highway: `vehicles = N` adds the N nearest cars)",
        example: "kind = \"state\"\nname = \"state\"\nstack = 1\n",
    }
}
