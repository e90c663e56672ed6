//! The software ray caster: one ray per pixel through a pinhole camera (horizontal field of
//! view `fov`), intersected analytically with the ground plane, the barriers (located by secant
//! steps in road coordinates) and every car's box (slab test, only inside its projected screen
//! rectangle). A deferred pass then shades a G-buffer with sun, sky, headlamps (each lamp only
//! inside its beam's screen rectangle), sun shadows of cars, wet-road and puddle reflections,
//! fog and rain. Outputs: HDR radiance (cd/m^2, linear RGB), exact planar depth (m, the
//! distance along the optical axis, as CARLA's depth camera), and per-pixel motion (pixels per
//! frame) for motion blur.
//!
//! Shapes: every buffer is row-major `height x width` (row 0 at the top).

use super::atmosphere::{Atmosphere, SUN_TINT};
use super::fast_math::{fast_floor, fast_rem, smoothstep, wide_kernel};
use super::road::RowCoordinates;
use super::scene::{CameraPose, Scene, SceneCar};

/// Depth reported for the sky and anything beyond it (m): CARLA's far plane.
pub const FAR: f32 = 1000.0;
/// Cars farther than this from the camera (m, straight-line distance to the car's centre) are
/// not drawn (nor their shadows and lamps): at 128 px a car there is under half a pixel wide.
/// Persistent traffic re-spawns cars only beyond it.
pub const CAR_DRAW_DISTANCE: f32 = 400.0;
/// Distance (m) beyond which the ground is not traced (flat horizon).
const GROUND_FAR: f32 = 3000.0;
/// Reach of a headlamp (m).
const LAMP_RANGE: f32 = 80.0;

/// What a pixel's ray hit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Surface {
    /// Nothing: the sky.
    Sky,
    /// Road, shoulder or verge.
    Ground,
    /// A barrier.
    Barrier,
    /// Car `index` of the scene.
    Car(u16),
}

/// Per-pixel shading inputs.
#[derive(Clone, Copy, Debug)]
struct GPixel {
    surface: Surface,
    pos: [f32; 3],
    normal: [f32; 3],
    albedo: [f32; 3],
    emissive: [f32; 3],
    reflect: f32,
    sun_visible: f32,
    occlusion: f32,
    lamp_lux: f32,
}

const EMPTY: GPixel = GPixel {
    surface: Surface::Sky,
    pos: [0.0; 3],
    normal: [0.0, 0.0, 1.0],
    albedo: [0.0; 3],
    emissive: [0.0; 3],
    reflect: 0.0,
    sun_visible: 1.0,
    occlusion: 1.0,
    lamp_lux: 0.0,
};

/// A pixel's light that depends only on its ray's up component, the camera's height and the
/// weather, not on where the camera is or which way it faces (it only yaws): cached per pixel.
#[derive(Clone, Copy, Debug, Default)]
struct RayLight {
    /// The sky's gradient seen through the fog (cd/m^2 per channel).
    sky: [f32; 3],
    /// Fog transmittance toward the sky.
    sky_transmittance: f32,
    /// Transmittance to the flat ground this ray meets (1 for rays above the horizon).
    ground_transmittance: f32,
}

/// A renderer for one resolution and field of view; it keeps its buffers between frames.
pub struct Renderer {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    inv_tan_x: f32,
    inv_tan_y: f32,
    /// `(sin, cos)` of the camera's pitch below the horizon.
    pitch: (f32, f32),
    /// Radians one pixel subtends horizontally.
    pub pixel_angle: f32,
    /// Per pixel, the camera-space ray `(left, up)` per metre forward, its length and 1 / length.
    rays: Vec<[f32; 4]>,
    gbuf: Vec<GPixel>,
    /// Per pixel, the light that only the weather and camera height change.
    ray_light: Vec<RayLight>,
    /// One row's ground rays, points and asphalt grain (`[dx, dy, x, y, s, d, grain]`, each
    /// `width` long).
    ground_row: [Vec<f32>; 7],
    /// The camera height and atmosphere `ray_light` was computed for.
    ray_light_key: Option<(f32, Atmosphere)>,
    car_t: Vec<f32>,
    car_hit: Vec<(u16, u8)>,
    /// HDR radiance per pixel (cd/m^2, linear RGB).
    pub radiance: Vec<[f32; 3]>,
    /// Planar depth per pixel (m), `FAR` for the sky.
    pub depth: Vec<f32>,
    /// Screen motion since the previous frame per pixel (pixels: column, row).
    pub motion: Vec<[f32; 2]>,
    /// Which surface each pixel shows.
    pub surfaces: Vec<Surface>,
    /// Whether each pixel shows a car (the camera's motion blur skips distant ones).
    pub car_pixels: Vec<bool>,
}

#[inline]
fn hash2(a: i32, b: i32) -> f32 {
    let mut h = (a as u32).wrapping_mul(0x9E37_79B1) ^ (b as u32).wrapping_mul(0x85EB_CA77);
    h ^= h >> 15;
    h = h.wrapping_mul(0x2C1B_3C6D);
    h ^= h >> 12;
    (h & 0xFFFF) as f32 / 65536.0
}

wide_kernel! {
    /// The asphalt's grain, `0.85 + 0.3 hash` of the 25 cm cell `(s, d)` lies in, per point.
    fn ground_grain(s: &[f32], d: &[f32], grain: &mut [f32]) {
        for ((g, &s), &d) in grain.iter_mut().zip(s).zip(d) {
            // Truncation toward zero as `as i32`, without its saturation. max / min rather than
            // clamp: a NaN becomes -1e9.
            #[allow(clippy::manual_clamp)]
            // SAFETY: the value is in [-1e9, 1e9], inside i32.
            let cell = |v: f32| unsafe { (v * 4.0).max(-1e9).min(1e9).to_int_unchecked::<i32>() };
            *g = 0.85 + 0.3 * hash2(cell(s), cell(d));
        }
    }
}

/// Smooth value noise in [0, 1) (bilinear over a hashed lattice).
#[inline]
fn value_noise(x: f32, y: f32) -> f32 {
    let (xf, yf) = (fast_floor(x), fast_floor(y));
    let (i, j) = (xf as i32, yf as i32);
    let (fx, fy) = (x - xf, y - yf);
    let (sx, sy) = (fx * fx * (3.0 - 2.0 * fx), fy * fy * (3.0 - 2.0 * fy));
    let a = hash2(i, j) + (hash2(i + 1, j) - hash2(i, j)) * sx;
    let b = hash2(i, j + 1) + (hash2(i + 1, j + 1) - hash2(i, j + 1)) * sx;
    a + (b - a) * sy
}

impl Renderer {
    /// A `width x height` camera with horizontal field of view `fov_deg`, tilted `pitch_deg`
    /// below the horizon (0: level; it must stay under 90 deg minus half the vertical field of
    /// view, which [`crate::camera::CameraConfig::validate`] checks).
    ///
    /// Every ray is stored per metre of *level* forward travel, so that all rays of a row still
    /// share one up component (the row-wise ground pass of `trace_world` holds), and a pixel's
    /// depth is its distance along the level forward axis (at pitch 0: the planar depth along
    /// the optical axis, as before).
    pub fn new(width: usize, height: usize, fov_deg: f32, pitch_deg: f32) -> Self {
        let tan_x = (fov_deg.to_radians() * 0.5).tan();
        let n = width * height;
        let tan_y = tan_x * height as f32 / width as f32;
        let (sin_p, cos_p) = pitch_deg.to_radians().sin_cos();
        let rays = (0..n)
            .map(|p| {
                let left = -(2.0 * ((p % width) as f32 + 0.5) / width as f32 - 1.0) * tan_x;
                let up = -(2.0 * ((p / width) as f32 + 0.5) / height as f32 - 1.0) * tan_y;
                // The camera ray (1, left, up) tilted down by the pitch, per level metre forward
                // (at pitch 0 exactly the camera ray: cos = 1, sin = 0).
                let forward = cos_p + up * sin_p;
                let (left, up) = (left / forward, (up * cos_p - sin_p) / forward);
                let len = (1.0 + left * left + up * up).sqrt();
                [left, up, len, 1.0 / len]
            })
            .collect();
        Self {
            width,
            height,
            inv_tan_x: 1.0 / tan_x,
            inv_tan_y: 1.0 / tan_y,
            pitch: (sin_p, cos_p),
            pixel_angle: fov_deg.to_radians() / width as f32,
            rays,
            gbuf: vec![EMPTY; n],
            ray_light: vec![RayLight::default(); n],
            ground_row: std::array::from_fn(|_| vec![0.0; width]),
            ray_light_key: None,
            car_t: vec![f32::INFINITY; n],
            car_hit: vec![(0, 0); n],
            radiance: vec![[0.0; 3]; n],
            depth: vec![FAR; n],
            motion: vec![[0.0; 2]; n],
            surfaces: vec![Surface::Sky; n],
            car_pixels: vec![false; n],
        }
    }

    /// World ray direction (forward component 1) of pixel `(row, col)` for a camera whose yaw has
    /// `(sin, cos)`.
    #[inline]
    fn ray(&self, (sin, cos): (f32, f32), row: usize, col: usize) -> [f32; 3] {
        let [left, up, ..] = self.rays[row * self.width + col];
        [cos - sin * left, sin + cos * left, up]
    }

    /// Project world point `p` into `cam`: (column, row, distance along the optical axis).
    #[inline]
    pub fn project(&self, cam: &CameraPose, p: [f32; 3]) -> (f32, f32, f32) {
        self.project_with(cam, cam.yaw.sin_cos(), p)
    }

    /// [`Renderer::project`] with the camera's `(sin, cos)` of yaw precomputed.
    #[inline]
    fn project_with(&self, cam: &CameraPose, (sin, cos): (f32, f32), p: [f32; 3]) -> (f32, f32, f32) {
        let (rx, ry, rz) = (p[0] - cam.x, p[1] - cam.y, p[2] - cam.z);
        let level_fwd = rx * cos + ry * sin;
        let left = -rx * sin + ry * cos;
        // Into the pitched camera's frame (the identity at pitch 0).
        let (sin_p, cos_p) = self.pitch;
        let fwd = level_fwd * cos_p - rz * sin_p;
        let up = level_fwd * sin_p + rz * cos_p;
        let inv_f = 1.0 / fwd.max(1e-3);
        let col = (1.0 - left * inv_f * self.inv_tan_x) * 0.5 * self.width as f32;
        let row = (1.0 - up * inv_f * self.inv_tan_y) * 0.5 * self.height as f32;
        (col, row, fwd)
    }

    /// The screen rectangle (rows, cols; half-open) covering world points `pts`, or `None` when
    /// all lie behind the camera. Points behind the camera widen it to the whole screen.
    fn screen_rect(&self, cam: &CameraPose, pts: &[[f32; 3]]) -> Option<(usize, usize, usize, usize)> {
        let (mut c0, mut c1, mut r0, mut r1) = (f32::INFINITY, f32::NEG_INFINITY, f32::INFINITY, f32::NEG_INFINITY);
        let mut behind = 0;
        for &p in pts {
            let (c, r, f) = self.project(cam, p);
            if f < 0.2 {
                behind += 1;
                continue;
            }
            c0 = c0.min(c);
            c1 = c1.max(c);
            r0 = r0.min(r);
            r1 = r1.max(r);
        }
        if behind == pts.len() {
            return None;
        }
        if behind > 0 {
            return Some((0, self.height, 0, self.width));
        }
        let clamp = |v: f32, hi: usize| (v.max(0.0) as usize).min(hi);
        let (r0, r1) = (clamp(r0.floor(), self.height), clamp(r1.ceil() + 1.0, self.height));
        let (c0, c1) = (clamp(c0.floor(), self.width), clamp(c1.ceil() + 1.0, self.width));
        (r0 < r1 && c0 < c1).then_some((r0, r1, c0, c1))
    }

    /// Render `scene` into the radiance, depth and motion buffers.
    pub fn render(&mut self, scene: &Scene, atmosphere: &Atmosphere) {
        self.car_t.fill(f32::INFINITY);
        self.trace_cars(scene);
        self.trace_world(scene);
        if atmosphere.sun_lux > 0.0 && atmosphere.sun[2] > 0.02 {
            self.shadows(scene, atmosphere);
        }
        if atmosphere.ambient_lux < 2000.0 {
            self.lamps(scene);
        }
        self.resolve(scene, atmosphere);
        self.rain(scene, atmosphere);
    }

    fn trace_cars(&mut self, scene: &Scene) {
        let cam = scene.camera;
        let sc = cam.yaw.sin_cos();
        for (index, car) in scene.cars.iter().enumerate() {
            let o = car.obb;
            let (rx, ry) = (o.x - cam.x, o.y - cam.y);
            let fwd = rx * sc.1 + ry * sc.0;
            if fwd < -o.half_length - 1.0 || fwd > FAR {
                continue;
            }
            let mut pts = [[0.0f32; 3]; 8];
            for (k, (x, y)) in o.corners().into_iter().enumerate() {
                pts[2 * k] = [x, y, 0.0];
                pts[2 * k + 1] = [x, y, car.height];
            }
            let Some((r0, r1, c0, c1)) = self.screen_rect(&cam, &pts) else { continue };
            let (s, c) = o.yaw.sin_cos();
            let (ox, oy) = ((cam.x - o.x) * c + (cam.y - o.y) * s, -(cam.x - o.x) * s + (cam.y - o.y) * c);
            let half = [o.half_length, o.half_width];
            for row in r0..r1 {
                for col in c0..c1 {
                    let d = self.ray(sc, row, col);
                    let (dx, dy) = (d[0] * c + d[1] * s, -d[0] * s + d[1] * c);
                    let (mut t0, mut t1, mut face) = (0.0f32, f32::INFINITY, 255u8);
                    for (axis, (o_a, d_a, lo, hi)) in
                        [(ox, dx, -half[0], half[0]), (oy, dy, -half[1], half[1]), (cam.z, d[2], 0.0, car.height)]
                            .into_iter()
                            .enumerate()
                    {
                        if d_a.abs() < 1e-9 {
                            if o_a < lo || o_a > hi {
                                t0 = f32::INFINITY;
                            }
                            continue;
                        }
                        let inv = 1.0 / d_a;
                        let (mut a, mut b) = ((lo - o_a) * inv, (hi - o_a) * inv);
                        // Entering through the low plane (face 2 axis) or, moving backwards, the high one.
                        let f = (axis * 2) as u8 + u8::from(inv < 0.0);
                        if a > b {
                            std::mem::swap(&mut a, &mut b);
                        }
                        if a > t0 {
                            t0 = a;
                            face = f;
                        }
                        t1 = t1.min(b);
                    }
                    let p = row * self.width + col;
                    if face != 255 && t0 < t1 && t0 > 0.0 && t0 < self.car_t[p] {
                        self.car_t[p] = t0;
                        self.car_hit[p] = (index as u16, face);
                    }
                }
            }
        }
    }

    fn trace_world(&mut self, scene: &Scene) {
        let cam = scene.camera;
        let road = scene.road;
        let w = &scene.weather;
        let sc = cam.yaw.sin_cos();
        let (_, d_cam) = road.locate_fast(cam.x, cam.y);
        let wet = w.wetness / 100.0;
        let puddle_cut = 1.0 - 0.5 * w.precipitation_deposits / 100.0;
        let lane_marks: Vec<f32> = (1..road.lanes).map(|k| -road.half_width + road.lane_width * k as f32).collect();
        let w = self.width;
        for row in 0..self.height {
            // Every ray of a row has the same up component, so the same distance to the ground:
            // the row's ground points and their road coordinates come from one vectorised pass.
            let up = self.rays[row * w][1];
            let row_tg = (-cam.z / up).min(GROUND_FAR);
            if up < -1e-6 {
                let ground = &mut self.ground_row;
                let rays = &self.rays[row * w..(row + 1) * w];
                for (k, &[left, ..]) in rays.iter().enumerate() {
                    (ground[0][k], ground[1][k]) = (sc.1 - sc.0 * left, sc.0 + sc.1 * left);
                }
                let [dx, dy, x, y, s, d, grain] = ground;
                road.locate_row((cam.x, cam.y, row_tg), dx, dy, RowCoordinates { x, y, s, d });
                ground_grain(s, d, grain);
            }
            for col in 0..w {
                let p = row * w + col;
                let dir = self.ray(sc, row, col);
                let t_car = self.car_t[p];
                let mut g = EMPTY;
                let mut t_hit = f32::INFINITY;
                if dir[2] < -1e-6 {
                    let tg = row_tg;
                    if tg < t_car {
                        let [_, _, xs, ys, ss, ds, grains] = &self.ground_row;
                        let (gx, gy, s, d, grain) = (xs[col], ys[col], ss[col], ds[col], grains[col]);
                        let mut barrier = None;
                        if d.abs() > road.barrier_offset && d_cam.abs() < road.barrier_offset {
                            // Secant steps for the crossing of |d| = barrier_offset along the ray.
                            let target = road.barrier_offset * d.signum();
                            let (mut ta, mut da, mut tb, mut db) = (0.0f32, d_cam, tg, d);
                            let mut tc = tg;
                            for _ in 0..3 {
                                tc = ta + (tb - ta) * ((target - da) / (db - da)).clamp(0.0, 1.0);
                                let (_, dc) = road.locate_fast(cam.x + tc * dir[0], cam.y + tc * dir[1]);
                                if (dc - target).abs() < 0.01 {
                                    break;
                                }
                                if (dc - target) * (db - target) > 0.0 {
                                    (tb, db) = (tc, dc);
                                } else {
                                    (ta, da) = (tc, dc);
                                }
                            }
                            let z = cam.z + tc * dir[2];
                            if z <= road.barrier_height {
                                barrier = Some(tc);
                            }
                        }
                        if let Some(tb) = barrier.filter(|&tb| tb < t_car) {
                            let pos = [cam.x + tb * dir[0], cam.y + tb * dir[1], cam.z + tb * dir[2]];
                            let (sb, _, h) = road.locate(pos[0], pos[1]);
                            let side = -d.signum();
                            let post = fast_rem(sb, 4.0) < 0.25;
                            let rail = pos[2] > 0.35 && pos[2] < 0.7;
                            let a = if post {
                                0.12
                            } else if rail {
                                0.42
                            } else {
                                0.25
                            };
                            g.surface = Surface::Barrier;
                            g.pos = pos;
                            g.normal = [-h.sin() * side, h.cos() * side, 0.0];
                            g.albedo = [a, a, a * 1.02];
                            g.reflect = if rail { 0.15 } else { 0.02 };
                            t_hit = tb;
                        } else {
                            g.surface = Surface::Ground;
                            g.pos = [gx, gy, 0.0];
                            let ad = d.abs();
                            if ad > road.barrier_offset {
                                let n = value_noise(s * 0.2, d * 0.2);
                                g.albedo = [0.06 * grain * (0.7 + 0.6 * n), 0.11 * grain, 0.04 * grain];
                            } else {
                                let mut a = if ad > road.half_width { 0.12 } else { 0.085 } * grain;
                                let edge = (ad - road.half_width).abs() < 0.1;
                                let dash = fast_rem(s, 12.0) < 3.0 && lane_marks.iter().any(|&m| (d - m).abs() < 0.075);
                                if edge || dash {
                                    a = 0.6;
                                }
                                a *= 1.0 - 0.45 * wet;
                                g.reflect = 0.02 + 0.25 * wet;
                                if puddle_cut < 1.0 && value_noise(s * 0.35, d * 0.5) > puddle_cut {
                                    a *= 0.4;
                                    g.reflect = 0.55;
                                }
                                g.albedo = [a, a, a * 1.03];
                            }
                            t_hit = tg;
                        }
                    }
                }
                if t_car < t_hit {
                    let (index, face) = self.car_hit[p];
                    let car = &scene.cars[index as usize];
                    g = car_surface(
                        car,
                        index,
                        face,
                        [cam.x + t_car * dir[0], cam.y + t_car * dir[1], cam.z + t_car * dir[2]],
                    );
                    t_hit = t_car;
                }
                self.depth[p] = if g.surface == Surface::Sky { FAR } else { t_hit.min(FAR) };
                if g.surface == Surface::Sky {
                    g.pos = [cam.x + FAR * dir[0], cam.y + FAR * dir[1], cam.z + FAR * dir[2]];
                }
                self.surfaces[p] = g.surface;
                self.car_pixels[p] = matches!(g.surface, Surface::Car(_));
                self.gbuf[p] = g;
            }
        }
    }

    fn shadows(&mut self, scene: &Scene, atm: &Atmosphere) {
        let cam = scene.camera;
        let sun = atm.sun;
        for car in scene.cars {
            let o = car.obb;
            let reach = (car.height / sun[2].max(0.05)).min(25.0);
            let (ox, oy) = (-sun[0] * reach, -sun[1] * reach);
            let (s, c) = o.yaw.sin_cos();
            let (along, across) = (ox * c + oy * s, -ox * s + oy * c);
            let shadow = super::collision::Obb {
                x: o.x + 0.5 * ox,
                y: o.y + 0.5 * oy,
                yaw: o.yaw,
                half_length: o.half_length + 0.5 * along.abs(),
                half_width: o.half_width + 0.5 * across.abs(),
            };
            let pts: Vec<[f32; 3]> = shadow.corners().iter().map(|&(x, y)| [x, y, 0.0]).collect();
            let Some((r0, r1, c0, c1)) = self.screen_rect(&cam, &pts) else { continue };
            for row in r0..r1 {
                for col in c0..c1 {
                    let g = &mut self.gbuf[row * self.width + col];
                    if g.surface != Surface::Ground {
                        continue;
                    }
                    let (dx, dy) = (g.pos[0] - shadow.x, g.pos[1] - shadow.y);
                    let (a, b) = (dx * c + dy * s, -dx * s + dy * c);
                    if a.abs() < shadow.half_length && b.abs() < shadow.half_width {
                        g.sun_visible = 0.0;
                    }
                    let (ua, ub) =
                        ((g.pos[0] - o.x) * c + (g.pos[1] - o.y) * s, -(g.pos[0] - o.x) * s + (g.pos[1] - o.y) * c);
                    if ua.abs() < o.half_length + 0.3 && ub.abs() < o.half_width + 0.3 {
                        g.occlusion = 0.4;
                    }
                }
            }
        }
    }

    fn lamps(&mut self, scene: &Scene) {
        let cam = scene.camera;
        let (cos_outer, cos_inner) = (28f32.to_radians().cos(), 12f32.to_radians().cos());
        for lamp in scene.lights {
            let [lx, ly, lz] = lamp.position;
            let (ax, ay) = lamp.aim;
            let mut pts = vec![[lx, ly, 0.0]];
            for (ang, r) in [(-0.5f32, 1.0f32), (0.5, 1.0), (0.0, 1.0), (-0.5, 0.5), (0.5, 0.5)] {
                let (s, c) = ang.sin_cos();
                pts.push([lx + LAMP_RANGE * r * (ax * c - ay * s), ly + LAMP_RANGE * r * (ax * s + ay * c), 0.0]);
            }
            let Some((r0, r1, c0, c1)) = self.screen_rect(&cam, &pts) else { continue };
            let r0 = r0.saturating_sub(self.height / 6);
            for row in r0..r1 {
                for col in c0..c1 {
                    let g = &mut self.gbuf[row * self.width + col];
                    if g.surface == Surface::Sky {
                        continue;
                    }
                    let v = [g.pos[0] - lx, g.pos[1] - ly, g.pos[2] - lz];
                    let d2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
                    if !(1e-4..=LAMP_RANGE * LAMP_RANGE).contains(&d2) {
                        continue;
                    }
                    let dist = d2.sqrt();
                    let horiz = (v[0] * v[0] + v[1] * v[1]).sqrt().max(1e-4);
                    let mut spot = smoothstep(cos_outer, cos_inner, (v[0] * ax + v[1] * ay) / horiz);
                    if v[2] > 0.3 {
                        spot *= 0.15;
                    }
                    let incidence = (-(g.normal[0] * v[0] + g.normal[1] * v[1] + g.normal[2] * v[2]) / dist).max(0.0);
                    g.lamp_lux += lamp.intensity * spot * incidence / d2.max(1.0);
                }
            }
        }
    }

    /// Recompute the per-pixel [`RayLight`] when the camera height or the weather changed.
    fn refresh_ray_light(&mut self, z: f32, atm: &Atmosphere) {
        if self.ray_light_key == Some((z, *atm)) {
            return;
        }
        for (light, &[_, up, len, inv_len]) in self.ray_light.iter_mut().zip(&self.rays) {
            let unit_up = up * inv_len;
            let t = atm.sky_transmittance(z, unit_up);
            let gradient = atm.sky_gradient(unit_up);
            light.sky = std::array::from_fn(|k| gradient[k] * t + atm.fog_colour[k] * (1.0 - t));
            light.sky_transmittance = t;
            // The ground's depth as `trace_world` finds it (planar, capped at FAR), so the
            // distance and transmittance are the ones it would compute.
            light.ground_transmittance = if up < -1e-6 {
                let depth = (-z / up).min(GROUND_FAR).min(FAR);
                atm.transmittance(z, unit_up, depth * len)
            } else {
                1.0
            };
        }
        self.ray_light_key = Some((z, *atm));
    }

    #[allow(clippy::needless_range_loop)] // per-channel loops over parallel arrays
    fn resolve(&mut self, scene: &Scene, atm: &Atmosphere) {
        let cam = scene.camera;
        self.refresh_ray_light(cam.z, atm);
        let prev = scene.previous_camera;
        let prev_sc = prev.yaw.sin_cos();
        let sc = cam.yaw.sin_cos();
        let inv_pi = std::f32::consts::FRAC_1_PI;
        let lamp_colour = [1.0, 0.93, 0.82];
        for row in 0..self.height {
            for col in 0..self.width {
                let p = row * self.width + col;
                let g = self.gbuf[p];
                let dir = self.ray(sc, row, col);
                let [_, _, len, inv_len] = self.rays[p];
                let unit = [dir[0] * inv_len, dir[1] * inv_len, dir[2] * inv_len];
                let mut c;
                let mut world_motion = (0.0, 0.0);
                let light = self.ray_light[p];
                if g.surface == Surface::Sky {
                    c = light.sky;
                    let glow = atm.sun_glow(unit[0] * atm.sun[0] + unit[1] * atm.sun[1] + unit[2] * atm.sun[2]);
                    if glow > 0.0 {
                        for k in 0..3 {
                            c[k] += glow * SUN_TINT[k] * light.sky_transmittance;
                        }
                    }
                } else {
                    let n = g.normal;
                    let ndl = (n[0] * atm.sun[0] + n[1] * atm.sun[1] + n[2] * atm.sun[2]).max(0.0);
                    let sky_view = 0.5 + 0.5 * n[2];
                    let e = atm.sun_lux * ndl * g.sun_visible + atm.ambient_lux * sky_view * g.occlusion;
                    c = [0.0; 3];
                    for k in 0..3 {
                        c[k] = g.albedo[k] * inv_pi * (e + g.lamp_lux * lamp_colour[k]) + g.emissive[k];
                    }
                    // Dry asphalt's faint sheen (reflect < 0.03) is left out: wet road, puddles,
                    // glass and rails reflect the sky.
                    if g.reflect >= 0.03 {
                        let dn = unit[0] * n[0] + unit[1] * n[1] + unit[2] * n[2];
                        let r = [unit[0] - 2.0 * dn * n[0], unit[1] - 2.0 * dn * n[1], unit[2] - 2.0 * dn * n[2]];
                        let fresnel = g.reflect + (1.0 - g.reflect) * (1.0 + dn).max(0.0).powi(5) * g.reflect.min(0.5);
                        let s = atm.sky([r[0], r[1], r[2].abs()]);
                        for k in 0..3 {
                            c[k] = c[k] * (1.0 - fresnel * 0.5) + s[k] * fresnel;
                        }
                    }
                    let t = if g.surface == Surface::Ground {
                        light.ground_transmittance
                    } else {
                        atm.transmittance(cam.z, unit[2], self.depth[p] * len)
                    };
                    for k in 0..3 {
                        c[k] = c[k] * t + atm.fog_colour[k] * (1.0 - t);
                    }
                    if let Surface::Car(i) = g.surface {
                        let v = scene.cars[i as usize].velocity;
                        world_motion = (v.0 * scene.frame_dt, v.1 * scene.frame_dt);
                    }
                }
                self.radiance[p] = c;
                let before = [g.pos[0] - world_motion.0, g.pos[1] - world_motion.1, g.pos[2]];
                let (pc, pr, f) = self.project_with(&prev, prev_sc, before);
                self.motion[p] = if f > 0.2 { [col as f32 + 0.5 - pc, row as f32 + 0.5 - pr] } else { [0.0, 0.0] };
            }
        }
    }

    fn rain(&mut self, scene: &Scene, atm: &Atmosphere) {
        let w = &scene.weather;
        if w.precipitation <= 0.0 {
            return;
        }
        let mut state = scene.rain_seed | 1;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 40) as f32 / (1u64 << 24) as f32
        };
        let count = (0.0025 * (self.width * self.height) as f32 * w.precipitation / 100.0) as usize;
        let slant = 0.6 * w.wind_intensity / 100.0;
        let (dx, dy) = (slant.sin(), slant.cos());
        let lum = atm.fog_colour.iter().sum::<f32>() / 3.0 * 1.6 + 0.3;
        for _ in 0..count {
            let (x0, y0) = (next() * self.width as f32, next() * self.height as f32);
            let len = self.height as f32 * (0.04 + 0.06 * next());
            let steps = len.ceil() as usize;
            for k in 0..steps {
                let (x, y) = (x0 + dx * k as f32, y0 + dy * k as f32);
                if x < 0.0 || y < 0.0 || x >= self.width as f32 || y >= self.height as f32 {
                    break;
                }
                let px = &mut self.radiance[y as usize * self.width + x as usize];
                for v in px.iter_mut() {
                    *v = *v * 0.75 + lum * 0.25;
                }
            }
        }
    }
}

/// Shading inputs of a car's box at world point `pos` on `face` (0/1: rear/front, 2/3:
/// right/left, 4/5: bottom/top, in the car's frame).
fn car_surface(car: &SceneCar, index: u16, face: u8, pos: [f32; 3]) -> GPixel {
    let o = car.obb;
    let (s, c) = o.yaw.sin_cos();
    let local_normal = match face {
        0 => [-1.0, 0.0, 0.0],
        1 => [1.0, 0.0, 0.0],
        2 => [0.0, -1.0, 0.0],
        3 => [0.0, 1.0, 0.0],
        4 => [0.0, 0.0, -1.0],
        _ => [0.0, 0.0, 1.0],
    };
    let normal =
        [local_normal[0] * c - local_normal[1] * s, local_normal[0] * s + local_normal[1] * c, local_normal[2]];
    let ly = -(pos[0] - o.x) * s + (pos[1] - o.y) * c;
    let z = pos[2] / car.height;
    let mut g = GPixel { surface: Surface::Car(index), pos, normal, albedo: car.paint, reflect: 0.06, ..EMPTY };
    let side_face = face < 4;
    let lamp_band = (0.45..0.6).contains(&z) && ly.abs() > 0.55 * o.half_width;
    if pos[2] < 0.35 {
        g.albedo = [0.03; 3];
        g.reflect = 0.0;
    } else if side_face && (0.62..0.93).contains(&z) {
        g.albedo = [0.02, 0.025, 0.03];
        g.reflect = 0.25;
    } else if face == 0 && lamp_band {
        g.emissive = match (car.braking, car.lights_on) {
            (true, _) => [1500.0, 40.0, 20.0],
            (false, true) => [300.0, 8.0, 4.0],
            _ => [0.0; 3],
        };
        g.albedo = [0.25, 0.02, 0.02];
    } else if face == 1 && lamp_band {
        g.emissive = if car.lights_on { [20_000.0, 19_000.0, 17_000.0] } else { [0.0; 3] };
        g.albedo = [0.6; 3];
    }
    g
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::collision::Obb;
    use crate::road::{Road, RoadConfig};
    use crate::weather::preset;

    fn scene<'a>(road: &'a Road, cars: &'a [SceneCar]) -> Scene<'a> {
        let camera = CameraPose { x: 100.0, y: road.lane_centre(1), z: 1.5, yaw: 0.0 };
        Scene {
            road,
            camera,
            previous_camera: camera,
            frame_dt: 0.05,
            cars,
            lights: &[],
            weather: preset("ClearNoon").unwrap(),
            rain_seed: 1,
        }
    }

    #[test]
    fn depth_of_a_box_ahead_is_its_distance_and_ground_depth_is_analytic() {
        let road = Road::new(&RoadConfig::default());
        let mut r = Renderer::new(64, 64, 60.0, 0.0);
        let y = road.lane_centre(1);
        let car = SceneCar {
            id: 0,
            obb: Obb { x: 130.0, y, yaw: 0.0, half_length: 2.0, half_width: 1.0 },
            height: 4.0,
            paint: [0.5; 3],
            lights_on: false,
            braking: false,
            velocity: (0.0, 0.0),
        };
        let cars = [car];
        let sc = scene(&road, &cars);
        let atm = Atmosphere::new(&sc.weather, r.pixel_angle);
        r.render(&sc, &atm);
        // Centre pixels see the box's rear face at x = 128: 28 m ahead of the camera at x = 100.
        let centre = 31 * 64 + 31;
        assert!((r.depth[centre] - 28.0).abs() < 1e-3, "{}", r.depth[centre]);
        assert_eq!(r.surfaces[centre], Surface::Car(0));
        // Bottom row: ground at planar depth 1.5 / tan(angle below the axis).
        let v = (2.0 * (63.0 + 0.5) / 64.0 - 1.0) * (30f32.to_radians().tan());
        assert!((r.depth[63 * 64 + 5] - 1.5 / v).abs() < 1e-3);
        assert_eq!(r.depth[0], FAR, "top-left is sky");
    }

    #[test]
    fn a_pitched_camera_sees_the_ground_nearer_and_projects_its_optical_axis_to_the_centre() {
        let road = Road::new(&RoadConfig::default());
        let pitch = 20f32;
        let mut r = Renderer::new(64, 64, 60.0, pitch);
        let sc = scene(&road, &[]);
        let atm = Atmosphere::new(&sc.weather, r.pixel_angle);
        r.render(&sc, &atm);
        // Row 63's ray is `pitch` plus its angle below the axis under the horizon; its depth is
        // the level distance to the ground it meets.
        let below = ((2.0 * (63.0 + 0.5) / 64.0 - 1.0) * 30f32.to_radians().tan()).atan();
        let want = 1.5 / (pitch.to_radians() + below).tan();
        assert!((r.depth[63 * 64 + 5] - want).abs() < 1e-3, "{} vs {want}", r.depth[63 * 64 + 5]);
        // The top row, 30 deg above the axis, is 10 deg above the horizon: sky.
        assert_eq!(r.depth[5], FAR);
        // A point 10 m along the optical axis lands in the middle of the frame.
        let cam = sc.camera;
        let (s, c) = pitch.to_radians().sin_cos();
        let (col, row, fwd) = r.project(&cam, [cam.x + 10.0 * c, cam.y, cam.z - 10.0 * s]);
        assert!(
            (col - 32.0).abs() < 1e-3 && (row - 32.0).abs() < 1e-3 && (fwd - 10.0).abs() < 1e-3,
            "{col} {row} {fwd}"
        );
        // Projection inverts the stored rays: the ground point of pixel (40, 20) projects back to it.
        let p = 40 * 64 + 20;
        let dir = r.ray((0.0, 1.0), 40, 20);
        let t = r.depth[p];
        let (col, row, _) = r.project(&cam, [cam.x + t * dir[0], cam.y + t * dir[1], cam.z + t * dir[2]]);
        assert!((col - 20.5).abs() < 1e-2 && (row - 40.5).abs() < 1e-2, "{col} {row}");
    }

    #[test]
    fn pitch_zero_is_the_level_camera_bit_for_bit() {
        let level = Renderer::new(48, 32, 60.0, 0.0);
        // The level camera's rays as they were computed before the pitch existed.
        // (black_box: a constant-folded tan may round differently from the run-time one.)
        let tan_x = (std::hint::black_box(60f32).to_radians() * 0.5).tan();
        let tan_y = tan_x * 32.0 / 48.0;
        for (p, &[left, up, len, inv]) in level.rays.iter().enumerate() {
            let l = -(2.0 * ((p % 48) as f32 + 0.5) / 48.0 - 1.0) * tan_x;
            let u = -(2.0 * ((p / 48) as f32 + 0.5) / 32.0 - 1.0) * tan_y;
            let n = (1.0 + l * l + u * u).sqrt();
            assert_eq!([left, up, len, inv].map(f32::to_bits), [l, u, n, 1.0 / n].map(f32::to_bits));
        }
    }
}
