//! Specs: the sizes that flow from the env into every plugin factory, so no plugin guesses one.

use serde::{Deserialize, Serialize};

/// What one frame of a modality looks like.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FrameShape {
    /// An image-like frame `[channels, height, width]`.
    Image {
        /// Channels of one frame (3 for RGB, bins for an event voxel grid, 1 for depth).
        channels: usize,
        /// Rows.
        height: usize,
        /// Columns.
        width: usize,
    },
    /// A state vector of `dim` values.
    Vector {
        /// Length.
        dim: usize,
    },
}

/// How a modality's frames are stored in replay (each frame once).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FrameStorage {
    /// One byte per value, values rounded and clamped to 0..=255 (RGB).
    U8,
    /// Two bytes per value: round(v * 64) clamped to 0..=65535, so 1/64 resolution up to 1024
    /// (depth in metres: 1.6 cm steps out to the driving cameras' 1000 m far plane).
    U16,
    /// Four bytes per value, exact (state vectors).
    F32,
    /// Only the non-zero values, as (u32 index, f32 value) pairs: 8 bytes per non-zero, exact
    /// (event voxel grids, which are mostly zero).
    Sparse,
}

impl FrameStorage {
    /// Bytes per stored value for dense storage; per non-zero value for `Sparse`.
    pub fn bytes(self) -> usize {
        match self {
            Self::U8 => 1,
            Self::U16 => 2,
            Self::F32 => 4,
            Self::Sparse => 8,
        }
    }
}

/// One modality as the env produces it and the encoder consumes it.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ModalitySpec {
    /// Name used in configs, parameter names and metrics (`fusion/weight_<name>`).
    pub name: String,
    /// The plugin that provides it (`rgb`, `events`, `depth`, `state`).
    pub kind: String,
    /// One frame.
    pub frame: FrameShape,
    /// How many consecutive frames an observation stacks.
    pub stack: usize,
    /// How frames are stored in replay.
    pub storage: FrameStorage,
    /// Settings of the modality that the env must honour when it renders the frame (the event
    /// camera's `representation`, the depth camera's `encoding`, ...); empty for most.
    /// (Always serialised: replay snapshots use bincode, which cannot skip fields.)
    #[serde(default)]
    pub options: std::collections::BTreeMap<String, String>,
}

impl ModalitySpec {
    /// The observation tensor's per-sample shape `[C * stack, H, W]`; vectors are `[D * stack, 1, 1]`
    /// so that every modality travels as a rank-4 batch `[B, C, H, W]`.
    pub fn observation_shape(&self) -> [usize; 3] {
        match self.frame {
            FrameShape::Image { channels, height, width } => [channels * self.stack, height, width],
            FrameShape::Vector { dim } => [dim * self.stack, 1, 1],
        }
    }

    /// Whether frames are images.
    pub fn is_image(&self) -> bool {
        matches!(self.frame, FrameShape::Image { .. })
    }

    /// Values in one frame.
    pub fn frame_len(&self) -> usize {
        match self.frame {
            FrameShape::Image { channels, height, width } => channels * height * width,
            FrameShape::Vector { dim } => dim,
        }
    }
}

/// `modalities` with every vector length left open (`dim = 0`, "the env decides") set to `dim`.
pub fn fill_open_vector_dims(modalities: &[ModalitySpec], dim: usize) -> Vec<ModalitySpec> {
    modalities
        .iter()
        .map(|m| match m.frame {
            FrameShape::Vector { dim: 0 } => ModalitySpec { frame: FrameShape::Vector { dim }, ..m.clone() },
            _ => m.clone(),
        })
        .collect()
}

/// A continuous action space: one `[low, high]` interval per dimension.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ActionSpec {
    /// Lower bounds.
    pub low: Vec<f32>,
    /// Upper bounds.
    pub high: Vec<f32>,
}

impl ActionSpec {
    /// `dim` dimensions in `[-1, 1]`.
    pub fn symmetric(dim: usize, bound: f32) -> Self {
        Self { low: vec![-bound; dim], high: vec![bound; dim] }
    }

    /// Number of action dimensions, |A|.
    pub fn dim(&self) -> usize {
        self.low.len()
    }

    /// Map a squashed action in `[-1, 1]^|A|` to the bounds.
    pub fn scale(&self, unit: &[f32]) -> Vec<f32> {
        unit.iter()
            .zip(self.low.iter().zip(&self.high))
            .map(|(&u, (&lo, &hi))| lo + (u.clamp(-1.0, 1.0) + 1.0) * 0.5 * (hi - lo))
            .collect()
    }
}

/// Everything the agent needs to know about an environment.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EnvSpec {
    /// The env plugin's name.
    pub name: String,
    /// The modalities it renders, in config order.
    pub modalities: Vec<ModalitySpec>,
    /// Its action space.
    pub action: ActionSpec,
    /// The condition names it accepts (weathers, task variants).
    pub conditions: Vec<String>,
    /// Steps before truncation.
    pub episode_length: usize,
}

/// What an encoder gives each modality: its feature map and its latent f^{M_i}.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct EncodedSpec {
    /// The modality's name.
    pub name: String,
    /// The trunk's output map `[C, h, w]` (vectors: `[D, 1, 1]`).
    pub map: [usize; 3],
    /// The latent width (50 in the paper).
    pub latent: usize,
}

/// What a value estimator reads: f^g, each f^{M_i} and the action.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct ValueSpec {
    /// Width of the global latent f^g.
    pub global: usize,
    /// Each modality's latent (name and width), in config order.
    pub locals: Vec<(String, usize)>,
    /// |A|.
    pub action: usize,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn observation_shapes_stack_channels() {
        let rgb = ModalitySpec {
            name: "rgb".into(),
            kind: "rgb".into(),
            frame: FrameShape::Image { channels: 3, height: 128, width: 128 },
            stack: 3,
            storage: FrameStorage::U8,
            options: Default::default(),
        };
        assert_eq!(rgb.observation_shape(), [9, 128, 128]);
        let state = ModalitySpec { frame: FrameShape::Vector { dim: 3 }, stack: 1, ..rgb };
        assert_eq!(state.observation_shape(), [3, 1, 1]);
    }

    #[test]
    fn action_scaling_hits_the_bounds() {
        let a = ActionSpec { low: vec![-2.0, 0.0], high: vec![2.0, 1.0] };
        assert_eq!(a.scale(&[-1.0, 1.0]), vec![-2.0, 1.0]);
        assert_eq!(a.scale(&[0.0, 0.0]), vec![0.0, 0.5]);
        assert_eq!(a.scale(&[5.0, -5.0]), vec![2.0, 0.0]);
    }
}
