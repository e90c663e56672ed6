//! The highway's geometry: a one-way road whose centreline is integrated from a curvature
//! profile, with lanes, shoulders and barriers, and the look-ups every other part needs: the
//! centreline pose at arc length `s`, and the road coordinates `(s, d)` of a world point.
//!
//! World frame: x along the road's start direction, y to the left, z up (metres). Road frame:
//! `s` arc length along the centreline, `d` lateral offset, positive to the left. Lane 0 is the
//! rightmost lane. Headings stay below 1 rad, so the centreline is a function of x and a world
//! point is located with one table look-up (no search), exact for straight road and within
//! `d^2 * curvature / 2` otherwise (under 2 cm for the default profile).

use super::fast_math::wide_kernel;
use mmrl_env::InvalidConfig;
use serde::{Deserialize, Serialize};

/// Table spacing (m) of the centreline, by arc length and by x.
const STEP: f32 = 1.0;
/// Straight road kept before s = 0 so that views and look-ups behind the start stay valid.
const LEAD_IN: f32 = 200.0;

/// One stretch of constant curvature (1/m, positive turns left) starting at arc length `start`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Curve {
    /// Arc length (m) where the stretch begins.
    pub start: f32,
    /// Its length (m).
    pub length: f32,
    /// Curvature (1/m); radius = 1 / |curvature|.
    pub curvature: f32,
}

/// The road's layout (`[env.road]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoadConfig {
    /// Number of lanes (4 in Town04's highway).
    #[serde(default = "default_lanes")]
    pub lanes: usize,
    /// Lane width (m).
    #[serde(default = "default_lane_width")]
    pub lane_width: f32,
    /// Paved shoulder beyond the outer lane lines, each side (m).
    #[serde(default = "default_shoulder")]
    pub shoulder: f32,
    /// Barrier height (m).
    #[serde(default = "default_barrier_height")]
    pub barrier_height: f32,
    /// Road length (m); long enough for 1000 steps at 40 m/s from the spawn point.
    #[serde(default = "default_length")]
    pub length: f32,
    /// The curvature profile; straight elsewhere.
    #[serde(default = "default_curves")]
    pub curves: Vec<Curve>,
}

fn default_lanes() -> usize {
    4
}
fn default_lane_width() -> f32 {
    3.5
}
fn default_shoulder() -> f32 {
    2.0
}
fn default_barrier_height() -> f32 {
    0.8
}
fn default_length() -> f32 {
    4000.0
}
/// Gentle S-bends of 1250 m radius every 600 m after a straight start (heading within 14 deg).
fn default_curves() -> Vec<Curve> {
    let k = 1.0 / 1250.0;
    (0..6)
        .map(|i| Curve {
            start: 250.0 + 600.0 * i as f32,
            length: 300.0,
            curvature: if i % 4 == 0 || i % 4 == 3 { k } else { -k },
        })
        .collect()
}

impl Default for RoadConfig {
    fn default() -> Self {
        Self {
            lanes: default_lanes(),
            lane_width: default_lane_width(),
            shoulder: default_shoulder(),
            barrier_height: default_barrier_height(),
            length: default_length(),
            curves: default_curves(),
        }
    }
}

impl RoadConfig {
    /// Reject impossible layouts.
    pub fn validate(&self) -> Result<(), InvalidConfig> {
        if !(1..=8).contains(&self.lanes) {
            return Err(InvalidConfig::new("road.lanes", format!("must be 1..=8, got {}", self.lanes)));
        }
        for (field, v, lo) in [
            ("road.lane_width", self.lane_width, 2.5),
            ("road.shoulder", self.shoulder, 0.0),
            ("road.barrier_height", self.barrier_height, 0.1),
            ("road.length", self.length, 500.0),
        ] {
            if !(v.is_finite() && v >= lo) {
                return Err(InvalidConfig::new(field, format!("must be a number >= {lo}, got {v}")));
            }
        }
        for (i, c) in self.curves.iter().enumerate() {
            if !(c.start.is_finite() && c.length.is_finite() && c.length > 0.0 && c.curvature.abs() <= 0.01) {
                return Err(InvalidConfig::new(
                    format!("road.curves[{i}]"),
                    "needs a finite start, a positive length and |curvature| <= 0.01 (radius >= 100 m)",
                ));
            }
        }
        let road = Road::new(self);
        let max_heading = road.by_s.iter().map(|p| p.2.abs()).fold(0.0f32, f32::max);
        if max_heading >= 1.0 {
            return Err(InvalidConfig::new(
                "road.curves",
                format!("the profile turns the road by {max_heading:.2} rad; headings must stay below 1 rad"),
            ));
        }
        Ok(())
    }
}

/// A pose on the centreline: position and heading (rad, from +x toward +y).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CentrePose {
    /// x (m).
    pub x: f32,
    /// y (m).
    pub y: f32,
    /// Heading (rad).
    pub heading: f32,
}

/// The built road.
#[derive(Clone, Debug)]
pub struct Road {
    /// Number of lanes.
    pub lanes: usize,
    /// Lane width (m).
    pub lane_width: f32,
    /// Lateral offset of the outer lane lines (m): the drivable half-width.
    pub half_width: f32,
    /// Lateral offset of the barriers' inner faces (m).
    pub barrier_offset: f32,
    /// Barrier height (m).
    pub barrier_height: f32,
    /// Road length (m).
    pub length: f32,
    /// (x, y, heading) every `STEP` m of arc length from `-LEAD_IN`.
    by_s: Vec<(f32, f32, f32)>,
    /// (y, heading, s, sin heading, cos heading) of the centreline every `STEP` m of x from `x0`.
    by_x: Vec<[f32; 5]>,
    x0: f32,
}

impl Road {
    /// Integrate the centreline of `cfg`.
    pub fn new(cfg: &RoadConfig) -> Self {
        let n = ((cfg.length + LEAD_IN) / STEP).ceil() as usize + 1;
        let mut by_s = Vec::with_capacity(n);
        let (mut x, mut y, mut h) = (-LEAD_IN, 0.0f32, 0.0f32);
        for i in 0..n {
            by_s.push((x, y, h));
            let s = -LEAD_IN + i as f32 * STEP;
            let k0 = curvature_at(&cfg.curves, s);
            let k1 = curvature_at(&cfg.curves, s + STEP);
            let mid = h + 0.25 * (k0 + k1) * STEP;
            x += STEP * mid.cos();
            y += STEP * mid.sin();
            h += 0.5 * (k0 + k1) * STEP;
        }
        let x0 = by_s[0].0;
        let x_end = by_s[n - 1].0;
        let mut by_x = Vec::with_capacity(((x_end - x0) / STEP) as usize + 2);
        let mut j = 0;
        let mut xq = x0;
        while xq <= x_end {
            while j + 2 < n && by_s[j + 1].0 < xq {
                j += 1;
            }
            let (a, b) = (by_s[j], by_s[j + 1]);
            let f = ((xq - a.0) / (b.0 - a.0)).clamp(0.0, 1.0);
            let s = -LEAD_IN + (j as f32 + f) * STEP;
            let h = a.2 + f * (b.2 - a.2);
            by_x.push([a.1 + f * (b.1 - a.1), h, s, h.sin(), h.cos()]);
            xq += STEP;
        }
        let half_width = cfg.lanes as f32 * cfg.lane_width * 0.5;
        Self {
            lanes: cfg.lanes,
            lane_width: cfg.lane_width,
            half_width,
            barrier_offset: half_width + cfg.shoulder,
            barrier_height: cfg.barrier_height,
            length: cfg.length,
            by_s,
            by_x,
            x0,
        }
    }

    /// The centreline pose at arc length `s` (straight continuation beyond both ends).
    pub fn centre(&self, s: f32) -> CentrePose {
        let u = (s + LEAD_IN) / STEP;
        let last = self.by_s.len() - 1;
        let (i, f) = if u <= 0.0 {
            (0, u)
        } else if u >= last as f32 {
            (last - 1, u - (last - 1) as f32)
        } else {
            (u as usize, u.fract())
        };
        let (a, b) = (self.by_s[i], self.by_s[i + 1]);
        if (0.0..=1.0).contains(&f) {
            CentrePose { x: a.0 + f * (b.0 - a.0), y: a.1 + f * (b.1 - a.1), heading: a.2 + f * (b.2 - a.2) }
        } else {
            let (base, t, h) = if f < 0.0 { (a, f * STEP, a.2) } else { (b, (f - 1.0) * STEP, b.2) };
            CentrePose { x: base.0 + t * h.cos(), y: base.1 + t * h.sin(), heading: h }
        }
    }

    /// World position and heading of road point `(s, d)`.
    pub fn world(&self, s: f32, d: f32) -> (f32, f32, f32) {
        let c = self.centre(s);
        let (sin, cos) = c.heading.sin_cos();
        (c.x - d * sin, c.y + d * cos, c.heading)
    }

    /// Road coordinates `(s, d, heading)` of world point `(x, y)`.
    #[inline]
    pub fn locate(&self, x: f32, y: f32) -> (f32, f32, f32) {
        let (a, b, f) = self.x_cell(x);
        let (s, d) = Self::project(a, b, f, y);
        (s, d, a[1] + f * (b[1] - a[1]))
    }

    /// Road coordinates `(s, d)` of world point `(x, y)`, without trigonometry (the renderer's
    /// per-pixel look-up).
    #[inline]
    pub fn locate_fast(&self, x: f32, y: f32) -> (f32, f32) {
        let (a, b, f) = self.x_cell(x);
        Self::project(a, b, f, y)
    }

    /// [`Road::locate_fast`] of the ground points `(x0 + t dx[i], y0 + t dy[i])` along one
    /// image row (`t` the row's ray length to the ground), into `xs`, `ys`, `s`, `d`; bit for bit
    /// the per-point results, in a loop the compiler vectorises.
    pub fn locate_row(&self, (x0, y0, t): (f32, f32, f32), dx: &[f32], dy: &[f32], out: RowCoordinates<'_>) {
        locate_row(&self.by_x, self.x0, (x0, y0, t), dx, dy, out);
    }

    #[inline]
    fn x_cell(&self, x: f32) -> ([f32; 5], [f32; 5], f32) {
        let u = ((x - self.x0) / STEP).max(0.0);
        let last = self.by_x.len() - 1;
        let i = (u as usize).min(last - 1);
        let f = (u - i as f32).min(1.5);
        (self.by_x[i], self.by_x[i + 1], f)
    }

    #[inline]
    fn project(a: [f32; 5], b: [f32; 5], f: f32, y: f32) -> (f32, f32) {
        let yc = a[0] + f * (b[0] - a[0]);
        let sc = a[2] + f * (b[2] - a[2]);
        let sin = a[3] + f * (b[3] - a[3]);
        let cos = a[4] + f * (b[4] - a[4]);
        let dy = y - yc;
        (sc + dy * sin, dy * cos)
    }

    /// Lateral offset of lane `k`'s centre (lane 0 rightmost).
    pub fn lane_centre(&self, k: usize) -> f32 {
        -self.half_width + self.lane_width * (k as f32 + 0.5)
    }

    /// The lane whose span contains offset `d`, if any.
    pub fn lane_at(&self, d: f32) -> Option<usize> {
        let u = (d + self.half_width) / self.lane_width;
        (u >= 0.0 && u < self.lanes as f32).then_some(u as usize)
    }

    /// Unit vector of the lane direction at world point `(x, y)`: u_highway in the reward.
    pub fn direction_at(&self, x: f32, y: f32) -> (f32, f32) {
        let (_, _, h) = self.locate(x, y);
        (h.cos(), h.sin())
    }
}

/// Where [`Road::locate_row`] writes: world `x`, `y` and road `s`, `d` per point of a row.
pub struct RowCoordinates<'a> {
    /// World x (m).
    pub x: &'a mut [f32],
    /// World y (m).
    pub y: &'a mut [f32],
    /// Arc length along the centreline (m).
    pub s: &'a mut [f32],
    /// Lateral offset from the centreline (m, left positive).
    pub d: &'a mut [f32],
}

wide_kernel! {
    /// The body of [`Road::locate_row`] over the centreline table `by_x` (from `x_start`).
    fn locate_row(by_x: &[[f32; 5]], x_start: f32, origin: (f32, f32, f32), dx: &[f32], dy: &[f32], out: RowCoordinates<'_>) {
        let (x0, y0, t) = origin;
        let last = (by_x.len() - 2) as f32;
        let n = dx.len().min(dy.len()).min(out.x.len()).min(out.y.len()).min(out.s.len()).min(out.d.len());
        for i in 0..n {
            let (x, y) = (x0 + t * dx[i], y0 + t * dy[i]);
            // As `x_cell`: the cell index clamped to the table (max first, so NaN gives 0).
            let u = ((x - x_start) / STEP).max(0.0);
            // SAFETY: min(u, last) is in [0, len - 2] (u >= 0, never NaN), so the cast is in
            // range and both cells exist.
            let cell = unsafe { u.min(last).to_int_unchecked::<i32>() } as usize;
            let f = (u - cell as i32 as f32).min(1.5);
            let (a, b) = unsafe { (*by_x.get_unchecked(cell), *by_x.get_unchecked(cell + 1)) };
            let (s, d) = Road::project(a, b, f, y);
            (out.x[i], out.y[i], out.s[i], out.d[i]) = (x, y, s, d);
        }
    }
}

fn curvature_at(curves: &[Curve], s: f32) -> f32 {
    curves.iter().filter(|c| s >= c.start && s < c.start + c.length).map(|c| c.curvature).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn locate_inverts_world_on_curves_and_straights() {
        let road = Road::new(&RoadConfig::default());
        for &s in &[0.0f32, 120.0, 400.0, 777.0, 1500.0, 3999.0] {
            for &d in &[-8.0f32, -3.5, 0.0, 2.0, 9.0] {
                let (x, y, h) = road.world(s, d);
                let (s2, d2, h2) = road.locate(x, y);
                assert!((s2 - s).abs() < 0.05 && (d2 - d).abs() < 0.05, "s {s} d {d} -> {s2} {d2}");
                assert!((h - h2).abs() < 1e-3);
            }
        }
    }

    #[test]
    fn default_profile_curves_gently_and_lanes_tile_the_road() {
        let cfg = RoadConfig::default();
        cfg.validate().unwrap();
        let road = Road::new(&cfg);
        assert!(road.centre(400.0).heading > 0.1, "the first bend turns left");
        assert_eq!(road.lane_at(road.lane_centre(0)), Some(0));
        assert_eq!(road.lane_at(road.lane_centre(3)), Some(3));
        assert_eq!(road.lane_at(7.1), None);
        let sharp = RoadConfig { curves: vec![Curve { start: 0.0, length: 400.0, curvature: 0.01 }], ..cfg };
        assert!(sharp.validate().unwrap_err().message.contains("below 1 rad"));
    }

    #[test]
    fn locate_row_equals_locate_fast_point_by_point() {
        let road = Road::new(&RoadConfig::default());
        // A fan of ground rays from a camera on the road, reaching past both ends of the table.
        for &(x0, y0, t) in
            &[(100.0f32, 1.75f32, 12.0f32), (2500.0, -3.0, 400.0), (0.0, 0.0, 3000.0), (-50.0, 2.0, 5.0)]
        {
            let n = 37;
            let dx: Vec<f32> = (0..n)
                .map(|i| (0.3 * (i as f32 / n as f32 - 0.5)).cos() * if i % 5 == 0 { -1.0 } else { 1.0 })
                .collect();
            let dy: Vec<f32> = (0..n).map(|i| (0.3 * (i as f32 / n as f32 - 0.5)).sin()).collect();
            let mut bufs = [vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]];
            let [x, y, s, d] = &mut bufs;
            road.locate_row((x0, y0, t), &dx, &dy, RowCoordinates { x, y, s, d });
            for i in 0..n {
                let (px, py) = (x0 + t * dx[i], y0 + t * dy[i]);
                assert_eq!((bufs[0][i], bufs[1][i]), (px, py));
                assert_eq!((bufs[2][i], bufs[3][i]), road.locate_fast(px, py), "point {i} of ({x0}, {y0}, {t})");
            }
        }
    }
}
