//! What the cameras see at one instant: camera poses, cars, lights and weather. The simulator
//! builds it from its state; the renderer reads nothing else.

use super::collision::Obb;
use super::road::Road;
use super::weather::WeatherParams;

/// A camera's pose: position (m) and heading (rad); the optical axis is horizontal.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraPose {
    /// x (m).
    pub x: f32,
    /// y (m).
    pub y: f32,
    /// Height (m).
    pub z: f32,
    /// Heading (rad).
    pub yaw: f32,
}

/// A car as the renderer sees it: a box on the ground with paint and lamps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SceneCar {
    /// The traffic car's id (frames interpolate a car only between positions of the same id).
    pub id: u32,
    /// Footprint.
    pub obb: Obb,
    /// Height (m).
    pub height: f32,
    /// Linear albedo of the paint.
    pub paint: [f32; 3],
    /// Head- and tail-lights on.
    pub lights_on: bool,
    /// Brake lights on.
    pub braking: bool,
    /// Velocity (m/s), for motion blur.
    pub velocity: (f32, f32),
}

/// A headlamp pair as one spot light aimed along the road surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpotLight {
    /// Position (m).
    pub position: [f32; 3],
    /// Unit horizontal aim.
    pub aim: (f32, f32),
    /// Luminous intensity on the axis (cd).
    pub intensity: f32,
}

/// One instant of the world.
#[derive(Clone, Debug)]
pub struct Scene<'a> {
    /// The road.
    pub road: &'a Road,
    /// The camera now.
    pub camera: CameraPose,
    /// The camera one frame earlier (motion blur).
    pub previous_camera: CameraPose,
    /// Seconds between frames.
    pub frame_dt: f32,
    /// Every car other than the ego.
    pub cars: &'a [SceneCar],
    /// Lamps that light the scene (the ego's and the traffic's headlamps).
    pub lights: &'a [SpotLight],
    /// The weather now.
    pub weather: WeatherParams,
    /// Seed of this frame's rain streaks.
    pub rain_seed: u64,
}
