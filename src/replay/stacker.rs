//! Frame stacking while acting: the last k frames of each modality, the episode's first frame
//! repeated until k frames exist (the same rule the replay buffer uses to rebuild stacks).

use crate::plugin::{ModalitySpec, Observation};
use std::collections::VecDeque;

/// The agent's view of the current episode: a stack per modality.
#[derive(Clone, Debug)]
pub struct FrameStacker {
    stacks: Vec<(usize, VecDeque<Vec<f32>>)>,
}

impl FrameStacker {
    /// Stacks for these modalities (each with its own `stack` depth).
    pub fn new(modalities: &[ModalitySpec]) -> Self {
        Self { stacks: modalities.iter().map(|m| (m.stack, VecDeque::new())).collect() }
    }

    /// Start an episode from its first observation.
    pub fn reset(&mut self, obs: &Observation) {
        for ((k, s), f) in self.stacks.iter_mut().zip(&obs.frames) {
            s.clear();
            s.extend(std::iter::repeat_n(f.clone(), *k));
        }
    }

    /// Append the next observation.
    pub fn push(&mut self, obs: &Observation) {
        for ((_, s), f) in self.stacks.iter_mut().zip(&obs.frames) {
            s.pop_front();
            s.push_back(f.clone());
        }
    }

    /// Modality `i`'s stack, oldest frame first, concatenated: `[C * k, H, W]` row-major.
    pub fn stacked(&self, i: usize) -> Vec<f32> {
        self.stacks[i].1.iter().flatten().copied().collect()
    }
}
