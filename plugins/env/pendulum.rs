//! `pendulum`: gymnasium Pendulum-v1 (g = 10, m = l = 1, dt = 0.05, max speed 8, max torque 2,
//! 200-step episodes ended by truncation only). Observation `[cos theta, sin theta, theta_dot]`
//! through a `state` modality; reward `-(wrap(theta)^2 + 0.1 theta_dot^2 + 0.001 u^2)`.

use crate::plugin::error::positive;
use crate::plugin::sensor_config::SensorKind;
use crate::plugin::{
    ActionSpec, Env, EnvConfig, EnvSpec, FrameShape, InvalidConfig, ModalitySpec, Observation, PluginInfo, PluginKind,
    Transition,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::f64::consts::PI;

const G: f64 = 10.0;
const MASS: f64 = 1.0;
const LENGTH: f64 = 1.0;
const DT: f64 = 0.05;
const MAX_SPEED: f64 = 8.0;
const MAX_TORQUE: f64 = 2.0;

/// Config of the `pendulum` env.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PendulumConfig {
    /// Steps before truncation (200 in gymnasium).
    #[serde(default = "default_length")]
    pub episode_length: usize,
}

fn default_length() -> usize {
    200
}

impl Default for PendulumConfig {
    fn default() -> Self {
        Self { episode_length: default_length() }
    }
}

/// `((x + pi) mod 2 pi) - pi`, as gymnasium's `angle_normalize`.
pub fn wrap_angle(x: f64) -> f64 {
    (x + PI).rem_euclid(2.0 * PI) - PI
}

/// The pendulum at run time.
pub struct Pendulum {
    spec: EnvSpec,
    theta: f64,
    theta_dot: f64,
    steps: usize,
}

impl Pendulum {
    fn observe(&self) -> Observation {
        let frame = vec![self.theta.cos() as f32, self.theta.sin() as f32, self.theta_dot as f32];
        Observation { frames: vec![frame; self.spec.modalities.len()] }
    }

    /// Set the state directly (for tests).
    pub fn set_state(&mut self, theta: f64, theta_dot: f64) {
        self.theta = theta;
        self.theta_dot = theta_dot;
    }
}

impl Env for Pendulum {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: u64) -> Observation {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        self.theta = rng.gen_range(-PI..PI);
        self.theta_dot = rng.gen_range(-1.0..1.0);
        self.steps = 0;
        self.observe()
    }

    fn step(&mut self, action: &[f32]) -> Transition {
        let u = f64::from(action[0]).clamp(-MAX_TORQUE, MAX_TORQUE);
        let cost = wrap_angle(self.theta).powi(2) + 0.1 * self.theta_dot.powi(2) + 0.001 * u * u;
        let acc = 3.0 * G / (2.0 * LENGTH) * self.theta.sin() + 3.0 / (MASS * LENGTH * LENGTH) * u;
        self.theta_dot = (self.theta_dot + acc * DT).clamp(-MAX_SPEED, MAX_SPEED);
        self.theta += self.theta_dot * DT;
        self.steps += 1;
        Transition {
            observation: self.observe(),
            reward: -cost as f32,
            terminated: false,
            truncated: self.steps >= self.spec.episode_length,
            info: BTreeMap::new(),
        }
    }
}

fn resolve(modalities: &[ModalitySpec]) -> Vec<ModalitySpec> {
    modalities.iter().map(|m| ModalitySpec { frame: FrameShape::Vector { dim: 3 }, ..m.clone() }).collect()
}

#[typetag::serde(name = "pendulum")]
impl EnvConfig for PendulumConfig {
    fn validate(&self, modalities: &[ModalitySpec]) -> Result<(), InvalidConfig> {
        positive("episode_length", self.episode_length)?;
        if modalities.is_empty() {
            return Err(InvalidConfig::new("", "needs a `state` modality"));
        }
        for m in modalities {
            crate::plugin::sensors::refuse_vehicles(m, "pendulum")?;
            match m.frame {
                FrameShape::Vector { dim: 0 | 3 } if SensorKind::of(m) == Some(SensorKind::State) => {}
                _ => {
                    return Err(InvalidConfig::new(
                        "",
                        format!(
                            "pendulum renders only `state` vectors of length 3; modality `{}` is `{}` {:?}",
                            m.name, m.kind, m.frame
                        ),
                    ));
                }
            }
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
        EnvSpec {
            name: "pendulum".into(),
            modalities: resolve(modalities),
            action: ActionSpec::symmetric(1, MAX_TORQUE as f32),
            conditions: self.conditions(),
            episode_length: self.episode_length,
        }
    }

    fn build(&self, modalities: &[ModalitySpec], condition: &str) -> Result<Box<dyn Env>, InvalidConfig> {
        self.validate(modalities)?;
        if condition != "default" {
            return Err(InvalidConfig::new(
                "conditions",
                format!("pendulum has no condition `{condition}`; expected `default`"),
            ));
        }
        Ok(Box::new(Pendulum { spec: self.spec(modalities), theta: 0.0, theta_dot: 0.0, steps: 0 }))
    }
}

inventory::submit! {
    PluginInfo {
        kind: PluginKind::Env,
        name: "pendulum",
        summary: "gymnasium Pendulum-v1 dynamics and reward, 200-step episodes, `state` modality",
        example: "kind = \"pendulum\"\nepisode_length = 200\n",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env() -> Pendulum {
        let cfg = PendulumConfig::default();
        let m = ModalitySpec {
            name: "state".into(),
            kind: "state".into(),
            frame: FrameShape::Vector { dim: 0 },
            stack: 1,
            storage: crate::plugin::FrameStorage::F32,
            options: Default::default(),
        };
        Pendulum { spec: cfg.spec(&[m]), theta: 0.0, theta_dot: 0.0, steps: 0 }
    }

    #[test]
    fn one_step_matches_the_hand_computed_dynamics() {
        let mut e = env();
        e.set_state(1.0, 0.5);
        let t = e.step(&[1.5]);
        let cost = 1.0 + 0.1 * 0.25 + 0.001 * 2.25;
        assert!((f64::from(t.reward) + cost).abs() < 1e-6);
        let dot = 0.5 + (15.0 * 1.0f64.sin() + 3.0 * 1.5) * 0.05;
        assert!((e.theta_dot - dot).abs() < 1e-12);
        assert!((e.theta - (1.0 + dot * 0.05)).abs() < 1e-12);
        // Torque is clipped to 2 and speed to 8.
        e.set_state(0.0, 7.99);
        e.step(&[100.0]);
        assert_eq!(e.theta_dot, 8.0);
    }

    #[test]
    fn reset_is_deterministic_and_episodes_truncate_at_200() {
        let mut e = env();
        let a = e.reset(42);
        assert_eq!(a, e.reset(42));
        assert_ne!(a, e.reset(43));
        let mut last = None;
        for _ in 0..200 {
            last = Some(e.step(&[0.0]));
        }
        let last = last.unwrap();
        assert!(last.truncated && !last.terminated);
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12 || (wrap_angle(3.0 * PI) + PI).abs() < 1e-12);
    }
}
