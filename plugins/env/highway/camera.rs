//! The RGB camera of supplement Table A2, applied to the renderer's HDR radiance: motion blur
//! (a fraction of the shutter interval, capped in % of the width, skipped for tiny objects),
//! depth-of-field blur, image-based lens flare and bloom from bright sources, histogram auto
//! exposure (Unreal's 80-98.3 % luminance window, clamped to [min, max] brightness in EV100,
//! adapting at speed-up / speed-down f-stops per second), a filmic tonemap (ACES fit), gamma,
//! sensor noise (read + shot, in grey levels) and 8-bit output.
//!
//! Shapes: in, the renderer's `height x width` buffers; out, `[3, height, width]` values in
//! 0..=255 and the noise-free grey image `[height, width]` that CARLA's DVS reads.

use super::fast_math::{fast_log2, round_positive};
use super::render::{Renderer, Surface};
use crate::plugin::InvalidConfig;
use crate::plugin::error::in_ranges;
use serde::{Deserialize, Serialize};

/// Camera settings (`[env.camera]`); defaults from Table A2 and the authors' code.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraConfig {
    /// Horizontal field of view (deg).
    pub fov: f32,
    /// Mount ahead of the ego's centre (m).
    pub mount_forward: f32,
    /// Mount height (m).
    pub mount_height: f32,
    /// Auto-exposure adaptation dark -> bright (f-stops per second).
    pub exposure_speed_up: f32,
    /// Auto-exposure adaptation bright -> dark (f-stops per second).
    pub exposure_speed_down: f32,
    /// Lowest scene brightness the exposure adapts to (EV100).
    pub exposure_min_bright: f32,
    /// Highest scene brightness the exposure adapts to (EV100).
    pub exposure_max_bright: f32,
    /// Exposure compensation (f-stops, positive brightens).
    pub exposure_compensation: f32,
    /// Depth-of-field blur strength (circle of confusion `2 * blur_amount / depth` pixels).
    pub blur_amount: f32,
    /// Motion-blur strength: the fraction of the shutter interval blurred; 0 turns it off.
    pub motion_blur_intensity: f32,
    /// Longest blur, in % of the image width.
    pub motion_blur_max_distortion: f32,
    /// Objects narrower than this (% of the width) get no blur.
    pub motion_blur_min_object_screen_size: f32,
    /// Lens-flare (and bloom) brightness.
    pub lens_flare_intensity: f32,
    /// 1 / exposure time (s).
    pub shutter_speed: f32,
    /// Display gamma.
    pub gamma: f32,
    /// Read noise (std, grey levels).
    pub noise_read: f32,
    /// Shot noise (std per sqrt(grey level)).
    pub noise_shot: f32,
}

impl Default for CameraConfig {
    fn default() -> Self {
        Self {
            fov: 60.0,
            mount_forward: 1.0,
            mount_height: 1.5,
            exposure_speed_up: 3.0,
            exposure_speed_down: 1.0,
            exposure_min_bright: 12.0,
            exposure_max_bright: 15.0,
            exposure_compensation: 0.0,
            blur_amount: 1.0,
            motion_blur_intensity: 1.0,
            motion_blur_max_distortion: 0.8,
            motion_blur_min_object_screen_size: 0.4,
            lens_flare_intensity: 0.2,
            shutter_speed: 100.0,
            gamma: 2.2,
            noise_read: 0.6,
            noise_shot: 0.06,
        }
    }
}

impl CameraConfig {
    /// Reject impossible settings.
    pub fn validate(&self) -> Result<(), InvalidConfig> {
        let checks = [
            ("fov", self.fov, 10.0, 170.0),
            ("mount_height", self.mount_height, 0.1, 10.0),
            ("mount_forward", self.mount_forward, -5.0, 5.0),
            ("exposure_speed_up", self.exposure_speed_up, 0.0, 100.0),
            ("exposure_speed_down", self.exposure_speed_down, 0.0, 100.0),
            ("exposure_min_bright", self.exposure_min_bright, -10.0, 25.0),
            ("exposure_max_bright", self.exposure_max_bright, -10.0, 25.0),
            ("exposure_compensation", self.exposure_compensation, -10.0, 10.0),
            ("blur_amount", self.blur_amount, 0.0, 10.0),
            ("motion_blur_intensity", self.motion_blur_intensity, 0.0, 1.0),
            ("motion_blur_max_distortion", self.motion_blur_max_distortion, 0.0, 100.0),
            ("motion_blur_min_object_screen_size", self.motion_blur_min_object_screen_size, 0.0, 100.0),
            ("lens_flare_intensity", self.lens_flare_intensity, 0.0, 10.0),
            ("shutter_speed", self.shutter_speed, 1.0, 100_000.0),
            ("gamma", self.gamma, 0.5, 5.0),
            ("noise_read", self.noise_read, 0.0, 50.0),
            ("noise_shot", self.noise_shot, 0.0, 10.0),
        ];
        in_ranges("camera", &checks)?;
        if self.exposure_min_bright > self.exposure_max_bright {
            return Err(InvalidConfig::new("camera.exposure_min_bright", "must not exceed exposure_max_bright"));
        }
        Ok(())
    }
}

/// Rec. 709 luminance.
#[inline]
pub fn luminance(c: [f32; 3]) -> f32 {
    0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2]
}

/// ACES filmic tonemap (Narkowicz's fit), display-linear in [0, 1].
#[inline]
pub fn aces(x: f32) -> f32 {
    ((x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14)).clamp(0.0, 1.0)
}

const LUT_SIZE: usize = 4096;
const HIST_BINS: usize = 128;
const HIST_LO: f32 = -12.0;
const HIST_HI: f32 = 24.0;

/// The RGB camera's state: its adapted exposure and scratch buffers.
pub struct RgbCamera {
    cfg: CameraConfig,
    ev: Option<f32>,
    gamma_lut: Vec<f32>,
    blurred: Vec<[f32; 3]>,
    scratch: Vec<[f32; 3]>,
    flare: Vec<[f32; 3]>,
    /// The exposure (EV100) the last frame used.
    pub last_ev: f32,
}

/// A xorshift64* stream for per-pixel noise.
pub struct FastRng(u64);

impl FastRng {
    /// Seeded stream (any seed).
    pub fn new(seed: u64) -> Self {
        Self(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }
    /// Next 32 random bits.
    #[inline]
    pub fn next_u32(&mut self) -> u32 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 32) as u32
    }
    /// Uniform in [0, 1).
    #[inline]
    pub fn uniform(&mut self) -> f32 {
        (self.next_u32() >> 8) as f32 / (1u32 << 24) as f32
    }
    /// Approximately standard normal (Irwin-Hall sum of four uniform bytes).
    #[inline]
    pub fn normal(&mut self) -> f32 {
        let r = self.next_u32();
        let s = (r & 255) + ((r >> 8) & 255) + ((r >> 16) & 255) + (r >> 24);
        (s as f32 - 510.0) / 147.8
    }
}

impl RgbCamera {
    /// A camera with `cfg`; exposure adapts from the first frame.
    pub fn new(cfg: &CameraConfig) -> Self {
        let gamma_lut =
            (0..LUT_SIZE).map(|i| 255.0 * (i as f32 / (LUT_SIZE - 1) as f32).powf(1.0 / cfg.gamma)).collect();
        Self {
            cfg: cfg.clone(),
            ev: None,
            gamma_lut,
            blurred: Vec::new(),
            scratch: Vec::new(),
            flare: Vec::new(),
            last_ev: 0.0,
        }
    }

    /// Forget the adapted exposure (a new episode).
    pub fn reset(&mut self) {
        self.ev = None;
    }

    /// Develop the renderer's frame: `dt` seconds since the last frame (exposure adaptation;
    /// `adapt = false` keeps it, for DVS sub-frames), noise from `noise_seed`. Writes `rgb`
    /// (`[3, H, W]`, 0..=255, when given) and `grey` (`[H, W]`, the noise-free 8-bit luma).
    pub fn develop(
        &mut self,
        r: &Renderer,
        dt: f32,
        adapt: bool,
        noise_seed: u64,
        rgb: Option<&mut [f32]>,
        grey: &mut [f32],
    ) {
        let (w, h) = (r.width, r.height);
        let n = w * h;
        self.motion_and_focus_blur(r);
        // Auto exposure on the blurred HDR image.
        let target = self.exposure_target();
        let ev = match self.ev {
            None => target,
            Some(ev) if !adapt => ev,
            Some(ev) if target > ev => (ev + self.cfg.exposure_speed_up * dt).min(target),
            Some(ev) => (ev - self.cfg.exposure_speed_down * dt).max(target),
        };
        self.ev = Some(ev);
        self.last_ev = ev;
        let scale = 0.18 / (2f32.powf(ev) / 8.0);
        self.lens_flare(w, h, scale);
        let mut rng = FastRng::new(noise_seed);
        let mut rgb = rgb;
        let last = (LUT_SIZE - 1) as f32;
        let has_flare = !self.flare.is_empty();
        // Noise std per clean grey level (levels are whole numbers 0..=255).
        let sigma: Vec<f32> = (0..256).map(|v| self.cfg.noise_read + self.cfg.noise_shot * (v as f32).sqrt()).collect();
        for p in 0..n {
            let flare = if has_flare { self.flare_at(w, h, p % w, p / w) } else { [0.0; 3] };
            let mut clean = [0.0f32; 3];
            for k in 0..3 {
                let x = aces(self.blurred[p][k] * scale + flare[k]);
                clean[k] = round_positive(self.gamma_lut[(x * last) as usize]);
            }
            grey[p] = 0.2989 * clean[0] + 0.587 * clean[1] + 0.114 * clean[2];
            if let Some(out) = rgb.as_deref_mut() {
                for (k, &v) in clean.iter().enumerate() {
                    let sigma = sigma[v as usize];
                    let noisy = if sigma > 0.0 { v + sigma * rng.normal() } else { v };
                    out[k * n + p] = round_positive(noisy.clamp(0.0, 255.0));
                }
            }
        }
    }

    fn motion_and_focus_blur(&mut self, r: &Renderer) {
        let (w, h) = (r.width, r.height);
        let cfg = &self.cfg;
        self.blurred.clear();
        self.blurred.extend_from_slice(&r.radiance);
        let fraction = cfg.motion_blur_intensity * (1.0 / cfg.shutter_speed) / 0.05;
        let cap = cfg.motion_blur_max_distortion / 100.0 * w as f32;
        let min_size = cfg.motion_blur_min_object_screen_size / 100.0;
        let tan_x = (cfg.fov.to_radians() * 0.5).tan();
        let sample = |x: f32, y: f32| -> [f32; 3] {
            let x = x.clamp(0.0, (w - 1) as f32);
            let y = y.clamp(0.0, (h - 1) as f32);
            let (x0, y0) = (x as usize, y as usize);
            let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
            let (fx, fy) = (x - x0 as f32, y - y0 as f32);
            let (a, b, c, d) =
                (r.radiance[y0 * w + x0], r.radiance[y0 * w + x1], r.radiance[y1 * w + x0], r.radiance[y1 * w + x1]);
            let mut o = [0.0; 3];
            for k in 0..3 {
                o[k] = (a[k] * (1.0 - fx) + b[k] * fx) * (1.0 - fy) + (c[k] * (1.0 - fx) + d[k] * fx) * fy;
            }
            o
        };
        if fraction > 0.0 && cap > 0.0 {
            for row in 0..h {
                for col in 0..w {
                    let p = row * w + col;
                    if let Surface::Car(_) = r.surfaces[p] {
                        // A car is about 1.9 m wide: its screen fraction at this depth.
                        if 1.9 / (r.depth[p] * 2.0 * tan_x) < min_size {
                            continue;
                        }
                    }
                    let [mx, my] = r.motion[p];
                    let (mut bx, mut by) = (mx * fraction, my * fraction);
                    let len = (bx * bx + by * by).sqrt();
                    if len < 0.05 {
                        continue;
                    }
                    if len > cap {
                        (bx, by) = (bx * cap / len, by * cap / len);
                    }
                    // Midpoint rule over the blur segment [-b, 0] (at most ~1 px at Table A2's cap).
                    self.blurred[p] = sample(col as f32 - 0.5 * bx, row as f32 - 0.5 * by);
                }
            }
        }
        if cfg.blur_amount > 0.0 {
            // 3x3 box blur, separable, blended in by the circle of confusion 2 * blur_amount / depth (px).
            self.scratch.clear();
            self.scratch.resize(w * h, [0.0; 3]);
            for row in 0..h {
                let line = &self.blurred[row * w..(row + 1) * w];
                let out = &mut self.scratch[row * w..(row + 1) * w];
                for col in 0..w {
                    let (a, b, c) = (line[col.saturating_sub(1)], line[col], line[(col + 1).min(w - 1)]);
                    out[col] = [a[0] + b[0] + c[0], a[1] + b[1] + c[1], a[2] + b[2] + c[2]];
                }
            }
            for row in 0..h {
                let (up, down) = (row.saturating_sub(1), (row + 1).min(h - 1));
                for col in 0..w {
                    let p = row * w + col;
                    let wgt = (2.0 * cfg.blur_amount / r.depth[p]).min(1.0);
                    if wgt < 0.05 {
                        continue;
                    }
                    let (a, b, c) = (self.scratch[up * w + col], self.scratch[p], self.scratch[down * w + col]);
                    let px = &mut self.blurred[p];
                    for k in 0..3 {
                        px[k] = px[k] * (1.0 - wgt) + (a[k] + b[k] + c[k]) / 9.0 * wgt;
                    }
                }
            }
        }
    }

    fn exposure_target(&self) -> f32 {
        let mut hist = [0u32; HIST_BINS];
        let mut total = 0u32;
        let bin_of = |ev: f32| (((ev - HIST_LO) / (HIST_HI - HIST_LO) * HIST_BINS as f32) as usize).min(HIST_BINS - 1);
        for c in self.blurred.iter().step_by(2) {
            let y = luminance(*c).max(1e-6);
            hist[bin_of(fast_log2(8.0 * y).max(HIST_LO))] += 1;
            total += 1;
        }
        let (lo, hi) = (0.8 * total as f32, 0.983 * total as f32);
        let (mut seen, mut sum, mut weight) = (0.0f32, 0.0f32, 0.0f32);
        for (b, &count) in hist.iter().enumerate() {
            let start = seen;
            seen += count as f32;
            let inside = (seen.min(hi) - start.max(lo)).max(0.0);
            if inside > 0.0 {
                let ev = HIST_LO + (b as f32 + 0.5) * (HIST_HI - HIST_LO) / HIST_BINS as f32;
                sum += ev * inside;
                weight += inside;
            }
        }
        let mean = if weight > 0.0 { sum / weight } else { self.cfg.exposure_min_bright };
        (mean - self.cfg.exposure_compensation).clamp(self.cfg.exposure_min_bright, self.cfg.exposure_max_bright)
    }

    fn lens_flare(&mut self, w: usize, h: usize, scale: f32) {
        let (fw, fh) = (w.div_ceil(4), h.div_ceil(4));
        self.flare.clear();
        if self.cfg.lens_flare_intensity <= 0.0 {
            return;
        }
        let mut bright = vec![[0.0f32; 3]; fw * fh];
        let mut any = false;
        for row in 0..h {
            for col in 0..w {
                let c = self.blurred[row * w + col];
                let y = luminance(c) * scale;
                if y > 1.0 {
                    let f = ((y - 1.0).min(1000.0) / y) * scale / 16.0;
                    let b = &mut bright[(row / 4) * fw + col / 4];
                    for k in 0..3 {
                        b[k] += c[k] * f;
                    }
                    any = true;
                }
            }
        }
        if !any {
            return;
        }
        // Halo: a 5x5 tent blur of the bright pass; ghosts: mirrored copies through the centre.
        let mut halo = vec![[0.0f32; 3]; fw * fh];
        for y in 0..fh {
            for x in 0..fw {
                let mut acc = [0.0f32; 3];
                for yy in y.saturating_sub(2)..(y + 3).min(fh) {
                    for xx in x.saturating_sub(2)..(x + 3).min(fw) {
                        // Tent weights (3 - |dx|)(3 - |dy|): a soft, round-ish glow.
                        let wgt = ((3 - yy.abs_diff(y)) * (3 - xx.abs_diff(x))) as f32 / 81.0;
                        for k in 0..3 {
                            acc[k] += bright[yy * fw + xx][k] * wgt;
                        }
                    }
                }
                halo[y * fw + x] = acc;
            }
        }
        let ghosts: [(f32, [f32; 3]); 4] =
            [(-1.0, [0.9, 0.7, 0.5]), (-0.5, [0.5, 0.8, 1.0]), (0.35, [1.0, 0.6, 0.9]), (-1.6, [0.6, 1.0, 0.7])];
        self.flare = vec![[0.0f32; 3]; fw * fh];
        let (cx, cy) = (fw as f32 * 0.5, fh as f32 * 0.5);
        for y in 0..fh {
            for x in 0..fw {
                let mut acc = halo[y * fw + x].map(|v| v * 2.0);
                for (s, tint) in ghosts {
                    let gx = cx + s * (x as f32 + 0.5 - cx);
                    let gy = cy + s * (y as f32 + 0.5 - cy);
                    if gx >= 0.0 && gy >= 0.0 && (gx as usize) < fw && (gy as usize) < fh {
                        let b = halo[gy as usize * fw + gx as usize];
                        for k in 0..3 {
                            acc[k] += b[k] * tint[k];
                        }
                    }
                }
                self.flare[y * fw + x] = acc.map(|v| v * self.cfg.lens_flare_intensity);
            }
        }
    }

    /// The flare at full-resolution pixel `(col, row)`, bilinearly upsampled from the quarter-res map.
    #[inline]
    fn flare_at(&self, w: usize, h: usize, col: usize, row: usize) -> [f32; 3] {
        let (fw, fh) = (w.div_ceil(4), h.div_ceil(4));
        let x = ((col as f32 + 0.5) / 4.0 - 0.5).clamp(0.0, (fw - 1) as f32);
        let y = ((row as f32 + 0.5) / 4.0 - 0.5).clamp(0.0, (fh - 1) as f32);
        let (x0, y0) = (x as usize, y as usize);
        let (x1, y1) = ((x0 + 1).min(fw - 1), (y0 + 1).min(fh - 1));
        let (fx, fy) = (x - x0 as f32, y - y0 as f32);
        let f = &self.flare;
        let (a, b, c, d) = (f[y0 * fw + x0], f[y0 * fw + x1], f[y1 * fw + x0], f[y1 * fw + x1]);
        let mut o = [0.0; 3];
        for k in 0..3 {
            o[k] = (a[k] * (1.0 - fx) + b[k] * fx) * (1.0 - fy) + (c[k] * (1.0 - fx) + d[k] * fx) * fy;
        }
        o
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tonemap_is_monotone_and_saturates() {
        let mut prev = -1.0;
        for i in 0..100 {
            let v = aces(i as f32 * 0.2);
            assert!(v >= prev);
            prev = v;
        }
        assert_eq!(aces(1e6), 1.0);
        assert_eq!(aces(0.0), 0.0);
    }

    #[test]
    fn fast_normal_has_unit_variance() {
        let mut rng = FastRng::new(7);
        let xs: Vec<f32> = (0..20_000).map(|_| rng.normal()).collect();
        let mean = xs.iter().sum::<f32>() / xs.len() as f32;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f32>() / xs.len() as f32;
        assert!(mean.abs() < 0.03 && (var - 1.0).abs() < 0.05, "{mean} {var}");
    }
}
