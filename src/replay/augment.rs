//! Image augmentation of sampled batches: DrQ / SVEA's random shift (replicate-pad every image
//! by `pad` pixels, crop back to size at a random offset), applied inside updates to the
//! observations and, independently drawn, to the next observations, never when acting or
//! evaluating. One offset per sample is shared by all of its image modalities, so RGB, events and
//! depth stay aligned; vector modalities are untouched.
//!
//! Shapes: each image modality's batch `[B, C * k, H, W]` row-major, in place.

use super::Batch;
use crate::plugin::{FrameShape, ModalitySpec};
use rand::Rng;
use serde::{Deserialize, Serialize};

/// `[sac.augment] kind`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AugmentKind {
    /// No augmentation (the released code's; the default).
    #[default]
    None,
    /// Random shift by up to `pad` pixels in each direction (DrQ, SVEA).
    RandomShift,
}

/// `[sac.augment]`: augmentation of update batches.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AugmentConfig {
    /// `none` (default) or `random-shift`.
    pub kind: AugmentKind,
    /// Replicate padding of the random shift, in pixels (4, DrQ's value at 84 px).
    pub pad: usize,
}

impl Default for AugmentConfig {
    fn default() -> Self {
        Self { kind: AugmentKind::None, pad: 4 }
    }
}

impl AugmentConfig {
    /// Whether this is the default (no augmentation): then `[sac.augment]` is not written into
    /// resolved configs, so configs from before it existed keep their hash.
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }

    /// Reject a pad of more than 16 pixels.
    pub fn validate(&self) -> Result<(), (String, String)> {
        if self.pad > 16 {
            return Err(("augment.pad".into(), format!("must be at most 16 pixels, got {}", self.pad)));
        }
        Ok(())
    }
}

/// Shift every image modality of `batch` (observations, then next observations, each with its
/// own offsets) per `cfg`; `specs` are the batch's modalities in order. Draws `2 x 2 x B`
/// offsets from `rng` when augmenting, none otherwise.
pub fn augment(batch: &mut Batch, specs: &[ModalitySpec], cfg: &AugmentConfig, rng: &mut impl Rng) {
    if cfg.kind == AugmentKind::None {
        return;
    }
    let b = batch.size;
    for stacks in [&mut batch.obs, &mut batch.next_obs] {
        let offsets: Vec<(usize, usize)> =
            (0..b).map(|_| (rng.gen_range(0..=2 * cfg.pad), rng.gen_range(0..=2 * cfg.pad))).collect();
        for (spec, values) in specs.iter().zip(stacks.iter_mut()) {
            if let FrameShape::Image { .. } = spec.frame {
                let [c, h, w] = spec.observation_shape();
                random_shift(values, (b, c, h, w), cfg.pad, &offsets);
            }
        }
    }
}

/// Shift `values` (`[B, C, H, W]`) in place: sample `i`'s pixel `(y, x)` becomes the padded
/// image's `(y + dy_i, x + dx_i)`, i.e. the original's `(clamp(y + dy_i - pad), clamp(x + dx_i -
/// pad))`; `offsets[i] = (dx_i, dy_i)` in `0..=2 pad`. A zero pad (or offsets `(pad, pad)`) is
/// the identity.
pub fn random_shift(
    values: &mut [f32],
    (b, c, h, w): (usize, usize, usize, usize),
    pad: usize,
    offsets: &[(usize, usize)],
) {
    let plane = h * w;
    let mut src = vec![0.0f32; plane];
    for (i, &(dx, dy)) in offsets.iter().enumerate().take(b) {
        if dx == pad && dy == pad {
            continue;
        }
        let column = |x: usize| (x + dx).saturating_sub(pad).min(w - 1);
        for k in 0..c {
            let start = (i * c + k) * plane;
            let dst = &mut values[start..start + plane];
            src.copy_from_slice(dst);
            for y in 0..h {
                let sy = (y + dy).saturating_sub(pad).min(h - 1);
                let (from, to) = (&src[sy * w..(sy + 1) * w], &mut dst[y * w..(y + 1) * w]);
                for (x, out) in to.iter_mut().enumerate() {
                    *out = from[column(x)];
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_shift_moves_pixels_and_replicates_the_border() {
        // One sample, one 3 x 3 channel holding 0..9; pad 1, offset (dx, dy) = (2, 0): the
        // image moves one pixel left (x + 1) and one pixel down (y - 1, the top row repeated).
        let mut v: Vec<f32> = (0..9).map(|x| x as f32).collect();
        random_shift(&mut v, (1, 1, 3, 3), 1, &[(2, 0)]);
        assert_eq!(v, vec![1.0, 2.0, 2.0, 1.0, 2.0, 2.0, 4.0, 5.0, 5.0]);
        // The centre offset and a zero pad are the identity.
        let orig: Vec<f32> = (0..9).map(|x| x as f32).collect();
        let mut same = orig.clone();
        random_shift(&mut same, (1, 1, 3, 3), 1, &[(1, 1)]);
        assert_eq!(same, orig);
        random_shift(&mut same, (1, 1, 3, 3), 0, &[(0, 0)]);
        assert_eq!(same, orig);
    }
}
