//! The shapes of a dm_control scene (MuJoCo geoms) at their current poses, and ray intersection
//! with each: plane (finite or infinite), sphere, capsule and box, all exact.

/// A 3-vector.
pub type Vec3 = [f32; 3];

/// `a . b`.
pub fn dot(a: Vec3, b: Vec3) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// `a + s b`.
pub fn add_scaled(a: Vec3, s: f32, b: Vec3) -> Vec3 {
    [a[0] + s * b[0], a[1] + s * b[1], a[2] + s * b[2]]
}

/// `a - b`.
pub fn sub(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// `v / |v|` (the zero vector stays zero).
pub fn normalise(v: Vec3) -> Vec3 {
    let n = dot(v, v).sqrt();
    if n > 0.0 { [v[0] / n, v[1] / n, v[2] / n] } else { v }
}

/// A geom's shape in its own frame (MuJoCo's `geom_size` conventions).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    /// The local z = 0 plane, normal +z; `half_x` / `half_y` of 0 mean unbounded (MuJoCo's size 0).
    Plane {
        /// Half extent along local x (0: infinite).
        half_x: f32,
        /// Half extent along local y (0: infinite).
        half_y: f32,
    },
    /// A sphere about the origin.
    Sphere {
        /// Radius.
        radius: f32,
    },
    /// A capsule along local z: a cylinder of `2 half_length` capped by two hemispheres.
    Capsule {
        /// Radius.
        radius: f32,
        /// Half length of the cylinder part.
        half_length: f32,
    },
    /// A box with half extents along local x, y, z.
    Box {
        /// Half extents.
        half: Vec3,
    },
}

/// A geom at its current pose, with its colour.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Geom {
    /// The shape.
    pub shape: Shape,
    /// World position of the geom frame.
    pub pos: Vec3,
    /// Orientation, row-major 3x3 (MuJoCo's `geom_xmat`): column k is local axis k in world.
    pub rot: [f32; 9],
    /// Base colour in [0, 1] (the material's rgba).
    pub rgb: Vec3,
    /// Draw dm_control's checker texture (the `grid` material) instead of the flat colour.
    pub checker: bool,
}

/// Where a ray meets a geom.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Ray parameter (distance when the direction is a unit vector).
    pub t: f32,
    /// Unit surface normal in world coordinates, facing the ray's origin side for planes.
    pub normal: Vec3,
    /// The hit point in the geom's frame (texture coordinates for planes).
    pub local: Vec3,
}

impl Geom {
    /// World vector -> local frame: `R^T v`.
    pub fn local_vector(&self, v: Vec3) -> Vec3 {
        let r = &self.rot;
        [
            r[0] * v[0] + r[3] * v[1] + r[6] * v[2],
            r[1] * v[0] + r[4] * v[1] + r[7] * v[2],
            r[2] * v[0] + r[5] * v[1] + r[8] * v[2],
        ]
    }

    /// Local vector -> world: `R v`.
    pub fn world_vector(&self, v: Vec3) -> Vec3 {
        let r = &self.rot;
        [
            r[0] * v[0] + r[1] * v[1] + r[2] * v[2],
            r[3] * v[0] + r[4] * v[1] + r[5] * v[2],
            r[6] * v[0] + r[7] * v[1] + r[8] * v[2],
        ]
    }

    /// A radius about `pos` that contains the whole geom (infinite for planes).
    pub fn bounding_radius(&self) -> f32 {
        match self.shape {
            Shape::Plane { .. } => f32::INFINITY,
            Shape::Sphere { radius } => radius,
            Shape::Capsule { radius, half_length } => radius + half_length,
            Shape::Box { half } => dot(half, half).sqrt(),
        }
    }

    /// The nearest intersection with `t` in `(t_min, t_max)` of the ray `origin + t dir`.
    pub fn intersect(&self, origin: Vec3, dir: Vec3, t_min: f32, t_max: f32) -> Option<Hit> {
        let o = self.local_vector(sub(origin, self.pos));
        let d = self.local_vector(dir);
        let (t, n_local) = match self.shape {
            Shape::Plane { half_x, half_y } => {
                if d[2].abs() < 1e-12 {
                    return None;
                }
                let t = -o[2] / d[2];
                let p = add_scaled(o, t, d);
                if (half_x > 0.0 && p[0].abs() > half_x) || (half_y > 0.0 && p[1].abs() > half_y) {
                    return None;
                }
                (t, [0.0, 0.0, if o[2] >= 0.0 { 1.0 } else { -1.0 }])
            }
            Shape::Sphere { radius } => {
                let t = sphere_t(o, d, [0.0; 3], radius, t_min)?;
                (t, add_scaled(o, t, d))
            }
            Shape::Capsule { radius, half_length } => capsule(o, d, radius, half_length, t_min)?,
            Shape::Box { half } => cuboid(o, d, half, t_min)?,
        };
        if !(t > t_min && t < t_max) {
            return None;
        }
        Some(Hit { t, normal: normalise(self.world_vector(n_local)), local: add_scaled(o, t, d) })
    }
}

/// Smallest root `t > t_min` of `|o + t d - c|^2 = r^2`.
fn sphere_t(o: Vec3, d: Vec3, c: Vec3, r: f32, t_min: f32) -> Option<f32> {
    let oc = sub(o, c);
    let a = dot(d, d);
    let b = dot(oc, d);
    let disc = b * b - a * (dot(oc, oc) - r * r);
    if disc < 0.0 {
        return None;
    }
    let s = disc.sqrt();
    let t0 = (-b - s) / a;
    if t0 > t_min {
        return Some(t0);
    }
    let t1 = (-b + s) / a;
    (t1 > t_min).then_some(t1)
}

/// Capsule along z in local coordinates: nearest of the side and the two caps; the local normal.
fn capsule(o: Vec3, d: Vec3, r: f32, h: f32, t_min: f32) -> Option<(f32, Vec3)> {
    let mut best: Option<(f32, Vec3)> = None;
    // Infinite cylinder x^2 + y^2 = r^2, kept where |z| <= h.
    let a = d[0] * d[0] + d[1] * d[1];
    if a > 1e-12 {
        let b = o[0] * d[0] + o[1] * d[1];
        let c = o[0] * o[0] + o[1] * o[1] - r * r;
        let disc = b * b - a * c;
        if disc >= 0.0 {
            let s = disc.sqrt();
            for t in [(-b - s) / a, (-b + s) / a] {
                if t > t_min {
                    let z = o[2] + t * d[2];
                    if z.abs() <= h {
                        let p = add_scaled(o, t, d);
                        best = Some((t, [p[0], p[1], 0.0]));
                        break;
                    }
                }
            }
        }
    }
    for cz in [-h, h] {
        let c = [0.0, 0.0, cz];
        if let Some(t) = sphere_t(o, d, c, r, t_min)
            && best.is_none_or(|(bt, _)| t < bt)
        {
            best = Some((t, sub(add_scaled(o, t, d), c)));
        }
    }
    best
}

/// Box with half extents `half` (slab method); the local normal of the face hit.
fn cuboid(o: Vec3, d: Vec3, half: Vec3, t_min: f32) -> Option<(f32, Vec3)> {
    let (mut t_near, mut t_far) = (f32::NEG_INFINITY, f32::INFINITY);
    let (mut axis_near, mut axis_far) = (0, 0);
    for k in 0..3 {
        if d[k].abs() < 1e-12 {
            if o[k].abs() > half[k] {
                return None;
            }
            continue;
        }
        let (mut t0, mut t1) = ((-half[k] - o[k]) / d[k], (half[k] - o[k]) / d[k]);
        if t0 > t1 {
            std::mem::swap(&mut t0, &mut t1);
        }
        if t0 > t_near {
            t_near = t0;
            axis_near = k;
        }
        if t1 < t_far {
            t_far = t1;
            axis_far = k;
        }
        if t_near > t_far {
            return None;
        }
    }
    let (t, k) = if t_near > t_min { (t_near, axis_near) } else { (t_far, axis_far) };
    if t <= t_min {
        return None;
    }
    let mut n = [0.0; 3];
    n[k] = if o[k] + t * d[k] > 0.0 { 1.0 } else { -1.0 };
    Some((t, n))
}

#[cfg(test)]
mod tests {
    use super::*;

    const IDENTITY: [f32; 9] = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];

    fn geom(shape: Shape, pos: Vec3) -> Geom {
        Geom { shape, pos, rot: IDENTITY, rgb: [1.0; 3], checker: false }
    }

    #[test]
    fn capsule_side_and_caps_are_hit_at_the_analytic_distance() {
        let c = geom(Shape::Capsule { radius: 0.5, half_length: 1.0 }, [0.0, 0.0, 0.0]);
        // Along -x at z = 0.3: the side at x = 0.5.
        let hit = c.intersect([5.0, 0.0, 0.3], [-1.0, 0.0, 0.0], 0.0, 100.0).unwrap();
        assert!((hit.t - 4.5).abs() < 1e-5 && (hit.normal[0] - 1.0).abs() < 1e-5);
        // Down the axis from above: the top cap at z = 1.5.
        let hit = c.intersect([0.0, 0.0, 4.0], [0.0, 0.0, -1.0], 0.0, 100.0).unwrap();
        assert!((hit.t - 2.5).abs() < 1e-5 && (hit.normal[2] - 1.0).abs() < 1e-5);
        // Past the side.
        assert!(c.intersect([5.0, 0.6, 0.0], [-1.0, 0.0, 0.0], 0.0, 100.0).is_none());
    }

    #[test]
    fn rotated_capsule_uses_its_frame() {
        // Capsule axis along world x (local z -> world x): columns are local axes.
        let rot = [0.0, 0.0, 1.0, 0.0, 1.0, 0.0, -1.0, 0.0, 0.0];
        let c = Geom { rot, ..geom(Shape::Capsule { radius: 0.1, half_length: 1.0 }, [0.0; 3]) };
        // A ray down at x = 0.9 meets the cylinder top at z = 0.1.
        let hit = c.intersect([0.9, 0.0, 2.0], [0.0, 0.0, -1.0], 0.0, 100.0).unwrap();
        assert!((hit.t - 1.9).abs() < 1e-5, "t = {}", hit.t);
    }

    #[test]
    fn box_plane_and_sphere_distances() {
        let b = geom(Shape::Box { half: [1.0, 2.0, 3.0] }, [10.0, 0.0, 0.0]);
        let hit = b.intersect([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], 0.0, 100.0).unwrap();
        assert!((hit.t - 9.0).abs() < 1e-5 && (hit.normal[0] + 1.0).abs() < 1e-5);
        let s = geom(Shape::Sphere { radius: 2.0 }, [0.0, 0.0, -10.0]);
        assert!((s.intersect([0.0; 3], [0.0, 0.0, -1.0], 0.0, 100.0).unwrap().t - 8.0).abs() < 1e-5);
        let p = geom(Shape::Plane { half_x: 1.0, half_y: 0.0 }, [0.0, 0.0, 0.0]);
        let d = normalise([0.5, 0.0, -1.0]);
        let hit = p.intersect([0.0, 0.0, 1.0], d, 0.0, 100.0).unwrap();
        assert!((hit.t - 1.25f32.sqrt()).abs() < 1e-5);
        // Beyond the finite half extent along x.
        assert!(p.intersect([0.0, 0.0, 1.0], normalise([2.0, 0.0, -1.0]), 0.0, 100.0).is_none());
    }
}
