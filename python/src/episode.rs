//! One highway and its episodes as gymnasium sees them: `reset(seed)` starts the episode the Rust
//! env starts with that seed; a reset without a seed draws the next episode's seed from a
//! generator seeded by the last seed given (from the OS when none was ever given), so a seeded
//! env's whole sequence of episodes repeats.

use mmrl_env::{Env, Observation, Transition};
use mmrl_highway::Highway;
use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A highway with gymnasium's episode rules.
pub struct Episodes {
    env: Highway,
    seeds: Option<ChaCha8Rng>,
    /// Whether an episode is running (reset, and not yet terminated or truncated).
    running: bool,
    /// The last observation's frames, kept only for `render()`.
    last: Option<Observation>,
    keep_last: bool,
}

/// Why a step was refused.
#[derive(Debug, PartialEq, Eq)]
pub enum StepError {
    /// No episode is running: reset first.
    NotRunning,
    /// The action is not 2 finite numbers.
    BadAction(String),
}

impl Episodes {
    /// Wrap `env`; `keep_last` keeps the last observation for [`Episodes::last`].
    pub fn new(env: Highway, keep_last: bool) -> Self {
        Self { env, seeds: None, running: false, last: None, keep_last }
    }

    /// Start an episode: with `seed`, the Rust env's episode of that seed.
    pub fn reset(&mut self, seed: Option<u64>) -> Observation {
        let seed = match seed {
            Some(s) => {
                self.seeds = Some(ChaCha8Rng::seed_from_u64(s));
                s
            }
            None => self.seeds.get_or_insert_with(ChaCha8Rng::from_entropy).next_u64(),
        };
        let obs = self.env.reset(seed);
        self.running = true;
        self.remember(&obs);
        obs
    }

    /// One step of a running episode.
    pub fn step(&mut self, action: &[f32]) -> Result<Transition, StepError> {
        if !self.running {
            return Err(StepError::NotRunning);
        }
        check_action(action)?;
        let t = self.env.step(action);
        self.running = !(t.terminated || t.truncated);
        self.remember(&t.observation);
        Ok(t)
    }

    /// The last observation (`None` unless kept, or before the first reset).
    pub fn last(&self) -> Option<&Observation> {
        self.last.as_ref()
    }

    fn remember(&mut self, obs: &Observation) {
        if self.keep_last {
            self.last = Some(obs.clone());
        }
    }
}

/// `Ok` for two finite numbers (the env clips them to [-1, 1]).
pub fn check_action(action: &[f32]) -> Result<(), StepError> {
    if action.len() != 2 {
        return Err(StepError::BadAction(format!(
            "an action is [steer, throttle_brake] (2 numbers), got {} numbers",
            action.len()
        )));
    }
    if let Some(v) = action.iter().find(|v| !v.is_finite()) {
        return Err(StepError::BadAction(format!("action values must be finite, got {v}")));
    }
    Ok(())
}
