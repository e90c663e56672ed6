//! The two DeepMind Control tasks of the paper's supplement A.4: what each one reads from the
//! physics, its timesteps and its reward, as dm_control's suite defines them.

use super::tolerance::{Sigmoid, tolerance};
use serde::{Deserialize, Serialize};

/// A DMControl task.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Task {
    /// `cheetah-run`: reward `clip(speed / 10, 0, 1)`.
    #[serde(rename = "cheetah-run")]
    CheetahRun,
    /// `walker-walk`: stand upright at height and move forward at 1 m/s or more.
    #[serde(rename = "walker-walk")]
    WalkerWalk,
}

/// The task names a config accepts.
pub const TASK_NAMES: [&str; 2] = ["cheetah-run", "walker-walk"];

/// The physical quantities a task's reward reads, taken from the physics after a control step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RewardInputs {
    /// x component of the torso subtree's linear velocity (sensor `torso_subtreelinvel`), m/s.
    pub forward_velocity: f64,
    /// Height of the torso body frame, m (walker).
    pub torso_height: f64,
    /// `zz` entry of the torso's orientation matrix (1 upright, -1 upside down) (walker).
    pub torso_zz: f64,
}

impl Task {
    /// The dm_control model file under `suite/`.
    pub fn model_file(self) -> &'static str {
        match self {
            Self::CheetahRun => "cheetah.xml",
            Self::WalkerWalk => "walker.xml",
        }
    }

    /// The task called `name` in configs, if any.
    pub fn from_name(name: &str) -> Option<Self> {
        [Self::CheetahRun, Self::WalkerWalk].into_iter().find(|t| t.name() == name)
    }

    /// Length of dm_control's proprioceptive observation (cheetah 17, walker 24).
    pub fn state_dim(self) -> usize {
        match self {
            Self::CheetahRun => 17,
            Self::WalkerWalk => 24,
        }
    }

    /// Name as written in configs.
    pub fn name(self) -> &'static str {
        match self {
            Self::CheetahRun => "cheetah-run",
            Self::WalkerWalk => "walker-walk",
        }
    }

    /// The task's control timestep, s (cheetah 0.01, walker 0.025).
    pub fn control_timestep(self) -> f64 {
        match self {
            Self::CheetahRun => 0.01,
            Self::WalkerWalk => 0.025,
        }
    }

    /// The model's physics timestep, s (the XML's `<option timestep>`; checked against the loaded model).
    pub fn physics_timestep(self) -> f64 {
        match self {
            Self::CheetahRun => 0.01,
            Self::WalkerWalk => 0.0025,
        }
    }

    /// Physics steps per control step (1 for cheetah, 10 for walker).
    pub fn physics_steps_per_control_step(self) -> usize {
        (self.control_timestep() / self.physics_timestep()).round() as usize
    }

    /// Episode length in seconds (cheetah 10, walker 25): 1000 control steps for both.
    pub fn time_limit(self) -> f64 {
        match self {
            Self::CheetahRun => 10.0,
            Self::WalkerWalk => 25.0,
        }
    }

    /// Control steps per episode (1000 for both).
    pub fn control_steps_per_episode(self) -> usize {
        (self.time_limit() / self.control_timestep()).round() as usize
    }

    /// The action repeat pixel-RL papers use (cheetah 4, walker 2).
    pub fn default_action_repeat(self) -> usize {
        match self {
            Self::CheetahRun => 4,
            Self::WalkerWalk => 2,
        }
    }

    /// The reward of one control step, in [0, 1].
    pub fn reward(self, s: &RewardInputs) -> f64 {
        match self {
            Self::CheetahRun => cheetah_run_reward(s.forward_velocity),
            Self::WalkerWalk => walker_walk_reward(s.torso_height, s.torso_zz, s.forward_velocity),
        }
    }
}

/// dm_control's `_RUN_SPEED` for cheetah, m/s.
pub const CHEETAH_RUN_SPEED: f64 = 10.0;
/// dm_control's `_STAND_HEIGHT` for walker, m.
pub const WALKER_STAND_HEIGHT: f64 = 1.2;
/// dm_control's `_WALK_SPEED` for walker, m/s.
pub const WALKER_WALK_SPEED: f64 = 1.0;

/// `tolerance(speed, (10, inf), margin 10, linear, value_at_margin 0)` = `clip(speed / 10, 0, 1)`.
pub fn cheetah_run_reward(speed: f64) -> f64 {
    tolerance(speed, CHEETAH_RUN_SPEED, f64::INFINITY, CHEETAH_RUN_SPEED, Sigmoid::Linear, 0.0)
}

/// `stand * (5 move + 1) / 6` with `stand = (3 standing + upright) / 4`,
/// `standing = tolerance(height, (1.2, inf), margin 0.6)`, `upright = (1 + zz) / 2` and
/// `move = tolerance(vx, (1, inf), margin 0.5, linear, value_at_margin 0.5)`.
pub fn walker_walk_reward(torso_height: f64, torso_zz: f64, horizontal_velocity: f64) -> f64 {
    let standing =
        tolerance(torso_height, WALKER_STAND_HEIGHT, f64::INFINITY, WALKER_STAND_HEIGHT / 2.0, Sigmoid::Gaussian, 0.1);
    let upright = (1.0 + torso_zz) / 2.0;
    let stand_reward = (3.0 * standing + upright) / 4.0;
    let move_reward =
        tolerance(horizontal_velocity, WALKER_WALK_SPEED, f64::INFINITY, WALKER_WALK_SPEED / 2.0, Sigmoid::Linear, 0.5);
    stand_reward * (5.0 * move_reward + 1.0) / 6.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cheetah_reward_is_clipped_speed_over_ten() {
        for speed in [-5.0, -0.1, 0.0, 0.5, 3.7, 9.99, 10.0, 12.0, 100.0] {
            let expected = (speed / 10.0_f64).clamp(0.0, 1.0);
            let got = Task::CheetahRun.reward(&RewardInputs { forward_velocity: speed, ..Default::default() });
            assert!((got - expected).abs() < 1e-12, "speed {speed}: {got} vs {expected}");
        }
    }

    #[test]
    fn walker_reward_on_hand_computed_states() {
        // Upright at height, walking fast: every factor 1.
        assert!((walker_walk_reward(1.3, 1.0, 1.5) - 1.0).abs() < 1e-12);
        // Upright at height, standing still: move = tolerance(0, (1, inf), 0.5, linear, 0.5) = 0
        // (d = 2, scaled distance 1) -> 1 * (0 + 1) / 6.
        assert!((walker_walk_reward(1.3, 1.0, 0.0) - 1.0 / 6.0).abs() < 1e-12);
        // Height one margin low (0.6 m): standing = 0.1; lying flat: zz = 0 -> upright 0.5;
        // stand = (0.3 + 0.5) / 4 = 0.2; vx = 0.75: d = 0.5, move = 0.75 -> 0.2 * 4.75 / 6.
        assert!((walker_walk_reward(0.6, 0.0, 0.75) - 0.2 * 4.75 / 6.0).abs() < 1e-12);
        // Upside down at height: upright 0 -> stand 0.75; vx = 1 -> move 1 -> 0.75.
        assert!((walker_walk_reward(1.5, -1.0, 1.0) - 0.75).abs() < 1e-12);
    }

    #[test]
    fn timesteps_give_thousand_control_steps() {
        assert_eq!(Task::CheetahRun.physics_steps_per_control_step(), 1);
        assert_eq!(Task::WalkerWalk.physics_steps_per_control_step(), 10);
        assert_eq!(Task::CheetahRun.control_steps_per_episode(), 1000);
        assert_eq!(Task::WalkerWalk.control_steps_per_episode(), 1000);
    }
}
