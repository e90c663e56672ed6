//! The RGB camera of supplement Table A2, applied to the renderer's HDR radiance: motion blur
//! (a fraction of the shutter interval, capped in % of the width, skipped for tiny objects),
//! optional depth blur (off, as CARLA's zero `blur_radius`), histogram auto exposure (Unreal's
//! 80-98.3 % luminance window over CARLA's metering range 1..12 EV100, clamped to [min, max]
//! brightness, adapting at speed-up / speed-down f-stops per second), Unreal's
//! sum-of-Gaussians bloom, an image-based lens flare from bright sources, a filmic tonemap (ACES
//! fit), gamma, opt-in sensor noise (read + shot, in grey levels; CARLA has none) and 8-bit
//! output.
//!
//! Shapes: in, the renderer's `height x width` buffers; out, `[3, height, width]` values in
//! 0..=255 and the noise-free grey image `[height, width]` that CARLA's DVS reads.

use super::bloom::Bloom;
use super::fast_math::{fast_log2, round_positive, wide_kernel};
use super::render::Renderer;
use mmrl_env::InvalidConfig;
use mmrl_env::error::in_ranges;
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
    /// Tilt of the optical axis below the horizon (deg; 0, level, as CARLA's default
    /// `Rotation` and the released code's camera; negative tilts up). Its magnitude plus half the
    /// vertical field of view must stay under 85 deg, so that every ray still travels forward.
    /// A pitched camera's depth is the distance along the level forward axis.
    pub pitch: f32,
    /// Auto-exposure adaptation dark -> bright (f-stops per second).
    pub exposure_speed_up: f32,
    /// Auto-exposure adaptation bright -> dark (f-stops per second).
    pub exposure_speed_down: f32,
    /// Lowest scene brightness the exposure adapts to (EV100). 12: the released code's value
    /// (CARLA 0.9.13's blueprint default is 10).
    pub exposure_min_bright: f32,
    /// Highest scene brightness the exposure adapts to (EV100). 15: the released code's value
    /// (CARLA 0.9.13's blueprint default is 12).
    pub exposure_max_bright: f32,
    /// Low end of the metering histogram (EV100 of mmrl's physical radiance, cd/m^2): darker
    /// pixels count in its first bin. -12: mmrl's choice, spanning every radiance the renderer
    /// makes. CARLA 0.9.13 sets `HistogramLogMin = 1` (SceneCaptureSensor.cpp), but on Unreal's
    /// scene scale, not on physical luminance: here it would put every daylit pixel in the top
    /// bin and overexpose noon by about 3 EV (docs/guides/fidelity.md). `1.0` selects it.
    pub histogram_log_min: f32,
    /// High end of the metering histogram (EV100): brighter pixels count in its last bin. 24:
    /// mmrl's choice; CARLA 0.9.13's `HistogramLogMax` is 12 (`12.0` selects it).
    pub histogram_log_max: f32,
    /// Exposure compensation (f-stops, positive brightens).
    pub exposure_compensation: f32,
    /// Depth-blur strength (Table A2: 1.0; CARLA's `blur_amount`, Unreal's DepthBlurAmount).
    pub blur_amount: f32,
    /// Depth-blur radius (CARLA's `blur_radius`, default 0: no depth blur, as in CARLA, whose
    /// cinematic depth of field at f/1.4 focused at 10 m blurs under 0.2 px at 128 px). Above 0,
    /// mmrl's approximation: a 3x3 box blend with circle of confusion
    /// `blur_radius * blur_amount / depth` px (2 reproduces mmrl's earlier default).
    pub blur_radius: f32,
    /// Motion-blur strength: the fraction of the shutter interval blurred; 0 turns it off.
    pub motion_blur_intensity: f32,
    /// Longest blur, in % of the image width.
    pub motion_blur_max_distortion: f32,
    /// Objects narrower than this (% of the width) get no blur.
    pub motion_blur_min_object_screen_size: f32,
    /// Lens-flare brightness (Table A2: 0.2; CARLA's default 0.1). The flare itself (a halo
    /// and four ghosts of the bright pass) is mmrl's own stand-in for Unreal's image-based flare.
    pub lens_flare_intensity: f32,
    /// Bloom brightness (CARLA 0.9.13's default 0.675, threshold -1: every pixel blooms),
    /// Unreal's sum-of-Gaussians bloom ([`super::bloom`]); 0 turns it off.
    pub bloom_intensity: f32,
    /// 1 / exposure time (s).
    pub shutter_speed: f32,
    /// Display gamma.
    pub gamma: f32,
    /// Read noise (std, grey levels). 0: CARLA's RGB camera has none; opt-in (mmrl's sensor
    /// model; 0.6 was mmrl's earlier default).
    pub noise_read: f32,
    /// Shot noise (std per sqrt(grey level)). 0, opt-in (0.06 was mmrl's earlier default).
    pub noise_shot: f32,
}

impl Default for CameraConfig {
    fn default() -> Self {
        Self {
            fov: 60.0,
            mount_forward: 1.0,
            mount_height: 1.5,
            pitch: 0.0,
            exposure_speed_up: 3.0,
            exposure_speed_down: 1.0,
            exposure_min_bright: 12.0,
            exposure_max_bright: 15.0,
            histogram_log_min: -12.0,
            histogram_log_max: 24.0,
            exposure_compensation: 0.0,
            blur_amount: 1.0,
            blur_radius: 0.0,
            motion_blur_intensity: 1.0,
            motion_blur_max_distortion: 0.8,
            motion_blur_min_object_screen_size: 0.4,
            lens_flare_intensity: 0.2,
            bloom_intensity: 0.675,
            shutter_speed: 100.0,
            gamma: 2.2,
            noise_read: 0.0,
            noise_shot: 0.0,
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
            ("pitch", self.pitch, -60.0, 60.0),
            ("exposure_speed_up", self.exposure_speed_up, 0.0, 100.0),
            ("exposure_speed_down", self.exposure_speed_down, 0.0, 100.0),
            ("exposure_min_bright", self.exposure_min_bright, -10.0, 25.0),
            ("exposure_max_bright", self.exposure_max_bright, -10.0, 25.0),
            ("histogram_log_min", self.histogram_log_min, -16.0, 32.0),
            ("histogram_log_max", self.histogram_log_max, -16.0, 32.0),
            ("exposure_compensation", self.exposure_compensation, -10.0, 10.0),
            ("blur_amount", self.blur_amount, 0.0, 10.0),
            ("blur_radius", self.blur_radius, 0.0, 10.0),
            ("motion_blur_intensity", self.motion_blur_intensity, 0.0, 1.0),
            ("motion_blur_max_distortion", self.motion_blur_max_distortion, 0.0, 100.0),
            ("motion_blur_min_object_screen_size", self.motion_blur_min_object_screen_size, 0.0, 100.0),
            ("lens_flare_intensity", self.lens_flare_intensity, 0.0, 10.0),
            ("bloom_intensity", self.bloom_intensity, 0.0, 10.0),
            ("shutter_speed", self.shutter_speed, 1.0, 100_000.0),
            ("gamma", self.gamma, 0.5, 5.0),
            ("noise_read", self.noise_read, 0.0, 50.0),
            ("noise_shot", self.noise_shot, 0.0, 10.0),
        ];
        in_ranges("camera", &checks)?;
        if self.exposure_min_bright > self.exposure_max_bright {
            return Err(InvalidConfig::new("camera.exposure_min_bright", "must not exceed exposure_max_bright"));
        }
        if self.histogram_log_max - self.histogram_log_min < 1.0 {
            return Err(InvalidConfig::new(
                "camera.histogram_log_max",
                format!("must exceed histogram_log_min ({}) by at least 1 EV", self.histogram_log_min),
            ));
        }
        Ok(())
    }
}

/// The most a camera may tilt, plus half its vertical field of view (deg): every ray must still
/// travel forward for the renderer's row-wise ground pass.
pub const MAX_TILT_EDGE_DEG: f32 = 85.0;

impl CameraConfig {
    /// Half the vertical field of view (deg) of a `height x width` frame.
    pub fn half_vertical_fov(&self, height: usize, width: usize) -> f32 {
        ((self.fov.to_radians() * 0.5).tan() * height as f32 / width as f32).atan().to_degrees()
    }

    /// Whether `pitch` leaves every ray of a `height x width` frame travelling forward: its
    /// magnitude plus half the vertical field of view under [`MAX_TILT_EDGE_DEG`].
    pub fn check_pitch(&self, height: usize, width: usize) -> Result<(), String> {
        let half = self.half_vertical_fov(height, width);
        if self.pitch.abs() + half < MAX_TILT_EDGE_DEG {
            Ok(())
        } else {
            Err(format!(
                "{} deg plus half the vertical field of view ({half:.1} deg at fov {} and {width}x{height}) \
                 must stay under {MAX_TILT_EDGE_DEG} deg; allowed: |pitch| < {:.1}",
                self.pitch,
                self.fov,
                MAX_TILT_EDGE_DEG - half
            ))
        }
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
    // max / min rather than clamp: a NaN becomes 0 (the tone loop relies on a value in [0, 1]).
    #[allow(clippy::manual_clamp)]
    ((x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14)).max(0.0).min(1.0)
}

/// Entries of the gamma LUT (a power of two).
const LUT_SIZE: usize = 4096;
/// Bins of the exposure histogram (a power of two).
const HIST_BINS: usize = 128;

/// The RGB camera's state: its adapted exposure and scratch buffers.
pub struct RgbCamera {
    cfg: CameraConfig,
    ev: Option<f32>,
    /// Display-linear [0, 1] in LUT_SIZE steps -> gamma-encoded grey level, rounded.
    gamma_lut: Box<[f32; LUT_SIZE]>,
    /// The renderer's radiance and its blurred version, planar `[3, H, W]`.
    source: Vec<f32>,
    blurred: Vec<f32>,
    /// The blurred radiance with bloom, planar `[3, H, W]` (swapped with `blurred`).
    bloomed: Vec<f32>,
    bloom: Bloom,
    /// Exposed HDR values and their 8-bit levels, planar `[3, H, W]`.
    exposed: Vec<f32>,
    clean: Vec<f32>,
    scratch: Vec<f32>,
    /// Every second pixel's exposure-histogram bin (scratch).
    bins: Vec<u32>,
    /// Motion-blur sample positions, `[2, H, W]` (x, then y).
    samples: Vec<f32>,
    flare: Vec<[f32; 3]>,
    /// The exposure (EV100) the last frame used.
    pub last_ev: f32,
}

/// Approximately standard normal noise for counter `index` of stream `seed`: four bytes of a
/// 32-bit integer hash (Wellons' lowbias32) summed (Irwin-Hall, std 147.8 before scaling). A pure
/// function of its inputs, so a frame's noise loop has no carried state and vectorises.
#[inline]
pub fn hashed_normal(seed: u64, index: u32) -> f32 {
    let mut x = index.wrapping_mul(0x9E37_79B9) ^ seed as u32;
    x ^= x >> 16;
    x = x.wrapping_mul(0x7FEB_352D);
    x ^= x >> 15;
    x = x.wrapping_mul(0x846C_A68B);
    x ^= x >> 16;
    x ^= (seed >> 32) as u32;
    let s = (x & 255) + ((x >> 8) & 255) + ((x >> 16) & 255) + (x >> 24);
    (s as i32 as f32 - 510.0) / 147.8
}

impl RgbCamera {
    /// A camera with `cfg`; exposure adapts from the first frame.
    pub fn new(cfg: &CameraConfig) -> Self {
        let gamma_lut = Box::new(std::array::from_fn(|i| {
            round_positive(255.0 * (i as f32 / (LUT_SIZE - 1) as f32).powf(1.0 / cfg.gamma))
        }));
        Self {
            cfg: cfg.clone(),
            ev: None,
            gamma_lut,
            source: Vec::new(),
            blurred: Vec::new(),
            bloomed: Vec::new(),
            bloom: Bloom::default(),
            exposed: Vec::new(),
            clean: Vec::new(),
            scratch: Vec::new(),
            samples: Vec::new(),
            bins: Vec::new(),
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
        if self.cfg.bloom_intensity > 0.0 {
            // Bloom on the metered HDR image (Unreal meters before bloom, adds it before tonemapping).
            self.bloomed.resize(3 * n, 0.0);
            self.bloom.apply(&self.blurred, (w, h), self.cfg.bloom_intensity, &mut self.bloomed);
            std::mem::swap(&mut self.blurred, &mut self.bloomed);
        }
        self.lens_flare(w, h, scale);
        self.clean.resize(3 * n, 0.0);
        if self.flare.is_empty() {
            tone(&self.blurred, scale, &self.gamma_lut, &mut self.clean);
        } else {
            self.exposed.resize(3 * n, 0.0);
            for p in 0..n {
                let flare = self.flare_at(w, h, p % w, p / w);
                for (k, f) in flare.into_iter().enumerate() {
                    self.exposed[k * n + p] = self.blurred[k * n + p] * scale + f;
                }
            }
            tone(&self.exposed, 1.0, &self.gamma_lut, &mut self.clean);
        }
        luma(&self.clean, grey);
        if let Some(out) = rgb {
            if self.cfg.noise_read > 0.0 || self.cfg.noise_shot > 0.0 {
                add_sensor_noise(&self.clean, self.cfg.noise_read, self.cfg.noise_shot, noise_seed, out);
            } else {
                out.copy_from_slice(&self.clean);
            }
        }
    }

    /// Motion blur, then depth-of-field blur, of the renderer's radiance into `self.blurred`.
    fn motion_and_focus_blur(&mut self, r: &Renderer) {
        let (w, h) = (r.width, r.height);
        let n = w * h;
        let cfg = &self.cfg;
        self.source.resize(3 * n, 0.0);
        self.blurred.resize(3 * n, 0.0);
        to_planes(&r.radiance, &mut self.source);
        let fraction = cfg.motion_blur_intensity * (1.0 / cfg.shutter_speed) / 0.05;
        let cap = cfg.motion_blur_max_distortion / 100.0 * w as f32;
        let min_size = cfg.motion_blur_min_object_screen_size / 100.0;
        let tan_x = (cfg.fov.to_radians() * 0.5).tan();
        if fraction > 0.0 && cap > 0.0 {
            let blur = MotionBlur { fraction, cap, small_car_depth: 1.9 / (2.0 * tan_x * min_size) };
            self.samples.resize(2 * n, 0.0);
            let (xs, ys) = self.samples.split_at_mut(n);
            blur_samples(&r.motion, &r.depth, &r.car_pixels, w, blur, xs, ys);
            for (source, out) in self.source.chunks_exact(n).zip(self.blurred.chunks_exact_mut(n)) {
                motion_blur(source, xs, ys, w, cap < 2.0, out);
            }
        } else {
            self.blurred.copy_from_slice(&self.source);
        }
        if cfg.blur_amount > 0.0 && cfg.blur_radius > 0.0 {
            // 3x3 box blur, separable, blended in by the circle of confusion
            // blur_radius * blur_amount / depth (px).
            self.scratch.resize(3 * n, 0.0);
            for (plane, sums) in self.blurred.chunks_exact(n).zip(self.scratch.chunks_exact_mut(n)) {
                row_sums_of_three(plane, w, sums);
            }
            for (plane, sums) in self.blurred.chunks_exact_mut(n).zip(self.scratch.chunks_exact(n)) {
                blend_box_by_depth(sums, &r.depth, w, 0.5 * cfg.blur_radius * cfg.blur_amount, plane);
            }
        }
    }

    fn exposure_target(&mut self) -> f32 {
        let mut hist = [0u32; HIST_BINS];
        let (ev_lo, ev_hi) = (self.cfg.histogram_log_min, self.cfg.histogram_log_max);
        exposure_bins(&self.blurred, (ev_lo, ev_hi), &mut self.bins);
        for &b in &self.bins {
            hist[b as usize & (HIST_BINS - 1)] += 1;
        }
        let total = self.bins.len() as u32;
        let (lo, hi) = (0.8 * total as f32, 0.983 * total as f32);
        let (mut seen, mut sum, mut weight) = (0.0f32, 0.0f32, 0.0f32);
        for (b, &count) in hist.iter().enumerate() {
            let start = seen;
            seen += count as f32;
            let inside = (seen.min(hi) - start.max(lo)).max(0.0);
            if inside > 0.0 {
                let ev = ev_lo + (b as f32 + 0.5) * (ev_hi - ev_lo) / HIST_BINS as f32;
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
                let c = self.pixel(row * w + col);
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

    /// Blurred radiance of pixel `p`.
    #[inline]
    fn pixel(&self, p: usize) -> [f32; 3] {
        rgb_planes(&self.blurred).map(|plane| plane[p])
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

/// Motion-blur settings in pixels.
#[derive(Clone, Copy, Debug)]
struct MotionBlur {
    /// Fraction of a frame's screen motion blurred (the shutter's share of the frame time).
    fraction: f32,
    /// Longest blur (px).
    cap: f32,
    /// Depth (m) beyond which a car is narrower than the minimum object size: no blur there.
    small_car_depth: f32,
}

impl MotionBlur {
    /// Where pixel `(col, row)` samples (clamped to `[0, x_max] x [0, y_max]`): the midpoint of
    /// its blur segment `[-b, 0]`, `b` = `motion` times `fraction` capped at `cap`; pixels moving
    /// under 0.05 px and cars at a `depth` beyond `small_car_depth` sample themselves.
    #[inline(always)]
    fn sample_at(
        self,
        (col, row): (usize, usize),
        motion: [f32; 2],
        depth: f32,
        car: bool,
        (x_max, y_max): (f32, f32),
    ) -> (f32, f32) {
        let (mut bx, mut by) = (motion[0] * self.fraction, motion[1] * self.fraction);
        let len = (bx * bx + by * by).sqrt();
        if len > self.cap {
            (bx, by) = (bx * self.cap / len, by * self.cap / len);
        }
        let still = (len < 0.05) | (car & (depth > self.small_car_depth));
        let (bx, by) = if still { (0.0, 0.0) } else { (bx, by) };
        ((col as i32 as f32 - 0.5 * bx).max(0.0).min(x_max), (row as i32 as f32 - 0.5 * by).max(0.0).min(y_max))
    }
}

/// Bilinear sample of `plane` (rows of `width`) at `(x, y)`, inside the image.
#[inline(always)]
fn bilinear(plane: &[f32], width: usize, x: f32, y: f32) -> f32 {
    let height = plane.len() / width;
    let (x0, y0) = (x as usize, y as usize);
    let (x1, y1) = ((x0 + 1).min(width - 1), (y0 + 1).min(height - 1));
    let (fx, fy) = (x - x0 as f32, y - y0 as f32);
    let (a, b, c, d) = (plane[y0 * width + x0], plane[y0 * width + x1], plane[y1 * width + x0], plane[y1 * width + x1]);
    (a * (1.0 - fx) + b * fx) * (1.0 - fy) + (c * (1.0 - fx) + d * fx) * fy
}

/// Weights of the three taps `[-1, 0, +1]` around pixel `at` that a bilinear sample at `x`
/// (within one pixel of `at`) puts on them: the same products as [`bilinear`]'s, zeros elsewhere.
#[inline(always)]
fn tap_weights(x: f32, at: usize) -> [f32; 3] {
    // SAFETY: x is clamped to the image (non-negative, far below 2^31).
    let x0 = unsafe { x.to_int_unchecked::<i32>() } as f32;
    let f = x - x0;
    if x0 < at as i32 as f32 { [1.0 - f, f, 0.0] } else { [0.0, 1.0 - f, f] }
}

wide_kernel! {
    /// Where each pixel's motion-blur sample lies ([`MotionBlur::sample_at`]), into `xs`, `ys`
    /// (`[H, W]`).
    fn blur_samples(motion: &[[f32; 2]], depth: &[f32], car: &[bool], width: usize, blur: MotionBlur, xs: &mut [f32], ys: &mut [f32]) {
        let height = motion.len() / width;
        let (x_max, y_max) = ((width - 1) as f32, (height - 1) as f32);
        for row in 0..height {
            let span = row * width..(row + 1) * width;
            let (motion, depth, car) = (&motion[span.clone()], &depth[span.clone()], &car[span.clone()]);
            let (xs, ys) = (&mut xs[span.clone()], &mut ys[span]);
            for col in 0..width {
                (xs[col], ys[col]) = blur.sample_at((col, row), motion[col], depth[col], car[col], (x_max, y_max));
            }
        }
    }
}

wide_kernel! {
    /// Motion blur of one plane (`[H, W]`, rows of `width`) into `out`: the bilinear sample at
    /// `(xs, ys)` per pixel. Where every sample lies within one pixel of its own (`near`: blurs
    /// under two pixels; Table A2's cap is 0.8 % of the width, ~1 px) the inside of the image is
    /// a 3x3 stencil with per-pixel weights over contiguous loads; the border, and all pixels
    /// otherwise, take the sample directly. Both give the bilinear value bit for bit.
    fn motion_blur(plane: &[f32], xs: &[f32], ys: &[f32], width: usize, near: bool, out: &mut [f32]) {
        let height = plane.len() / width;
        let stencil = near && width >= 3 && height >= 3;
        for row in 0..height {
            let line = row * width;
            let inner = stencil && row > 0 && row < height - 1;
            let direct = |out: &mut [f32], col: usize| {
                out[line + col] = bilinear(plane, width, xs[line + col], ys[line + col]);
            };
            if !inner {
                (0..width).for_each(|col| direct(out, col));
                continue;
            }
            direct(out, 0);
            direct(out, width - 1);
            let (above, here, below) = (&plane[line - width..line], &plane[line..line + width], &plane[line + width..line + 2 * width]);
            let (xs, ys, out) = (&xs[line..line + width], &ys[line..line + width], &mut out[line..line + width]);
            for col in 1..width - 1 {
                let (wx, wy) = (tap_weights(xs[col], col), tap_weights(ys[col], row));
                let across = |r: &[f32]| r[col - 1] * wx[0] + r[col] * wx[1] + r[col + 1] * wx[2];
                out[col] = across(above) * wy[0] + across(here) * wy[1] + across(below) * wy[2];
            }
        }
    }
}

wide_kernel! {
    /// Horizontal sums of three neighbours (edges repeated) of a plane `[H, W]` into `sums`.
    fn row_sums_of_three(plane: &[f32], width: usize, sums: &mut [f32]) {
        for (line, out) in plane.chunks_exact(width).zip(sums.chunks_exact_mut(width)) {
            out[0] = line[0] + line[0] + line[1.min(width - 1)];
            for col in 1..width - 1 {
                out[col] = line[col - 1] + line[col] + line[col + 1];
            }
            if width > 1 {
                out[width - 1] = line[width - 2] + line[width - 1] + line[width - 1];
            }
        }
    }
}

wide_kernel! {
    /// Depth-of-field blur of a plane: blends in the 3x3 box mean (from the row sums `sums`) by
    /// the circle of confusion `2 * amount / depth` px, capped at 1; under 0.05 nothing changes.
    fn blend_box_by_depth(sums: &[f32], depth: &[f32], width: usize, amount: f32, plane: &mut [f32]) {
        let height = plane.len() / width;
        for row in 0..height {
            let (up, down) = (row.saturating_sub(1) * width, (row + 1).min(height - 1) * width);
            let here = row * width;
            let (above, centre, below) = (&sums[up..up + width], &sums[here..here + width], &sums[down..down + width]);
            let (depth, out) = (&depth[here..here + width], &mut plane[here..here + width]);
            for col in 0..width {
                let wgt = (2.0 * amount / depth[col]).min(1.0);
                let wgt = if wgt < 0.05 { 0.0 } else { wgt };
                out[col] = out[col] * (1.0 - wgt) + (above[col] + centre[col] + below[col]) / 9.0 * wgt;
            }
        }
    }
}

wide_kernel! {
    /// Exposure-histogram bins (`HIST_BINS` over EV100 `[lo, hi)`, the ends clamped) of every
    /// second pixel of planar radiance `[3, H W]`, into `bins` (resized to match).
    fn exposure_bins(planes: &[f32], range: (f32, f32), bins: &mut Vec<u32>) {
        let (lo, hi) = range;
        let [red, green, blue] = rgb_planes(planes);
        let n = red.len();
        bins.resize(n.div_ceil(2), 0);
        // Whole pairs here, the odd last pixel (if any) below.
        let whole = n / 2;
        let (r2, g2, b2) = (red.chunks_exact(2), green.chunks_exact(2), blue.chunks_exact(2));
        for (((bin, r), g), b) in bins[..whole].iter_mut().zip(r2).zip(g2).zip(b2) {
            *bin = exposure_bin(luminance([r[0], g[0], b[0]]), lo, hi);
        }
        if n % 2 == 1 {
            bins[whole] = exposure_bin(luminance([red[n - 1], green[n - 1], blue[n - 1]]), lo, hi);
        }
    }
}

/// The red, green and blue planes of a planar `[3, H W]` buffer.
#[inline(always)]
fn rgb_planes(planes: &[f32]) -> [&[f32]; 3] {
    let n = planes.len() / 3;
    [&planes[..n], &planes[n..2 * n], &planes[2 * n..3 * n]]
}

/// The exposure-histogram bin of luminance `y` (cd/m^2) over EV100 `[lo, hi)`: EV100 =
/// log2(8 y) (ISO 100, K = 12.5), pixels outside the range in the end bins.
#[inline(always)]
fn exposure_bin(y: f32, lo: f32, hi: f32) -> u32 {
    let per_ev = HIST_BINS as f32 / (hi - lo);
    let b = ((fast_log2(8.0 * y.max(1e-6)).max(lo) - lo) * per_ev).min((HIST_BINS - 1) as f32);
    // SAFETY: b is in [0, HIST_BINS - 1] (never NaN: the luminance is floored at 1e-6).
    unsafe { b.to_int_unchecked::<i32>() as u32 }
}

wide_kernel! {
    /// Interleaved radiance `[H W][3]` as planes `[3, H W]`.
    fn to_planes(radiance: &[[f32; 3]], out: &mut [f32]) {
        let n = radiance.len();
        for (k, plane) in out.chunks_exact_mut(n).enumerate() {
            for (o, c) in plane.iter_mut().zip(radiance) {
                *o = c[k];
            }
        }
    }
}

wide_kernel! {
    /// 8-bit levels (whole numbers 0..=255) of exposed values (times `scale`): ACES tonemap, then the rounded
    /// gamma LUT (`LUT_SIZE` entries over display-linear [0, 1]).
    fn tone(exposed: &[f32], scale: f32, gamma_lut: &[f32; LUT_SIZE], levels: &mut [f32]) {
        let last = (LUT_SIZE - 1) as f32;
        for (level, &x) in levels.iter_mut().zip(exposed) {
            let a = aces(x * scale) * last;
            // SAFETY: aces is in [0, 1] (never NaN), so `a` is in [0, LUT_SIZE - 1]: the cast is in
            // range, and the mask (LUT_SIZE is a power of two) changes nothing but drops the bounds check.
            let i = unsafe { a.to_int_unchecked::<i32>() } as usize;
            *level = gamma_lut[i & (LUT_SIZE - 1)];
        }
    }
}

wide_kernel! {
    /// CARLA's grey `0.2989 R + 0.587 G + 0.114 B` of planar levels `[3, H W]` into `grey` `[H W]`.
    fn luma(levels: &[f32], grey: &mut [f32]) {
        let [red, green, blue] = rgb_planes(levels);
        for (((g, &r), &gr), &b) in grey.iter_mut().zip(red).zip(green).zip(blue) {
            *g = 0.2989 * r + 0.587 * gr + 0.114 * b;
        }
    }
}

wide_kernel! {
    /// Read + shot noise (std `read + shot sqrt(level)` grey levels) on clean levels, rounded and
    /// clipped to 0..=255 again; element `i` draws `hashed_normal(seed, i)`.
    fn add_sensor_noise(levels: &[f32], read: f32, shot: f32, seed: u64, out: &mut [f32]) {
        for (i, (o, &v)) in out.iter_mut().zip(levels).enumerate() {
            let sigma = read + shot * v.sqrt();
            let noisy = v + sigma * hashed_normal(seed, i as u32);
            *o = round_positive(noisy.clamp(0.0, 255.0));
        }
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
    fn hashed_normal_has_unit_variance_and_neighbours_are_uncorrelated() {
        for seed in [7u64, 0xDEAD_BEEF_0000_0001] {
            let xs: Vec<f32> = (0..20_000).map(|i| hashed_normal(seed, i)).collect();
            let mean = xs.iter().sum::<f32>() / xs.len() as f32;
            let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f32>() / xs.len() as f32;
            let lag1 = xs.windows(2).map(|w| (w[0] - mean) * (w[1] - mean)).sum::<f32>() / (xs.len() - 1) as f32 / var;
            assert!(mean.abs() < 0.03 && (var - 1.0).abs() < 0.05 && lag1.abs() < 0.03, "{mean} {var} {lag1}");
        }
        let other: Vec<f32> = (0..1000).map(|i| hashed_normal(8, i)).collect();
        let same: Vec<f32> = (0..1000).map(|i| hashed_normal(7, i)).collect();
        assert_ne!(other, same, "another seed gives other noise");
    }

    #[test]
    fn stencil_motion_blur_equals_the_direct_bilinear_sample_bit_for_bit() {
        let (w, h) = (9usize, 7usize);
        let rng = |i: usize| hashed_normal(3, i as u32);
        let plane: Vec<f32> = (0..w * h).map(|i| 100.0 * rng(i).abs()).collect();
        // Samples within one pixel of their own, clamped to the image as the camera's are.
        let xs: Vec<f32> = (0..w * h)
            .map(|p| ((p % w) as f32 + (0.45 * rng(1000 + p)).clamp(-0.99, 0.99)).clamp(0.0, (w - 1) as f32))
            .collect();
        let ys: Vec<f32> = (0..w * h)
            .map(|p| ((p / w) as f32 + (0.45 * rng(2000 + p)).clamp(-0.99, 0.99)).clamp(0.0, (h - 1) as f32))
            .collect();
        let (mut stencil, mut direct) = (vec![0.0; w * h], vec![0.0; w * h]);
        motion_blur(&plane, &xs, &ys, w, true, &mut stencil);
        motion_blur(&plane, &xs, &ys, w, false, &mut direct);
        assert_eq!(stencil, direct);
        for p in 0..w * h {
            assert_eq!(direct[p], bilinear(&plane, w, xs[p], ys[p]));
        }
        // A sample at the pixel itself is exactly its value.
        let at: (Vec<f32>, Vec<f32>) =
            ((0..w * h).map(|p| (p % w) as f32).collect(), (0..w * h).map(|p| (p / w) as f32).collect());
        motion_blur(&plane, &at.0, &at.1, w, true, &mut stencil);
        assert_eq!(stencil, plane);
    }
}
