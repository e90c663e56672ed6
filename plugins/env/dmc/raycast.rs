//! A software ray caster with dm_control's look: the skybox gradient, the checker floor with its
//! 0.2 reflectance, MuJoCo's headlight (ambient 0.4, diffuse 0.8) plus the model's tracking light
//! with shadows, and exact depth as dm_control reports it (distance along the camera axis,
//! background at the far plane).

use super::geometry::{Geom, Shape, Vec3, add_scaled, dot, normalise, sub};

/// A pinhole camera (MuJoCo conventions: looks along its frame's -z, y up).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// World position (`cam_xpos`).
    pub pos: Vec3,
    /// Orientation, row-major 3x3 (`cam_xmat`): columns are the camera's x (right), y (up), z (back).
    pub rot: [f32; 9],
    /// Vertical field of view, degrees (`cam_fovy`; 45 for dm_control's cameras).
    pub fovy_degrees: f32,
}

impl Camera {
    fn axis(&self, k: usize) -> Vec3 {
        [self.rot[k], self.rot[3 + k], self.rot[6 + k]]
    }

    /// The unit ray through the centre of pixel (`row`, `col`) of a `width x height` image, row 0 at the top.
    pub fn ray(&self, row: usize, col: usize, width: usize, height: usize) -> Vec3 {
        let tan = (self.fovy_degrees.to_radians() * 0.5).tan();
        let aspect = width as f32 / height as f32;
        let x = (2.0 * (col as f32 + 0.5) / width as f32 - 1.0) * tan * aspect;
        let y = (1.0 - 2.0 * (row as f32 + 0.5) / height as f32) * tan;
        let (right, up, back) = (self.axis(0), self.axis(1), self.axis(2));
        normalise([
            x * right[0] + y * up[0] - back[0],
            x * right[1] + y * up[1] - back[1],
            x * right[2] + y * up[2] - back[2],
        ])
    }

    /// The viewing direction (`-z` of the camera frame).
    pub fn forward(&self) -> Vec3 {
        let b = self.axis(2);
        [-b[0], -b[1], -b[2]]
    }
}

/// A spot light (MuJoCo's default light: diffuse 0.7, specular 0.3, cutoff 45 deg, exponent 10).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpotLight {
    /// World position (`light_xpos`).
    pub pos: Vec3,
    /// Unit direction it points (`light_xdir`).
    pub dir: Vec3,
}

/// Everything one frame needs.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    /// The geoms at their current poses.
    pub geoms: Vec<Geom>,
    /// The camera.
    pub camera: Camera,
    /// The model's lights (shadow-casting spots).
    pub lights: Vec<SpotLight>,
    /// The far plane, m (dm_control: 50 x the model's extent); background depth.
    pub far: f32,
}

/// dm_control's look (`common/visual.xml`, `skybox.xml`, `materials.xml`).
pub mod look {
    /// Headlight ambient.
    pub const HEADLIGHT_AMBIENT: f32 = 0.4;
    /// Headlight diffuse.
    pub const HEADLIGHT_DIFFUSE: f32 = 0.8;
    /// Headlight specular.
    pub const HEADLIGHT_SPECULAR: f32 = 0.1;
    /// A model light's diffuse (MuJoCo default).
    pub const LIGHT_DIFFUSE: f32 = 0.7;
    /// A model light's specular (MuJoCo default).
    pub const LIGHT_SPECULAR: f32 = 0.3;
    /// Spot cutoff, degrees (MuJoCo default).
    pub const LIGHT_CUTOFF_DEGREES: f32 = 45.0;
    /// Spot exponent (MuJoCo default).
    pub const LIGHT_EXPONENT: i32 = 10;
    /// Material specular (MuJoCo default 0.5).
    pub const MATERIAL_SPECULAR: f32 = 0.5;
    /// Phong exponent of MuJoCo's default shininess 0.5 (x 128).
    pub const SHININESS_EXPONENT: i32 = 64;
    /// Skybox gradient: zenith colour (rgb1).
    pub const SKY_TOP: [f32; 3] = [0.4, 0.6, 0.8];
    /// Skybox gradient: nadir colour (rgb2).
    pub const SKY_BOTTOM: [f32; 3] = [0.0, 0.0, 0.0];
    /// Floor checker, first colour.
    pub const CHECKER_A: [f32; 3] = [0.1, 0.2, 0.3];
    /// Floor checker, second colour.
    pub const CHECKER_B: [f32; 3] = [0.2, 0.3, 0.4];
    /// Checker squares per metre (a 2x2 checker texture repeated once per metre).
    pub const CHECKER_PER_METRE: f32 = 2.0;
    /// Floor reflectance.
    pub const FLOOR_REFLECTANCE: f32 = 0.2;
}

/// Output of one render: `rgb` planar `[3, H, W]` in 0..=255 (rounded to 8-bit levels) and
/// `depth` `[H, W]` in metres along the camera axis.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Frame {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// `3 * H * W` values, channel-major.
    pub rgb: Vec<f32>,
    /// `H * W` metres.
    pub depth: Vec<f32>,
}

const T_MIN: f32 = 1e-4;

struct Nearest {
    index: usize,
    hit: super::geometry::Hit,
}

/// The bodies' bounding sphere (everything but planes), to skip most rays cheaply.
fn bodies_bound(geoms: &[Geom]) -> Option<(Vec3, f32)> {
    let bodies: Vec<&Geom> = geoms.iter().filter(|g| !matches!(g.shape, Shape::Plane { .. })).collect();
    if bodies.is_empty() {
        return None;
    }
    let n = bodies.len() as f32;
    let mut c = [0.0; 3];
    for g in &bodies {
        c = add_scaled(c, 1.0 / n, g.pos);
    }
    let r = bodies.iter().map(|g| dot(sub(g.pos, c), sub(g.pos, c)).sqrt() + g.bounding_radius()).fold(0.0, f32::max);
    Some((c, r))
}

/// Whether the ray can meet the sphere (c, r) before `t_max`.
fn may_hit(origin: Vec3, dir: Vec3, (c, r): (Vec3, f32), t_max: f32) -> bool {
    let oc = sub(c, origin);
    let along = dot(oc, dir);
    let closest2 = dot(oc, oc) - along * along;
    closest2 <= r * r && along + r > 0.0 && along - r < t_max
}

fn nearest(
    geoms: &[Geom],
    bound: Option<(Vec3, f32)>,
    origin: Vec3,
    dir: Vec3,
    t_max: f32,
    planes: bool,
) -> Option<Nearest> {
    let bodies = bound.is_some_and(|b| may_hit(origin, dir, b, t_max));
    let mut best: Option<Nearest> = None;
    for (index, g) in geoms.iter().enumerate() {
        let is_plane = matches!(g.shape, Shape::Plane { .. });
        if (is_plane && !planes) || (!is_plane && !bodies) {
            continue;
        }
        let limit = best.as_ref().map_or(t_max, |b| b.hit.t);
        if !is_plane && !may_hit(origin, dir, (g.pos, g.bounding_radius()), limit) {
            continue;
        }
        if let Some(hit) = g.intersect(origin, dir, T_MIN, limit) {
            best = Some(Nearest { index, hit });
        }
    }
    best
}

fn sky(dir: Vec3) -> Vec3 {
    // Linear in elevation: zenith rgb1, nadir rgb2.
    let t = dir[2].clamp(-1.0, 1.0).asin() / std::f32::consts::PI + 0.5;
    let (a, b) = (look::SKY_TOP, look::SKY_BOTTOM);
    [b[0] + t * (a[0] - b[0]), b[1] + t * (a[1] - b[1]), b[2] + t * (a[2] - b[2])]
}

fn albedo(g: &Geom, local: Vec3) -> Vec3 {
    if g.checker {
        let u = (local[0] * look::CHECKER_PER_METRE).floor() as i64;
        let v = (local[1] * look::CHECKER_PER_METRE).floor() as i64;
        if (u + v).rem_euclid(2) == 0 { look::CHECKER_A } else { look::CHECKER_B }
    } else {
        g.rgb
    }
}

fn powi(x: f32, n: i32) -> f32 {
    x.max(0.0).powi(n)
}

/// Phong shading at a surface point seen along `view_dir` (unit, from the eye).
fn shade(scene: &Scene, bound: Option<(Vec3, f32)>, g: &Geom, point: Vec3, normal: Vec3, view_dir: Vec3) -> Vec3 {
    let base = albedo(g, g.local_vector(sub(point, g.pos)));
    let to_eye = [-view_dir[0], -view_dir[1], -view_dir[2]];
    let n = if dot(normal, to_eye) < 0.0 { [-normal[0], -normal[1], -normal[2]] } else { normal };
    // Headlight: a directional light shining along the camera's view.
    let head = normalise([-scene.camera.forward()[0], -scene.camera.forward()[1], -scene.camera.forward()[2]]);
    let nl = dot(n, head).max(0.0);
    let mut diffuse = look::HEADLIGHT_AMBIENT + look::HEADLIGHT_DIFFUSE * nl;
    let half = normalise(add_scaled(head, 1.0, to_eye));
    let mut specular = look::HEADLIGHT_SPECULAR * powi(dot(n, half), look::SHININESS_EXPONENT);
    let cos_cutoff = look::LIGHT_CUTOFF_DEGREES.to_radians().cos();
    for light in &scene.lights {
        let to_light = sub(light.pos, point);
        let dist = dot(to_light, to_light).sqrt();
        let l = normalise(to_light);
        let spot = dot([-l[0], -l[1], -l[2]], light.dir);
        if spot < cos_cutoff {
            continue;
        }
        let nl = dot(n, l);
        if nl <= 0.0 {
            continue;
        }
        let origin = add_scaled(point, 1e-3, n);
        if nearest(&scene.geoms, bound, origin, l, dist, false).is_some() {
            continue;
        }
        let k = powi(spot, look::LIGHT_EXPONENT);
        diffuse += k * look::LIGHT_DIFFUSE * nl;
        let half = normalise(add_scaled(l, 1.0, to_eye));
        specular += k * look::LIGHT_SPECULAR * powi(dot(n, half), look::SHININESS_EXPONENT);
    }
    let s = look::MATERIAL_SPECULAR * specular;
    [base[0] * diffuse + s, base[1] * diffuse + s, base[2] * diffuse + s]
}

/// The colour seen along the unit ray, and the ray distance to the first surface (infinity for the sky).
fn trace(scene: &Scene, bound: Option<(Vec3, f32)>, origin: Vec3, dir: Vec3) -> (Vec3, f32) {
    let Some(first) = nearest(&scene.geoms, bound, origin, dir, f32::INFINITY, true) else {
        return (sky(dir), f32::INFINITY);
    };
    let g = &scene.geoms[first.index];
    let point = add_scaled(origin, first.hit.t, dir);
    let mut colour = shade(scene, bound, g, point, first.hit.normal, dir);
    if g.checker {
        // One mirror bounce off the floor, bodies only.
        let n = first.hit.normal;
        let mirrored = add_scaled(dir, -2.0 * dot(dir, n), n);
        let from = add_scaled(point, 1e-3, n);
        if let Some(r) = nearest(&scene.geoms, bound, from, mirrored, f32::INFINITY, false) {
            let rg = &scene.geoms[r.index];
            let rp = add_scaled(from, r.hit.t, mirrored);
            let seen = shade(scene, bound, rg, rp, r.hit.normal, mirrored);
            let k = look::FLOOR_REFLECTANCE;
            for c in 0..3 {
                colour[c] = (1.0 - k) * colour[c] + k * seen[c];
            }
        }
    }
    (colour, first.hit.t)
}

/// Render `scene` into `frame` (resized to `width x height`).
pub fn render(scene: &Scene, width: usize, height: usize, frame: &mut Frame) {
    let n = width * height;
    frame.width = width;
    frame.height = height;
    frame.rgb.resize(3 * n, 0.0);
    frame.depth.resize(n, 0.0);
    let bound = bodies_bound(&scene.geoms);
    let forward = scene.camera.forward();
    for row in 0..height {
        for col in 0..width {
            let dir = scene.camera.ray(row, col, width, height);
            let (colour, t) = trace(scene, bound, scene.camera.pos, dir);
            let p = row * width + col;
            for (c, v) in colour.iter().enumerate() {
                frame.rgb[c * n + p] = (v.clamp(0.0, 1.0) * 255.0).round();
            }
            frame.depth[p] = if t.is_finite() { (t * dot(dir, forward)).min(scene.far) } else { scene.far };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// dm_control's side camera at the origin height 0.7 m, 3 m back, looking along +y.
    fn side_camera() -> Camera {
        Camera { pos: [0.0, -3.0, 0.7], rot: [1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0], fovy_degrees: 45.0 }
    }

    fn floor() -> Geom {
        Geom {
            shape: Shape::Plane { half_x: 0.0, half_y: 0.0 },
            pos: [0.0; 3],
            rot: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            rgb: [1.0; 3],
            checker: true,
        }
    }

    #[test]
    fn floor_depth_is_the_analytic_ray_plane_distance_along_the_axis() {
        let scene = Scene { geoms: vec![floor()], camera: side_camera(), lights: vec![], far: 100.0 };
        let (w, h) = (32, 24);
        let mut frame = Frame::default();
        render(&scene, w, h, &mut frame);
        let mut floor_pixels = 0;
        for row in 0..h {
            for col in 0..w {
                let dir = scene.camera.ray(row, col, w, h);
                let depth = frame.depth[row * w + col];
                if dir[2] < -1e-3 {
                    // Ray-plane: t = -z0 / dz; depth = t * (dir . forward), forward = +y.
                    let t = -0.7 / dir[2];
                    let expected = (t * dir[1]).min(100.0);
                    assert!((depth - expected).abs() < 1e-4 * expected.max(1.0), "({row},{col}) {depth} vs {expected}");
                    floor_pixels += 1;
                } else {
                    assert_eq!(depth, 100.0, "sky pixel ({row},{col}) is at the far plane");
                }
            }
        }
        assert!(floor_pixels >= w * h / 3, "the lower half sees the floor ({floor_pixels} px)");
    }

    #[test]
    fn a_body_in_front_is_nearer_than_the_floor_and_lit() {
        let body = Geom {
            shape: Shape::Capsule { radius: 0.2, half_length: 0.5 },
            pos: [0.0, 0.0, 0.7],
            rot: [0.0, 0.0, 1.0, 0.0, 1.0, 0.0, -1.0, 0.0, 0.0],
            rgb: [0.7, 0.5, 0.3],
            checker: false,
        };
        let scene = Scene { geoms: vec![floor(), body], camera: side_camera(), lights: vec![], far: 100.0 };
        let (w, h) = (33, 33);
        let mut frame = Frame::default();
        render(&scene, w, h, &mut frame);
        let centre = 16 * w + 16;
        // The capsule's near side is at y = -0.2: depth 2.8 m along the axis.
        assert!((frame.depth[centre] - 2.8).abs() < 1e-3, "{}", frame.depth[centre]);
        // Facing the headlight: ambient 0.4 + diffuse 0.8 saturate red (0.7 * 1.2 = 0.84 plus specular).
        assert!(frame.rgb[centre] > 200.0 && frame.rgb[2 * w * h + centre] < frame.rgb[centre]);
    }

    #[test]
    fn shadows_darken_the_floor_under_a_body() {
        let body = Geom {
            shape: Shape::Sphere { radius: 0.3 },
            pos: [0.0, 0.0, 0.6],
            rot: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            rgb: [0.7, 0.5, 0.3],
            checker: false,
        };
        let light = SpotLight { pos: [0.0, 0.0, 2.7], dir: [0.0, 0.0, -1.0] };
        let cam =
            Camera { pos: [0.0, 0.0, 5.0], rot: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0], fovy_degrees: 45.0 };
        let bodies = Scene { geoms: vec![floor(), body], camera: cam, lights: vec![light], far: 100.0 };
        let point = [0.0, 0.0, 0.0];
        let under =
            shade(&bodies, bodies_bound(&bodies.geoms), &bodies.geoms[0], point, [0.0, 0.0, 1.0], [0.0, 0.0, -1.0]);
        let open = Scene { geoms: vec![floor()], ..bodies.clone() };
        let lit = shade(&open, None, &open.geoms[0], point, [0.0, 0.0, 1.0], [0.0, 0.0, -1.0]);
        assert!(under[2] < lit[2] * 0.8, "shadow {under:?} vs lit {lit:?}");
    }
}
