//! What a modality's frame looks like to a person: RGB as is, events as red = positive / blue =
//! negative summed over the voxel bins (on white where nothing fired), depth as grey by the
//! modality's own encoding (CARLA's log, or linear to `max_range`); several side by side, and
//! an episode as a looping GIF. `mmrl render`, the recordings and the Python package's
//! `render()` all draw with these.

use crate::sensor_config::{DepthEncoding, DepthOptions, EventOptions, EventRepresentation};
use crate::sensors::log_depth;
use crate::{FrameShape, ModalitySpec};

/// An image ready to write: `width x height` RGB bytes, row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct Picture {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// `3 * width * height` bytes.
    pub rgb: Vec<u8>,
}

/// An RGB value as a byte: rounded half away from zero and clamped to 0..=255 (NaN: 0), exactly
/// `v.round().clamp(0.0, 255.0) as u8` (as replay's `U8` storage keeps it), without the libm
/// call `round` compiles to (a truncation and a compare instead).
#[inline]
pub fn rgb_byte(v: f32) -> u8 {
    let x = v.clamp(0.0, 255.0);
    let whole = x as u8;
    if x - f32::from(whole) >= 0.5 { whole + 1 } else { whole }
}

/// Turn one frame of an image modality into a picture.
pub fn picture(spec: &ModalitySpec, frame: &[f32]) -> Option<Picture> {
    let FrameShape::Image { channels, height, width } = spec.frame else { return None };
    let n = width * height;
    let mut rgb = vec![0u8; 3 * n];
    match spec.kind.as_str() {
        "rgb" => {
            for p in 0..n {
                for k in 0..3 {
                    rgb[3 * p + k] = rgb_byte(frame[k * n + p]);
                }
            }
        }
        "events" => {
            let polarity = EventOptions::of(spec).representation == EventRepresentation::Polarity;
            for p in 0..n {
                let (pos, neg) = if polarity {
                    (frame[p], frame[n + p])
                } else {
                    let s: f32 = (0..channels).map(|b| frame[b * n + p]).sum();
                    (s.max(0.0), (-s).max(0.0))
                };
                let (r, b) = ((pos * 255.0).min(255.0) as u8, (neg * 255.0).min(255.0) as u8);
                let bg = if r == 0 && b == 0 { 255 } else { 0 };
                rgb[3 * p] = if r > 0 { 255 } else { bg };
                rgb[3 * p + 1] = if r > 0 || b > 0 { 255 - r.max(b) } else { bg };
                rgb[3 * p + 2] = if b > 0 { 255 } else { bg };
            }
        }
        "depth" => {
            let DepthOptions { encoding, max_range } = DepthOptions::of(spec);
            let linear = encoding == DepthEncoding::Linear;
            for p in 0..n {
                let grey = if linear { (frame[p] / max_range).clamp(0.0, 1.0) } else { log_depth(frame[p]) };
                let v = (grey * 255.0).round() as u8;
                rgb[3 * p..3 * p + 3].copy_from_slice(&[v, v, v]);
            }
        }
        _ => {
            for p in 0..n {
                let v = (frame[p].clamp(0.0, 1.0) * 255.0) as u8;
                rgb[3 * p..3 * p + 3].copy_from_slice(&[v, v, v]);
            }
        }
    }
    Some(Picture { width, height, rgb })
}

/// The pictures side by side (same height), as one picture.
pub fn side_by_side(pics: &[Picture]) -> Picture {
    let height = pics.iter().map(|p| p.height).max().unwrap_or(0);
    let width: usize = pics.iter().map(|p| p.width).sum();
    let mut rgb = vec![255u8; 3 * width * height];
    let mut x0 = 0;
    for p in pics {
        for y in 0..p.height {
            let dst = 3 * (y * width + x0);
            rgb[dst..dst + 3 * p.width].copy_from_slice(&p.rgb[3 * y * p.width..3 * (y + 1) * p.width]);
        }
        x0 += p.width;
    }
    Picture { width, height, rgb }
}

/// Encode `frames` (all the same size) as a looping GIF at `delay_cs` hundredths of a second
/// per frame.
pub fn encode_gif(frames: &[Picture], delay_cs: u16) -> Result<Vec<u8>, String> {
    let first = frames.first().ok_or("no frames")?;
    let w = u16::try_from(first.width).map_err(|e| e.to_string())?;
    let h = u16::try_from(first.height).map_err(|e| e.to_string())?;
    let mut out = Vec::new();
    {
        let mut enc = gif::Encoder::new(&mut out, w, h, &[]).map_err(|e| e.to_string())?;
        enc.set_repeat(gif::Repeat::Infinite).map_err(|e| e.to_string())?;
        for f in frames {
            let mut frame = gif::Frame::from_rgb_speed(w, h, &f.rgb, 10);
            frame.delay = delay_cs;
            enc.write_frame(&frame).map_err(|e| e.to_string())?;
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::rgb_byte;

    #[test]
    fn rgb_byte_equals_round_then_clamp_everywhere_it_can_differ() {
        let mut values = vec![f32::NAN, f32::INFINITY, f32::NEG_INFINITY, -0.0, f32::MIN_POSITIVE, 1e9, -1e9];
        // Every half-integer and its float neighbours, and a fine grid over the range and beyond.
        for k in -2..=258 {
            let half = k as f32 + 0.5;
            values.extend([half, half.next_down(), half.next_up(), k as f32, (k as f32).next_down()]);
        }
        values.extend((0..2_700_000).map(|i| -5.0 + i as f32 * 1e-4));
        for v in values {
            assert_eq!(rgb_byte(v), v.round().clamp(0.0, 255.0) as u8, "{v:e}");
        }
    }
}
