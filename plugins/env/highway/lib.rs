//! `highway`: the built-in driving simulator that stands in for the paper's CARLA Town04
//! highway. A four-lane one-way road with gentle bends, IDM / MOBIL traffic, a kinematic-bicycle
//! ego, CARLA's weather presets and dynamic weather, and physically modelled cameras (`rgb`,
//! `events`, `depth`) rendered by a software ray caster; a `state` modality gives
//! `[speed / 30, lane offset / half width, heading error, wheel angle]` (the "blind" state),
//! and with `vehicles = N` also the N nearest cars relative to the ego (the privileged state,
//! highway-env's Kinematics observation in road coordinates): per car `[present, ds / 100 m,
//! dd / lane width, dv_s / 30, dv_d / 30]`, nearest first by |ds|, zero-padded.
//!
//! Traffic (`[env.traffic]`, see `traffic_config`): by default a density kept in a window
//! around the ego all episode, re-spawned unseen at the window's ends; the `released` preset
//! is the authors' (cars at rest ahead of the ego, gone after the first seconds).
//!
//! Episode (supplement C.2): reset(seed) is deterministic; 5 warm-up ticks with zero control;
//! 20 Hz; action `[steer, throttle_brake]` in [-1, 1] with throttle = max(a1, 0), brake =
//! max(-a1, 0); reward `v . u_highway * dt - lambda_c * impulse - lambda_s |steer| - lambda_b
//! brake`; termination on a crash (a step's collision impulse >= `crash_impulse`), 20
//! consecutive colliding steps, leaving the road (the ego's centre
//! beyond the outer lane lines, plus `off_road_margin`), or being stuck
//! (speed < 0.02 m/s at a 100-step check); truncation at the horizon. Info per step: `distance`
//! (v . u x the real 0.05 s tick), `collision` (impulse, N s), `steer`, `brake`, `speed`,
//! `lane_offset`.
//!
//! All image modalities share one camera (same mount, field of view and resolution), so one
//! render per step serves RGB, events and depth.
//!
//! Files, one concept each: [`config`] (`[env]`: [`HighwayConfig`], its validation and spec),
//! [`env`](mod@env) ([`Highway`]: reset, tick, step over `action_repeat` ticks, sensing), [`state`] (the
//! `state` modality's views), [`road`] (centreline from a curvature profile; (s, d) <-> world),
//! [`vehicle`] (body types, paints, the ego's kinematic bicycle), [`traffic`] (IDM + MOBIL cars
//! in road coordinates, the per-lane index) and [`traffic_config`] (`[env.traffic]` presets ->
//! a plan), [`preset`] (`[env] preset`: named tasks laid under the study's `[env]`), [`collision`] (oriented boxes, separating axes, impulses), [`weather`] (CARLA
//! presets, DazzlingSunlight, CARLA 0.9.13's dynamic weather), [`scene`] (what the renderer
//! sees), [`atmosphere`] (sun / sky illuminance, sky radiance, fog and rain extinction),
//! [`render`] (ray caster + deferred shading -> HDR radiance, planar depth, motion), [`camera`]
//! (the RGB pipeline of Table A2 -> 8-bit RGB and the DVS's grey), [`bloom`] (Unreal's
//! sum-of-Gaussians bloom), [`dvs`] (CARLA's DVS + noise; voxel grid and polarity frame),
//! [`fast_math`] (floor / exp / ln / round without libm, `wide_kernel!`, `PixelRng`).

#![warn(missing_docs)]

pub mod atmosphere;
pub mod bloom;
pub mod camera;
pub mod collision;
pub mod config;
pub mod dvs;
pub mod env;
pub mod fast_math;
pub mod preset;
pub mod render;
pub mod road;
pub mod scene;
pub mod state;
pub mod traffic;
pub mod traffic_config;
pub mod vehicle;
pub mod weather;

use mmrl_env::{PluginInfo, PluginKind};

pub use config::{HighwayConfig, RewardConfig};
pub use env::{Highway, TICK};
pub use state::{EGO_LANE_FEATURES, LANE_FEATURES, LANE_VIEW_RANGE, MAX_STATE_VEHICLES, STATE_DIM, VEHICLE_FEATURES};

/// The smallest image side the driving cameras render.
pub const MIN_CAMERA_SIDE: usize = 32;

inventory::submit! {
    PluginInfo {
        kind: PluginKind::Env,
        name: "highway",
        summary: "built-in CARLA-like four-lane highway: IDM/MOBIL traffic, CARLA weathers, ray-cast rgb / events / depth cameras",
        example: "kind = \"highway\"\nepisode_length = 1000\naction_repeat = 1\nspeed_limit = 25.0\nego_lights = true\noff_road_margin = 0.0\n\
                  # A step with a collision impulse of this many N s or more is a crash (side swipes included).\n\
                  crash_impulse = 500.0\n\
                  # Traffic kept around the ego all episode: density in cars per lane per km, desired speeds\n\
                  # x speed_limit. preset = \"released\" is the authors' 20 cars at rest ahead (set `cars` there).\n\
                  traffic = { preset = \"persistent\", density = 18.0, ahead = 600.0, behind = 150.0, desired_speed = [0.1, 1.3] }\n",
    }
}
