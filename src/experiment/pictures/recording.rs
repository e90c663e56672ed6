//! Recording an evaluation episode: every camera side by side per step, with the step's reward
//! and speed captioned, ready to encode as a GIF (`mmrl eval --gif`).

use crate::experiment::caption::{enlarged, with_caption};
use crate::experiment::evaluate::EvalEvent;
use crate::experiment::render::{Picture, picture, side_by_side};
use crate::plugin::{ModalitySpec, Observation};

/// Frames are enlarged (by a whole factor) until they are at least this tall, so the caption
/// fits and small observations stay visible.
pub const MIN_FRAME_HEIGHT: usize = 96;

/// Collects the frames of one episode of an evaluation (an [`EvalEvent`] observer).
pub struct EpisodeRecorder {
    modalities: Vec<ModalitySpec>,
    episode: usize,
    max_frames: usize,
    step: usize,
    /// The frames so far: the reset observation, then one per step.
    pub frames: Vec<Picture>,
}

impl EpisodeRecorder {
    /// Record episode `episode` (0-based) of an evaluation whose env has `modalities`, keeping
    /// at most `max_frames` frames (the reset frame included).
    pub fn new(modalities: &[ModalitySpec], episode: usize, max_frames: usize) -> Self {
        Self { modalities: modalities.to_vec(), episode, max_frames, step: 0, frames: Vec::new() }
    }

    /// Whether the env has any camera to record.
    pub fn has_images(&self) -> bool {
        self.modalities.iter().any(ModalitySpec::is_image)
    }

    /// Take one evaluation event.
    pub fn observe(&mut self, event: EvalEvent<'_>) {
        match event {
            EvalEvent::Reset { episode, observation } if episode == self.episode => {
                self.push(observation, "STEP 0".to_string());
            }
            EvalEvent::Step { episode, transition } if episode == self.episode => {
                self.step += 1;
                let speed = match transition.info.get("speed") {
                    Some(v) => format!("  V {v:.1} M/S"),
                    None => String::new(),
                };
                let text = format!("STEP {}  R {:+.2}{speed}", self.step, transition.reward);
                self.push(&transition.observation, text);
            }
            _ => {}
        }
    }

    fn push(&mut self, observation: &Observation, text: String) {
        if self.frames.len() >= self.max_frames {
            return;
        }
        let pics: Vec<Picture> =
            self.modalities.iter().zip(&observation.frames).filter_map(|(m, f)| picture(m, f)).collect();
        if pics.is_empty() {
            return;
        }
        let row = side_by_side(&pics);
        let factor = MIN_FRAME_HEIGHT.div_ceil(row.height.max(1));
        self.frames.push(with_caption(&enlarged(&row, factor), &text));
    }
}
