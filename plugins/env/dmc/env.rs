//! The `dmc` env at run time (feature `mujoco`): physics + ray-cast cameras behind [`Env`].

use super::DmcConfig;
use super::physics::Physics;
use super::raycast::{Frame, render};
use mmrl_env::sensor_config::SensorKind;
use mmrl_env::{Env, EnvSpec, FrameShape, InvalidConfig, ModalitySpec, Observation, Transition};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeMap;

/// A DMControl task with its cameras.
pub struct Dmc {
    spec: EnvSpec,
    physics: Physics,
    action_repeat: usize,
    control_steps: usize,
    control_steps_per_episode: usize,
    image: Option<(usize, usize)>,
    frame: Frame,
}

impl Dmc {
    /// Load the task's model and set up its cameras for `modalities` (validated by the caller).
    pub fn new(cfg: &DmcConfig, modalities: &[ModalitySpec]) -> Result<Self, InvalidConfig> {
        let spec = mmrl_env::EnvConfig::spec(cfg, modalities);
        let physics = Physics::load(&cfg.suite_dir()?, cfg.task, cfg.camera)?;
        if physics.action_dim() != spec.action.dim() {
            return Err(InvalidConfig::new(
                "model_dir",
                format!(
                    "the model has {} actuators, {} has {}",
                    physics.action_dim(),
                    cfg.task.name(),
                    spec.action.dim()
                ),
            ));
        }
        let image = spec.modalities.iter().find_map(|m| match m.frame {
            FrameShape::Image { height, width, .. } => Some((height, width)),
            FrameShape::Vector { .. } => None,
        });
        Ok(Self {
            spec,
            physics,
            action_repeat: cfg.action_repeat(),
            control_steps: 0,
            control_steps_per_episode: cfg.task.control_steps_per_episode(),
            image,
            frame: Frame::default(),
        })
    }

    /// The physics (for tests and tools).
    pub fn physics(&self) -> &Physics {
        &self.physics
    }

    /// The last rendered frame (RGB 0..=255 planar, depth in metres).
    pub fn frame(&self) -> &Frame {
        &self.frame
    }

    fn observe(&mut self) -> Observation {
        if let Some((h, w)) = self.image {
            render(&self.physics.scene(), w, h, &mut self.frame);
        }
        let state = self
            .spec
            .modalities
            .iter()
            .any(|m| SensorKind::of(m) == Some(SensorKind::State))
            .then(|| self.physics.state());
        let frames = self
            .spec
            .modalities
            .iter()
            .map(|m| match SensorKind::of(m) {
                Some(SensorKind::Rgb) => self.frame.rgb.clone(),
                Some(SensorKind::Depth) => self.frame.depth.clone(),
                _ => state.clone().unwrap_or_default(),
            })
            .collect();
        Observation { frames }
    }
}

impl Env for Dmc {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: u64) -> Observation {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        self.physics.reset(&mut rng);
        self.control_steps = 0;
        self.observe()
    }

    fn step(&mut self, action: &[f32]) -> Transition {
        let mut reward = 0.0;
        let mut repeats = 0;
        while repeats < self.action_repeat && self.control_steps < self.control_steps_per_episode {
            self.physics.control_step(action);
            reward += self.physics.task_reward();
            self.control_steps += 1;
            repeats += 1;
        }
        let unstable = !self.physics.is_finite();
        let inputs = self.physics.reward_inputs();
        let info = BTreeMap::from([
            ("speed".to_string(), inputs.forward_velocity),
            ("torso_height".to_string(), inputs.torso_height),
            ("physics_unstable".to_string(), f64::from(u8::from(unstable))),
        ]);
        Transition {
            observation: self.observe(),
            reward: reward as f32,
            terminated: false,
            truncated: unstable || self.control_steps >= self.control_steps_per_episode,
            info,
        }
    }
}
