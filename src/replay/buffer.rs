//! The transition ring over per-modality frame rings.

use super::frames::FrameRing;
use crate::plugin::{ModalitySpec, Observation};
use rand::Rng;

/// A sampled batch, decoded to f32 (raw modality values, before preprocessing).
#[derive(Clone, Debug, PartialEq)]
pub struct Batch {
    /// Transitions in the batch.
    pub size: usize,
    /// Per modality: `[B, C * k, H, W]` row-major stacks of the observations.
    pub obs: Vec<Vec<f32>>,
    /// Per modality: the next observations' stacks, same shape.
    pub next_obs: Vec<Vec<f32>>,
    /// `[B, |A|]` actions.
    pub actions: Vec<f32>,
    /// `[B]` rewards.
    pub rewards: Vec<f32>,
    /// `[B]` 1 unless the transition truly terminated (time-limit ends bootstrap).
    pub not_terminated: Vec<f32>,
    /// `[B]` 1 where the episode was truncated by the time limit.
    pub truncated: Vec<f32>,
}

/// Replay of up to `capacity` transitions, each frame stored once.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct ReplayBuffer {
    specs: Vec<ModalitySpec>,
    rings: Vec<FrameRing>,
    frame_slots: u64,
    max_stack: u64,
    capacity: usize,
    action_dim: usize,
    obs_frame: Vec<u64>,
    next_frame: Vec<u64>,
    episode_first: Vec<u64>,
    actions: Vec<f32>,
    rewards: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    head: usize,
    len: usize,
    frames_written: u64,
    current: Option<(u64, u64)>,
}

impl ReplayBuffer {
    /// A buffer of `capacity` transitions of these modalities and actions of `action_dim`.
    /// Frame rings hold `capacity + capacity / 64 + 2 * max_stack` frames: enough for every live
    /// transition's stacks while episodes average at least 64 steps; with shorter episodes the
    /// oldest transitions are evicted early rather than ever shown an overwritten frame.
    pub fn new(specs: &[ModalitySpec], action_dim: usize, capacity: usize) -> Self {
        assert!(capacity > 0, "replay capacity must be positive");
        let max_stack = specs.iter().map(|m| m.stack).max().unwrap_or(1) as u64;
        let frame_slots = capacity as u64 + capacity as u64 / 64 + 2 * max_stack;
        Self {
            specs: specs.to_vec(),
            rings: specs.iter().map(|m| FrameRing::new(m.storage, m.frame_len(), frame_slots as usize)).collect(),
            frame_slots,
            max_stack,
            capacity,
            action_dim,
            obs_frame: vec![0; capacity],
            next_frame: vec![0; capacity],
            episode_first: vec![0; capacity],
            actions: vec![0.0; capacity * action_dim],
            rewards: vec![0.0; capacity],
            terminated: vec![false; capacity],
            truncated: vec![false; capacity],
            head: 0,
            len: 0,
            frames_written: 0,
            current: None,
        }
    }

    /// Transitions held.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether no transition is held.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    fn write_frames(&mut self, obs: &Observation) -> u64 {
        let n = self.frames_written;
        for (ring, f) in self.rings.iter_mut().zip(&obs.frames) {
            ring.put(n, f);
        }
        self.frames_written += 1;
        // Drop transitions whose oldest needed frame was just overwritten.
        let overwritten_below = self.frames_written.saturating_sub(self.frame_slots);
        while self.len > 0 {
            let oldest = (self.head + self.capacity - self.len) % self.capacity;
            let needed = self.obs_frame[oldest].saturating_sub(self.max_stack - 1).max(self.episode_first[oldest]);
            if needed >= overwritten_below {
                break;
            }
            self.len -= 1;
        }
        n
    }

    /// Start an episode with its first observation.
    pub fn start_episode(&mut self, obs: &Observation) {
        let n = self.write_frames(obs);
        self.current = Some((n, n));
    }

    /// Add the transition from the current observation by `action` to `next`.
    pub fn push(&mut self, action: &[f32], reward: f32, next: &Observation, terminated: bool, truncated: bool) {
        assert_eq!(action.len(), self.action_dim, "action size");
        let (obs, first) = self.current.expect("start_episode before push");
        let next_n = self.write_frames(next);
        let i = self.head;
        self.obs_frame[i] = obs;
        self.next_frame[i] = next_n;
        self.episode_first[i] = first;
        self.actions[i * self.action_dim..(i + 1) * self.action_dim].copy_from_slice(action);
        self.rewards[i] = reward;
        self.terminated[i] = terminated;
        self.truncated[i] = truncated;
        self.head = (self.head + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
        self.current = Some((next_n, first));
    }

    fn stack_into(&self, m: usize, frame: u64, first: u64, out: &mut Vec<f32>) {
        let k = self.specs[m].stack as u64;
        let len = self.rings[m].frame_len();
        for back in (0..k).rev() {
            let n = frame.saturating_sub(back).max(first);
            let start = out.len();
            out.resize(start + len, 0.0);
            self.rings[m].get(n, &mut out[start..]);
        }
    }

    /// The `j`-th live transition (0 = oldest) as a batch of one.
    pub fn get(&self, j: usize) -> Batch {
        self.gather(&[j])
    }

    /// `size` transitions drawn uniformly with replacement.
    pub fn sample<R: Rng>(&self, size: usize, rng: &mut R) -> Batch {
        assert!(self.len > 0, "sample from an empty buffer");
        let picks: Vec<usize> = (0..size).map(|_| rng.gen_range(0..self.len)).collect();
        self.gather(&picks)
    }

    fn gather(&self, picks: &[usize]) -> Batch {
        let oldest = (self.head + self.capacity - self.len) % self.capacity;
        let mut b = Batch {
            size: picks.len(),
            obs: vec![Vec::new(); self.specs.len()],
            next_obs: vec![Vec::new(); self.specs.len()],
            actions: Vec::with_capacity(picks.len() * self.action_dim),
            rewards: Vec::with_capacity(picks.len()),
            not_terminated: Vec::with_capacity(picks.len()),
            truncated: Vec::with_capacity(picks.len()),
        };
        for &j in picks {
            assert!(j < self.len, "transition {j} of {}", self.len);
            let i = (oldest + j) % self.capacity;
            for m in 0..self.specs.len() {
                self.stack_into(m, self.obs_frame[i], self.episode_first[i], &mut b.obs[m]);
                self.stack_into(m, self.next_frame[i], self.episode_first[i], &mut b.next_obs[m]);
            }
            b.actions.extend_from_slice(&self.actions[i * self.action_dim..(i + 1) * self.action_dim]);
            b.rewards.push(self.rewards[i]);
            b.not_terminated.push(if self.terminated[i] { 0.0 } else { 1.0 });
            b.truncated.push(if self.truncated[i] { 1.0 } else { 0.0 });
        }
        b
    }

    /// The whole buffer as bytes (for checkpoints).
    pub fn to_bytes(&self) -> Vec<u8> {
        bincode::serialize(self).expect("replay serialises")
    }

    /// A buffer from [`ReplayBuffer::to_bytes`]; `None` if the bytes are not one.
    pub fn from_bytes(bytes: &[u8]) -> Option<Self> {
        bincode::deserialize(bytes).ok()
    }

    /// Bytes held by frames and transition records.
    pub fn bytes(&self) -> usize {
        let frames: usize = self.rings.iter().map(FrameRing::bytes).sum();
        let per_transition = 3 * 8 + 4 * self.action_dim + 4 + 2;
        frames + self.capacity * per_transition
    }

    /// Bytes per transition at full capacity (frames amortised over transitions).
    pub fn bytes_per_transition(&self) -> f64 {
        self.bytes() as f64 / self.capacity as f64
    }
}
