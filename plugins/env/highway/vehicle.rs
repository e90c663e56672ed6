//! Vehicles: body types and paints shared by ego and traffic, and the ego's kinematic bicycle
//! with throttle / brake -> acceleration, steer -> wheel angle, and a tyre-grip limit.

use super::collision::Obb;

/// A body type: size (m) and mass (kg).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Body {
    /// Length (m).
    pub length: f32,
    /// Width (m).
    pub width: f32,
    /// Height (m).
    pub height: f32,
    /// Mass (kg).
    pub mass: f32,
}

/// The traffic's body types: sedan, hatchback, SUV, van.
pub const BODIES: [Body; 4] = [
    Body { length: 4.6, width: 1.85, height: 1.45, mass: 1500.0 },
    Body { length: 4.0, width: 1.75, height: 1.5, mass: 1200.0 },
    Body { length: 4.8, width: 1.95, height: 1.75, mass: 2100.0 },
    Body { length: 5.2, width: 2.0, height: 2.1, mass: 2500.0 },
];

/// The ego (a Tesla Model 3-sized sedan, CARLA's usual ego).
pub const EGO_BODY: Body = Body { length: 4.7, width: 1.85, height: 1.45, mass: 1850.0 };

/// Body paints: linear albedo (white, silver, black, red, blue, yellow).
pub const PAINTS: [[f32; 3]; 6] = [
    [0.70, 0.70, 0.68],
    [0.42, 0.43, 0.45],
    [0.03, 0.03, 0.035],
    [0.50, 0.04, 0.03],
    [0.04, 0.09, 0.45],
    [0.62, 0.50, 0.05],
];

/// The ego's driving limits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Wheel angle at |steer| = 1 (rad).
    pub max_wheel_angle: f32,
    /// Traction-limited acceleration at full throttle (m/s^2).
    pub max_acceleration: f32,
    /// Engine power (W): acceleration <= power / (mass v).
    pub power: f32,
    /// Deceleration at full brake (m/s^2).
    pub max_braking: f32,
    /// Tyre grip: lateral acceleration cap (m/s^2); beyond it the car understeers.
    pub max_lateral: f32,
    /// Aerodynamic drag per v^2 (1/m) and rolling resistance (m/s^2).
    pub drag: f32,
    /// Rolling resistance (m/s^2).
    pub rolling: f32,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            max_wheel_angle: 0.6,
            max_acceleration: 4.5,
            power: 150_000.0,
            max_braking: 8.0,
            max_lateral: 8.5,
            drag: 0.5 * 1.2 * 0.23 * 2.2 / EGO_BODY.mass,
            rolling: 0.15,
        }
    }
}

/// The ego: a kinematic bicycle (highway-env's): slip `beta = atan(tan(delta) / 2)`,
/// `x += v cos(psi + beta) dt`, `psi += v sin(beta) / (L / 2) dt`, with L the body length.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ego {
    /// Centre x (m).
    pub x: f32,
    /// Centre y (m).
    pub y: f32,
    /// Heading (rad).
    pub yaw: f32,
    /// Speed along the heading (m/s, >= 0).
    pub speed: f32,
    /// Wheel angle now (rad, positive turns left).
    pub wheel_angle: f32,
    /// Its body.
    pub body: Body,
}

impl Ego {
    /// At rest at `(x, y)` facing `yaw`.
    pub fn new(x: f32, y: f32, yaw: f32) -> Self {
        Self { x, y, yaw, speed: 0.0, wheel_angle: 0.0, body: EGO_BODY }
    }

    /// Apply CARLA's controls for `dt` seconds: `steer` in [-1, 1] (positive turns right, as in
    /// CARLA), `throttle` and `brake` in [0, 1].
    pub fn step(&mut self, limits: &Limits, steer: f32, throttle: f32, brake: f32, dt: f32) {
        let v = self.speed;
        let drive = (throttle * limits.max_acceleration).min(limits.power * throttle / (self.body.mass * v.max(1.0)));
        let resist = limits.drag * v * v + if v > 0.0 { limits.rolling } else { 0.0 };
        let accel = drive - brake * limits.max_braking - resist;
        self.speed = (v + accel * dt).max(0.0);
        self.wheel_angle = -steer.clamp(-1.0, 1.0) * limits.max_wheel_angle;
        let mut beta = (self.wheel_angle.tan() * 0.5).atan();
        let half = self.body.length * 0.5;
        // Path curvature sin(beta) / (L / 2); the tyres cap lateral acceleration v^2 * curvature.
        let curvature = beta.sin() / half;
        let cap = limits.max_lateral / (self.speed * self.speed).max(1e-6);
        if curvature.abs() > cap {
            beta = (cap * half).min(1.0).asin() * curvature.signum();
        }
        let v = self.speed;
        self.x += v * (self.yaw + beta).cos() * dt;
        self.y += v * (self.yaw + beta).sin() * dt;
        self.yaw += v * beta.sin() / half * dt;
    }

    /// Velocity vector (m/s).
    pub fn velocity(&self) -> (f32, f32) {
        (self.speed * self.yaw.cos(), self.speed * self.yaw.sin())
    }

    /// Its footprint.
    pub fn footprint(&self) -> Obb {
        Obb {
            x: self.x,
            y: self.y,
            yaw: self.yaw,
            half_length: self.body.length * 0.5,
            half_width: self.body.width * 0.5,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn throttle_accelerates_brake_stops_and_steer_right_turns_right() {
        let lim = Limits::default();
        let mut e = Ego::new(0.0, 0.0, 0.0);
        for _ in 0..100 {
            e.step(&lim, 0.0, 1.0, 0.0, 0.05);
        }
        assert!(e.speed > 15.0 && e.speed < 25.0, "5 s of full throttle: {}", e.speed);
        let before = e.yaw;
        e.step(&lim, 0.5, 0.0, 0.0, 0.05);
        assert!(e.yaw < before, "positive steer turns right (clockwise)");
        for _ in 0..60 {
            e.step(&lim, 0.0, 0.0, 1.0, 0.05);
        }
        assert_eq!(e.speed, 0.0);
    }

    #[test]
    fn grip_caps_lateral_acceleration_at_speed() {
        let lim = Limits::default();
        let mut e = Ego::new(0.0, 0.0, 0.0);
        e.speed = 30.0;
        let yaw0 = e.yaw;
        e.step(&lim, 1.0, 0.0, 0.0, 0.05);
        let yaw_rate = (e.yaw - yaw0).abs() / 0.05;
        assert!(yaw_rate * e.speed <= lim.max_lateral * 1.01, "lateral acc {}", yaw_rate * e.speed);
    }
}
