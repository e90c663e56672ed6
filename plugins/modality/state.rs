//! `state`: a low-dimensional state vector (e.g. pendulum's [cos, sin, velocity]), passed
//! through unchanged. Its length comes from the env unless `dim` pins it. On the driving env,
//! `vehicles = N` adds the N nearest cars (relative position and velocity, with a presence
//! flag), `lanes = true` the nearest car ahead and behind in every lane and `ego_lanes = true`
//! the same for the lanes right of, at and left of the ego: the privileged states of
//! reference agents.
//!
//! Shapes: `[B, dim * stack, 1, 1] -> [B, dim * stack, 1, 1]`.

pub use crate::plugin::sensor_config::StateConfig;
use crate::plugin::{InvalidConfig, Modality, ModalityConfig, ModalitySpec, PluginInfo, PluginKind};
use burn::tensor::Tensor;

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
        StateConfig::validate(self)
    }
    fn spec(&self) -> ModalitySpec {
        StateConfig::spec(self)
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
