//! `synthetic`: random frames for any modalities, with a learnable bandit reward. For smoke
//! tests of the whole pipeline and for benchmarks of the update step without rendering cost.
//!
//! Each episode draws a hidden target action a* in [-0.5, 0.5]^|A| from its seed; the reward is
//! `1 - ||a - a*||^2 / |A|`. Frames are independent noise in each modality's raw range (RGB
//! bytes, sparse +-1 events, depth in metres, standard-normal vectors), so only the action
//! matters: an agent that learns reaches a mean reward near 1.

use crate::plugin::error::positive;
use crate::plugin::sensor_config::SensorKind;
use crate::plugin::{
    ActionSpec, Env, EnvConfig, EnvSpec, InvalidConfig, ModalitySpec, Observation, PluginInfo, PluginKind, Transition,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Config of the `synthetic` env.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SyntheticConfig {
    /// Steps before truncation.
    #[serde(default = "default_length")]
    pub episode_length: usize,
    /// |A| (actions in [-1, 1]).
    #[serde(default = "default_action")]
    pub action_dim: usize,
    /// Length of `state` vectors whose modality leaves `dim` open.
    #[serde(default = "default_state")]
    pub state_dim: usize,
}

fn default_length() -> usize {
    100
}
fn default_action() -> usize {
    2
}
fn default_state() -> usize {
    8
}

/// The synthetic env at run time.
pub struct Synthetic {
    spec: EnvSpec,
    rng: ChaCha8Rng,
    target: Vec<f32>,
    steps: usize,
}

impl Synthetic {
    fn frame(&mut self, m: &ModalitySpec) -> Vec<f32> {
        let rng = &mut self.rng;
        (0..m.frame_len())
            .map(|_| match SensorKind::of(m) {
                Some(SensorKind::Rgb) => f32::from(rng.r#gen::<u8>()),
                Some(SensorKind::Events) => [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0, 1.0][rng.gen_range(0..8)],
                Some(SensorKind::Depth) => rng.gen_range(0.0..100.0),
                _ => rng.sample::<f32, _>(StandardNormal),
            })
            .collect()
    }

    fn observe(&mut self) -> Observation {
        let mods = self.spec.modalities.clone();
        Observation { frames: mods.iter().map(|m| self.frame(m)).collect() }
    }
}

impl Env for Synthetic {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: u64) -> Observation {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        let dim = self.spec.action.dim();
        self.target = (0..dim).map(|_| self.rng.gen_range(-0.5..0.5)).collect();
        self.steps = 0;
        self.observe()
    }

    fn step(&mut self, action: &[f32]) -> Transition {
        let err: f32 = action.iter().zip(&self.target).map(|(a, t)| (a.clamp(-1.0, 1.0) - t).powi(2)).sum();
        self.steps += 1;
        Transition {
            observation: self.observe(),
            reward: 1.0 - err / self.target.len() as f32,
            terminated: false,
            truncated: self.steps >= self.spec.episode_length,
            info: BTreeMap::new(),
        }
    }
}

#[typetag::serde(name = "synthetic")]
impl EnvConfig for SyntheticConfig {
    fn validate(&self, modalities: &[ModalitySpec]) -> Result<(), InvalidConfig> {
        positive("episode_length", self.episode_length)?;
        positive("action_dim", self.action_dim)?;
        positive("state_dim", self.state_dim)?;
        if modalities.is_empty() {
            return Err(InvalidConfig::new("", "needs at least one modality"));
        }
        for m in modalities {
            crate::plugin::sensors::refuse_vehicles(m, "synthetic")?;
        }
        Ok(())
    }

    fn conditions(&self) -> Vec<String> {
        vec!["default".into()]
    }

    fn default_condition(&self) -> String {
        "default".into()
    }

    fn spec(&self, modalities: &[ModalitySpec]) -> EnvSpec {
        let modalities = crate::plugin::spec::fill_open_vector_dims(modalities, self.state_dim);
        EnvSpec {
            name: "synthetic".into(),
            modalities,
            action: ActionSpec::symmetric(self.action_dim, 1.0),
            conditions: self.conditions(),
            episode_length: self.episode_length,
        }
    }

    fn build(&self, modalities: &[ModalitySpec], condition: &str) -> Result<Box<dyn Env>, InvalidConfig> {
        self.validate(modalities)?;
        if condition != "default" {
            return Err(InvalidConfig::new(
                "conditions",
                format!("synthetic has no condition `{condition}`; expected `default`"),
            ));
        }
        Ok(Box::new(Synthetic {
            spec: self.spec(modalities),
            rng: ChaCha8Rng::seed_from_u64(0),
            target: vec![0.0; self.action_dim],
            steps: 0,
        }))
    }
}

inventory::submit! {
    PluginInfo {
        kind: PluginKind::Env,
        name: "synthetic",
        summary: "random frames for any modalities + a learnable bandit reward (smoke tests, update benchmarks)",
        example: "kind = \"synthetic\"\nepisode_length = 100\naction_dim = 2\nstate_dim = 8\n",
    }
}
