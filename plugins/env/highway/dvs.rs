//! The event camera: CARLA's DVS (a port of ESIM) exactly as its docs and source specify, plus
//! optional noise from v2e and the supplement, and the two event representations.
//!
//! Per frame, per pixel, on log intensity `L = ln(log_eps + I / 255)` of the tone-mapped 8-bit
//! grey `I = 0.2989 R + 0.587 G + 0.114 B` (or, with `source = "hdr"`, on `ln(log_eps + Y)` of the
//! HDR luminance in cd/m^2, a real sensor's dynamic range):
//! 1. the first frame only sets the reference level and the previous L;
//! 2. where |L1 - L0| > 1e-6: polarity p = sign(L1 - L0), threshold C = C_p (or C_n) +
//!    N(0, sigma), floored at 0.01, drawn anew for every changed pixel every frame;
//! 3. from the reference, step by p C while the crossing lies in (L0, L1] (or [L1, L0)); each
//!    crossing is an event at the linearly interpolated time and becomes the new reference;
//!    events closer than the refractory period to the pixel's last event are dropped;
//! 4. events are sorted by time.
//!
//! Noise switches (all off except hot pixels, which the supplement adds): hot pixels firing ON
//! events at a fixed rate; a fixed per-pixel threshold mismatch; leak events (ON at a rate);
//! shot noise (random-polarity events, more in the dark).

use super::fast_math::{PixelRng, fast_ln, wide_kernel};
use mmrl_env::InvalidConfig;
use mmrl_env::error::in_ranges;
use mmrl_env::sensors::TimeNormalisation;
use rand::Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

/// What the DVS reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DvsSource {
    /// The tone-mapped 8-bit image (CARLA's choice).
    Tonemapped,
    /// Log HDR luminance (a real sensor's range).
    Hdr,
}

/// DVS settings (`[env.dvs]`); CARLA's defaults.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DvsConfig {
    /// C_p.
    pub positive_threshold: f32,
    /// C_n.
    pub negative_threshold: f32,
    /// Std of C_p's per-frame noise.
    pub sigma_positive_threshold: f32,
    /// Std of C_n's per-frame noise.
    pub sigma_negative_threshold: f32,
    /// Refractory period (ns).
    pub refractory_period_ns: u64,
    /// Epsilon inside the log.
    pub log_eps: f32,
    /// `tonemapped` (default) or `hdr`.
    pub source: DvsSource,
    /// Renders per env step (finer timestamps; 1 = CARLA).
    pub sub_frames: usize,
    /// Fraction of pixels that are hot.
    pub hot_pixel_fraction: f32,
    /// Hot pixels' ON-event rate (Hz).
    pub hot_pixel_rate: f32,
    /// Std of a fixed per-pixel threshold offset (v2e: 0.03); 0 = off.
    pub threshold_mismatch: f32,
    /// Leak-event rate per pixel (Hz; v2e: about 0.1); 0 = off.
    pub leak_rate: f32,
    /// Shot-noise rate per pixel (Hz) in the dark (a quarter of it in full light); 0 = off.
    pub shot_noise_rate: f32,
    /// Seed of the sensor's fixed pattern (which pixels are hot, mismatch offsets).
    pub noise_seed: u64,
}

impl Default for DvsConfig {
    fn default() -> Self {
        Self {
            positive_threshold: 0.3,
            negative_threshold: 0.3,
            sigma_positive_threshold: 0.05,
            sigma_negative_threshold: 0.05,
            refractory_period_ns: 0,
            log_eps: 0.001,
            source: DvsSource::Tonemapped,
            sub_frames: 1,
            hot_pixel_fraction: 2e-4,
            hot_pixel_rate: 40.0,
            threshold_mismatch: 0.0,
            leak_rate: 0.0,
            shot_noise_rate: 0.0,
            noise_seed: 0,
        }
    }
}

impl DvsConfig {
    /// The settings with every noise source off (tests, clean comparisons).
    pub fn noiseless() -> Self {
        Self { hot_pixel_fraction: 0.0, ..Self::default() }
    }

    /// Reject impossible settings.
    pub fn validate(&self) -> Result<(), InvalidConfig> {
        in_ranges(
            "dvs",
            &[
                ("positive_threshold", self.positive_threshold, 0.01, 10.0),
                ("negative_threshold", self.negative_threshold, 0.01, 10.0),
                ("sigma_positive_threshold", self.sigma_positive_threshold, 0.0, 5.0),
                ("sigma_negative_threshold", self.sigma_negative_threshold, 0.0, 5.0),
                ("log_eps", self.log_eps, 1e-9, 1.0),
                ("hot_pixel_fraction", self.hot_pixel_fraction, 0.0, 1.0),
                ("hot_pixel_rate", self.hot_pixel_rate, 0.0, 1e5),
                ("threshold_mismatch", self.threshold_mismatch, 0.0, 5.0),
                ("leak_rate", self.leak_rate, 0.0, 1e4),
                ("shot_noise_rate", self.shot_noise_rate, 0.0, 1e4),
            ],
        )?;
        if !(1..=16).contains(&self.sub_frames) {
            return Err(InvalidConfig::new("dvs.sub_frames", format!("must be 1..=16, got {}", self.sub_frames)));
        }
        Ok(())
    }
}

/// One event: pixel, time (s) and polarity (+1 / -1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Event {
    /// Column.
    pub x: u16,
    /// Row.
    pub y: u16,
    /// Timestamp (s).
    pub t: f64,
    /// +1 (brighter) or -1 (darker).
    pub polarity: i8,
}

/// The sensor's per-pixel state.
pub struct Dvs {
    cfg: DvsConfig,
    width: usize,
    reference: Vec<f32>,
    previous: Vec<f32>,
    last_event: Vec<f64>,
    mismatch: Vec<(f32, f32)>,
    hot: Vec<u32>,
    initialised: bool,
}

impl Dvs {
    /// A `width x height` sensor; its fixed pattern comes from `cfg.noise_seed`.
    pub fn new(cfg: &DvsConfig, width: usize, height: usize) -> Self {
        use rand::SeedableRng;
        let n = width * height;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(cfg.noise_seed ^ 0xD5);
        let mismatch = if cfg.threshold_mismatch > 0.0 {
            let normal = Normal::new(0.0, cfg.threshold_mismatch).expect("validated");
            (0..n).map(|_| (normal.sample(&mut rng), normal.sample(&mut rng))).collect()
        } else {
            Vec::new()
        };
        let hot_count = (cfg.hot_pixel_fraction * n as f32).round() as usize;
        let mut hot: Vec<u32> = (0..hot_count).map(|_| rng.gen_range(0..n as u32)).collect();
        hot.sort_unstable();
        hot.dedup();
        Self {
            cfg: cfg.clone(),
            width,
            reference: vec![0.0; n],
            previous: vec![0.0; n],
            last_event: vec![f64::NEG_INFINITY; n],
            mismatch,
            hot,
            initialised: false,
        }
    }

    /// Forget the scene: the next frame only initialises (a new episode).
    pub fn reset(&mut self) {
        self.initialised = false;
        self.last_event.fill(f64::NEG_INFINITY);
    }

    /// Log intensity of 8-bit grey values: `ln(log_eps + I / 255)`.
    pub fn log_of_grey(&self, grey: &[f32], out: &mut [f32]) {
        log_of(grey, 1.0 / 255.0, self.cfg.log_eps, out);
    }

    /// Log intensity of HDR luminance (cd/m^2): `ln(log_eps + Y)`.
    pub fn log_of_luminance(&self, lum: &[f32], out: &mut [f32]) {
        log_of(lum, 1.0, self.cfg.log_eps, out);
    }

    /// Feed the log frame `log` taken at time `t1`, the previous one having been at `t0`;
    /// `grey` (0..255) sets the shot-noise rate. Appends this interval's events, sorted, to `out`.
    #[allow(clippy::needless_range_loop)] // one index into several per-pixel buffers
    pub fn step(&mut self, log: &[f32], grey: &[f32], t0: f64, t1: f64, rng: &mut impl Rng, out: &mut Vec<Event>) {
        let start = out.len();
        if !self.initialised {
            self.reference.copy_from_slice(log);
            self.previous.copy_from_slice(log);
            self.initialised = true;
            return;
        }
        let dt = t1 - t0;
        let refractory = self.cfg.refractory_period_ns as f64 * 1e-9;
        let (cp, cn) = (self.cfg.positive_threshold, self.cfg.negative_threshold);
        let (sp, sn) = (self.cfg.sigma_positive_threshold, self.cfg.sigma_negative_threshold);
        let w = self.width;
        // Threshold noise from a per-frame generator seeded by `rng` (one ChaCha draw a frame,
        // not one per changed pixel).
        let mut pixel_rng = PixelRng::new(rng.r#gen());
        for p in 0..log.len() {
            let (l0, l1) = (self.previous[p], log[p]);
            let delta = l1 - l0;
            if delta.abs() > 1e-6 {
                let positive = delta > 0.0;
                let pol: f32 = if positive { 1.0 } else { -1.0 };
                let (base, sigma) = if positive { (cp, sp) } else { (cn, sn) };
                let offset = self.mismatch.get(p).map_or(0.0, |m| if positive { m.0 } else { m.1 });
                let noise =
                    if sigma > 0.0 { sigma * pixel_rng.sample::<f32, _>(rand_distr::StandardNormal) } else { 0.0 };
                let c = (base + offset + noise).max(0.01);
                let mut cross = self.reference[p];
                loop {
                    cross += pol * c;
                    let inside = if positive { cross > l0 && cross <= l1 } else { cross < l0 && cross >= l1 };
                    if !inside {
                        break;
                    }
                    let t = t0 + f64::from((cross - l0) / delta) * dt;
                    if t - self.last_event[p] >= refractory {
                        out.push(Event { x: (p % w) as u16, y: (p / w) as u16, t, polarity: pol as i8 });
                        self.last_event[p] = t;
                    }
                    self.reference[p] = cross;
                }
            }
            self.previous[p] = l1;
        }
        self.noise_events(grey, t0, t1, rng, out);
        out[start..].sort_by(|a, b| a.t.total_cmp(&b.t));
    }

    fn noise_events(&self, grey: &[f32], t0: f64, t1: f64, rng: &mut impl Rng, out: &mut Vec<Event>) {
        let dt = (t1 - t0) as f32;
        let w = self.width;
        let at = |p: usize, t: f64, pol: i8| Event { x: (p % w) as u16, y: (p / w) as u16, t, polarity: pol };
        if self.cfg.hot_pixel_rate > 0.0 {
            for &p in &self.hot {
                let expected = self.cfg.hot_pixel_rate * dt;
                let n = (expected + rng.r#gen::<f32>()).floor() as usize;
                for _ in 0..n {
                    out.push(at(p as usize, t0 + rng.r#gen::<f64>() * (t1 - t0), 1));
                }
            }
        }
        let n = grey.len();
        for (rate, leak) in [(self.cfg.leak_rate, true), (self.cfg.shot_noise_rate, false)] {
            let prob = (rate * dt).min(0.5);
            if prob <= 0.0 {
                continue;
            }
            // Skip over pixels geometrically: each pixel fires with probability `prob`.
            let ln_q = (1.0 - prob).ln();
            let mut p = 0usize;
            loop {
                let u: f32 = rng.r#gen::<f32>().max(1e-12);
                p += (u.ln() / ln_q) as usize;
                if p >= n {
                    break;
                }
                let t = t0 + rng.r#gen::<f64>() * (t1 - t0);
                if leak {
                    out.push(at(p, t, 1));
                } else {
                    // Thinning: darker pixels keep more of the maximum rate.
                    let keep = 0.25 + 0.75 * (1.0 - grey[p] / 255.0);
                    if rng.r#gen::<f32>() < keep {
                        out.push(at(p, t, if rng.r#gen::<bool>() { 1 } else { -1 }));
                    }
                }
                p += 1;
            }
        }
    }
}

wide_kernel! {
    /// `ln(eps + scale v)` of each value (to within 3e-7, [`fast_ln`]).
    fn log_of(values: &[f32], scale: f32, eps: f32, out: &mut [f32]) {
        for (o, &v) in out.iter_mut().zip(values) {
            *o = fast_ln(eps + v * scale);
        }
    }
}

/// E2VID-style voxel grid of `bins` channels (`[bins, height, width]`): timestamps normalised to
/// [0, bins - 1], over the events' own span (`Span`: first..last timestamp, a zero span counting
/// as 1 s, as E2VID's `events_to_voxel_grid`) or over the step's window `[t0, t1]` (`Window`);
/// each event adds `p (1 - frac)` to bin floor(t) and `p frac` to the next. Not normalised. A
/// step without events is all zeros.
pub fn voxel_grid(
    events: &[Event],
    (t0, t1): (f64, f64),
    time: TimeNormalisation,
    bins: usize,
    (width, height): (usize, usize),
    out: &mut [f32],
) {
    out.fill(0.0);
    let plane = width * height;
    let (start, span) = match time {
        TimeNormalisation::Window => (t0, (t1 - t0).max(1e-12)),
        TimeNormalisation::Span => {
            let first = events.iter().map(|e| e.t).fold(f64::INFINITY, f64::min);
            let last = events.iter().map(|e| e.t).fold(f64::NEG_INFINITY, f64::max);
            let dt = last - first;
            (first, if dt > 0.0 { dt } else { 1.0 })
        }
    };
    for e in events {
        let tn = (((e.t - start) / span) * (bins - 1) as f64).clamp(0.0, (bins - 1) as f64) as f32;
        let b = (tn.floor() as usize).min(bins - 1);
        let frac = tn - b as f32;
        let p = f32::from(e.polarity);
        let px = e.y as usize * width + e.x as usize;
        out[b * plane + px] += p * (1.0 - frac);
        if b + 1 < bins {
            out[(b + 1) * plane + px] += p * frac;
        }
    }
}

/// Two-channel polarity frame (`[2, height, width]`): counts of positive, then negative events.
pub fn polarity_frame(events: &[Event], width: usize, height: usize, out: &mut [f32]) {
    out.fill(0.0);
    let plane = width * height;
    for e in events {
        let px = e.y as usize * width + e.x as usize;
        out[if e.polarity > 0 { px } else { plane + px }] += 1.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn exact(threshold: f32) -> DvsConfig {
        DvsConfig {
            positive_threshold: threshold,
            negative_threshold: threshold,
            sigma_positive_threshold: 0.0,
            sigma_negative_threshold: 0.0,
            ..DvsConfig::noiseless()
        }
    }

    fn run(dvs: &mut Dvs, frames: &[Vec<f32>]) -> Vec<Vec<Event>> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let grey = vec![128.0; frames[0].len()];
        frames
            .iter()
            .enumerate()
            .map(|(i, f)| {
                let mut ev = Vec::new();
                dvs.step(f, &grey, (i as f64 - 1.0) * 0.05, i as f64 * 0.05, &mut rng, &mut ev);
                ev
            })
            .collect()
    }

    #[test]
    fn a_static_scene_gives_no_events() {
        let mut dvs = Dvs::new(&DvsConfig::noiseless(), 4, 3);
        let frames = vec![vec![-1.0f32; 12]; 10];
        assert!(run(&mut dvs, &frames).iter().all(Vec::is_empty));
    }

    #[test]
    fn a_brightness_ramp_fires_the_count_the_threshold_implies_with_the_ramps_polarity() {
        // Log intensity rises by 0.125 per frame for 16 frames (2.0 in total): with C = 0.25
        // every pixel crosses 8 levels; the same ramp down gives 8 negative events.
        let mut dvs = Dvs::new(&exact(0.25), 3, 2);
        let up: Vec<Vec<f32>> = (0..=16).map(|k| vec![-3.0 + 0.125 * k as f32; 6]).collect();
        let events: Vec<Event> = run(&mut dvs, &up).concat();
        for p in 0..6 {
            let mine: Vec<_> = events.iter().filter(|e| e.y as usize * 3 + e.x as usize == p).collect();
            assert_eq!(mine.len(), 8, "pixel {p}");
            assert!(mine.iter().all(|e| e.polarity == 1));
        }
        let mut down_dvs = Dvs::new(&exact(0.25), 3, 2);
        let down: Vec<Vec<f32>> = (0..=16).map(|k| vec![-1.0 - 0.125 * k as f32; 6]).collect();
        let events: Vec<Event> = run(&mut down_dvs, &down).concat();
        assert_eq!(events.len(), 48);
        assert!(events.iter().all(|e| e.polarity == -1));
    }

    #[test]
    fn timestamps_lie_within_the_step_sorted_and_interpolated() {
        let mut dvs = Dvs::new(&exact(0.25), 2, 1);
        // One jump of 1.0 in a frame: crossings at 1/4, 2/4, 3/4 and 4/4 of the interval.
        let frames = vec![vec![0.0, 0.0], vec![1.0, 0.5]];
        let ev = run(&mut dvs, &frames).pop().unwrap();
        assert_eq!(ev.len(), 6);
        assert!(ev.windows(2).all(|w| w[0].t <= w[1].t));
        assert!(ev.iter().all(|e| e.t > 0.0 && e.t <= 0.05 + 1e-12));
        let first: Vec<f64> = ev.iter().filter(|e| e.x == 0).map(|e| e.t).collect();
        for (k, t) in first.iter().enumerate() {
            assert!((t - 0.05 * (k + 1) as f64 / 4.0).abs() < 1e-9, "{first:?}");
        }
    }

    #[test]
    fn refractory_period_drops_events_that_come_too_soon() {
        let cfg = DvsConfig { refractory_period_ns: 20_000_000, ..exact(0.25) };
        let mut dvs = Dvs::new(&cfg, 1, 1);
        let ev = run(&mut dvs, &[vec![0.0], vec![1.0]]).pop().unwrap();
        // Crossings at 12.5, 25, 37.5, 50 ms: with 20 ms refractory only 12.5 and 37.5 survive.
        assert_eq!(ev.len(), 2);
    }

    #[test]
    fn voxel_grid_sums_to_the_summed_polarity_and_polarity_frame_counts() {
        let events = vec![
            Event { x: 0, y: 0, t: 0.01, polarity: 1 },
            Event { x: 1, y: 0, t: 0.03, polarity: -1 },
            Event { x: 1, y: 1, t: 0.05, polarity: 1 },
            Event { x: 1, y: 1, t: 0.0, polarity: 1 },
        ];
        let mut grid = vec![0.0f32; 5 * 4];
        voxel_grid(&events, (0.0, 0.05), TimeNormalisation::Window, 5, (2, 2), &mut grid);
        assert!((grid.iter().sum::<f32>() - 2.0).abs() < 1e-6);
        // t = 0.01 -> 0.8 of the way to bin 1: 0.2 in bin 0, 0.8 in bin 1.
        assert!((grid[0] - 0.2).abs() < 1e-6 && (grid[4] - 0.8).abs() < 1e-6);
        let mut pol = vec![0.0f32; 2 * 4];
        polarity_frame(&events, 2, 2, &mut pol);
        assert_eq!(pol, vec![1.0, 0.0, 0.0, 2.0, 0.0, 1.0, 0.0, 0.0]);
    }

    /// Both time axes against grids computed by hand: 2 x 1 pixels, 3 bins, step [0, 0.1] s.
    #[test]
    fn voxel_time_axes_match_hand_computed_grids() {
        let events = vec![
            Event { x: 0, y: 0, t: 0.02, polarity: 1 },
            Event { x: 1, y: 0, t: 0.04, polarity: -1 },
            Event { x: 0, y: 0, t: 0.06, polarity: 1 },
        ];
        let grid = |time| {
            let mut g = vec![0.0f32; 3 * 2];
            voxel_grid(&events, (0.0, 0.1), time, 3, (2, 1), &mut g);
            g
        };
        let close = |a: &[f32], b: &[f32]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-5);
        // Window: t / 0.1 * 2 = 0.4, 0.8, 1.2.
        //   e0 (px 0, +1): bin 0 += 0.6, bin 1 += 0.4; e1 (px 1, -1): bin 0 -= 0.2, bin 1 -= 0.8;
        //   e2 (px 0, +1): bin 1 += 0.8, bin 2 += 0.2. Layout [bin][px].
        let window = grid(TimeNormalisation::Window);
        assert!(close(&window, &[0.6, -0.2, 1.2, -0.8, 0.2, 0.0]), "{window:?}");
        // Span (E2VID): first 0.02, last 0.06, (t - 0.02) / 0.04 * 2 = 0, 1, 2.
        let span = grid(TimeNormalisation::Span);
        assert!(close(&span, &[1.0, 0.0, 0.0, -1.0, 1.0, 0.0]), "{span:?}");
        // A single event (zero span counts as 1 s): bin 0.
        let mut one = vec![0.0f32; 3 * 2];
        voxel_grid(&events[1..2], (0.0, 0.1), TimeNormalisation::Span, 3, (2, 1), &mut one);
        assert!(close(&one, &[0.0, -1.0, 0.0, 0.0, 0.0, 0.0]), "{one:?}");
    }

    #[test]
    fn hot_pixels_fire_without_any_change() {
        let cfg = DvsConfig { hot_pixel_fraction: 0.1, hot_pixel_rate: 100.0, ..exact(0.3) };
        let mut dvs = Dvs::new(&cfg, 10, 10);
        let events = run(&mut dvs, &vec![vec![0.0f32; 100]; 5]).concat();
        assert!(!events.is_empty());
        assert!(events.iter().all(|e| e.polarity == 1));
    }
}
