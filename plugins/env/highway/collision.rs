//! Collisions between oriented boxes: a bounding-circle reject, then the separating-axis test
//! on the two rectangles (highway-env's method), and the impulse of an inelastic contact.

/// An oriented rectangle on the ground plane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Obb {
    /// Centre x (m).
    pub x: f32,
    /// Centre y (m).
    pub y: f32,
    /// Heading (rad).
    pub yaw: f32,
    /// Half length (m).
    pub half_length: f32,
    /// Half width (m).
    pub half_width: f32,
}

/// Where two boxes touch: the unit normal from `b` toward `a` and the overlap depth along it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    /// Normal x.
    pub nx: f32,
    /// Normal y.
    pub ny: f32,
    /// Penetration depth (m).
    pub depth: f32,
}

impl Obb {
    fn axes(&self) -> [(f32, f32); 2] {
        let (s, c) = self.yaw.sin_cos();
        [(c, s), (-s, c)]
    }

    /// Half extent of the box projected on unit axis `(ax, ay)`.
    fn radius_on(&self, ax: f32, ay: f32) -> f32 {
        let [(ux, uy), (vx, vy)] = self.axes();
        self.half_length * (ux * ax + uy * ay).abs() + self.half_width * (vx * ax + vy * ay).abs()
    }

    /// The contact if the boxes overlap (separating-axis test over both boxes' axes).
    pub fn overlap(&self, other: &Obb) -> Option<Contact> {
        let (dx, dy) = (self.x - other.x, self.y - other.y);
        let r = self.half_length.hypot(self.half_width) + other.half_length.hypot(other.half_width);
        if dx * dx + dy * dy > r * r {
            return None;
        }
        let mut best = Contact { nx: 0.0, ny: 0.0, depth: f32::INFINITY };
        for (ax, ay) in self.axes().into_iter().chain(other.axes()) {
            let dist = dx * ax + dy * ay;
            let depth = self.radius_on(ax, ay) + other.radius_on(ax, ay) - dist.abs();
            if depth <= 0.0 {
                return None;
            }
            if depth < best.depth {
                let sign = if dist >= 0.0 { 1.0 } else { -1.0 };
                best = Contact { nx: ax * sign, ny: ay * sign, depth };
            }
        }
        Some(best)
    }

    /// The four corners.
    pub fn corners(&self) -> [(f32, f32); 4] {
        let [(ux, uy), (vx, vy)] = self.axes();
        let (l, w) = (self.half_length, self.half_width);
        [(l, w), (l, -w), (-l, -w), (-l, w)].map(|(a, b)| (self.x + a * ux + b * vx, self.y + a * uy + b * vy))
    }
}

/// Magnitude (N s) of the impulse that stops two bodies approaching along `normal` (unit, from b
/// to a), with restitution `e`: `J = -(1 + e) v_rel . n / (1/m_a + 1/m_b)`; 0 when separating.
/// `mass_b = f32::INFINITY` is an immovable barrier.
pub fn impulse(mass_a: f32, mass_b: f32, va: (f32, f32), vb: (f32, f32), normal: (f32, f32), e: f32) -> f32 {
    let vn = (va.0 - vb.0) * normal.0 + (va.1 - vb.1) * normal.1;
    if vn >= 0.0 {
        return 0.0;
    }
    -(1.0 + e) * vn / (1.0 / mass_a + 1.0 / mass_b)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn car(x: f32, y: f32, yaw: f32) -> Obb {
        Obb { x, y, yaw, half_length: 2.3, half_width: 0.95 }
    }

    #[test]
    fn separating_axis_finds_overlaps_and_gaps() {
        assert!(car(0.0, 0.0, 0.0).overlap(&car(4.5, 0.0, 0.0)).is_some());
        assert!(car(0.0, 0.0, 0.0).overlap(&car(4.7, 0.0, 0.0)).is_none());
        // Rotated 90 deg: length becomes width; the bounding circles overlap but the boxes do not.
        assert!(car(0.0, 0.0, 0.0).overlap(&car(3.3, 0.0, std::f32::consts::FRAC_PI_2)).is_none());
        let c = car(0.0, 0.0, 0.0).overlap(&car(4.0, 0.5, 0.0)).unwrap();
        assert!((c.nx + 1.0).abs() < 1e-6 && (c.depth - 0.6).abs() < 1e-5, "{c:?}");
    }

    #[test]
    fn impulse_of_a_plastic_head_on_impact_is_reduced_mass_times_speed() {
        let j = impulse(1800.0, 1500.0, (20.0, 0.0), (0.0, 0.0), (-1.0, 0.0), 0.0);
        assert!((j - 1800.0 * 1500.0 / 3300.0 * 20.0).abs() < 1e-2);
        assert_eq!(impulse(1800.0, 1500.0, (-1.0, 0.0), (0.0, 0.0), (-1.0, 0.0), 0.0), 0.0);
        assert!((impulse(1000.0, f32::INFINITY, (0.0, -3.0), (0.0, 0.0), (0.0, 1.0), 0.0) - 3000.0).abs() < 1e-3);
    }
}
