//! The highway env at run time: reset, the tick (ego, traffic, collisions, termination), the
//! cameras' render of each step and the observation it becomes.

use crate::atmosphere::Atmosphere;
use crate::camera::RgbCamera;
use crate::collision::impulse;
use crate::config::HighwayConfig;
use crate::dvs::{Dvs, DvsSource, Event};
use crate::render::Renderer;
use crate::road::Road;
use crate::scene::{CameraPose, Scene, SceneCar, SpotLight};
use crate::state::{
    EGO_LANE_FEATURES, LANE_FEATURES, LANE_VIEW_RANGE, LaneNeighbours, STATE_DIM, VEHICLE_FEATURES, push_neighbours,
    state_views,
};
use crate::traffic::{Obstacle, Traffic, TrafficWindow};
use crate::traffic_config::TrafficPlan;
use crate::vehicle::{Ego, Limits};
use crate::weather::{Condition, DynamicWeather, WeatherParams};
use crate::{camera, dvs, render, weather};
use mmrl_env::sensor_config::{EventOptions, EventRepresentation, SensorKind};
use mmrl_env::{Env, EnvConfig, EnvSpec, FrameShape, InvalidConfig, ModalitySpec, Observation, Transition};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeMap;

/// Restitution of vehicle impacts.
const RESTITUTION: f32 = 0.1;
/// Luminous intensity (cd) of a pair of low beams, lumped into one spot light.
const LOW_BEAMS_CD: f32 = 40_000.0;

/// Seconds per simulator tick (CARLA's synchronous 20 Hz).
pub const TICK: f32 = 0.05;

/// Which sensors a spec asks for.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Needs {
    image: Option<(usize, usize)>,
    rgb: bool,
    events: bool,
    /// Vehicles in the privileged state (0: blind).
    vehicles: usize,
    /// The lane-relative traffic view in the privileged state.
    lanes: bool,
    /// The ego-lane view in the privileged state.
    ego_lanes: bool,
}

/// The highway env at run time.
pub struct Highway {
    spec: EnvSpec,
    cfg: HighwayConfig,
    road: Road,
    condition: Condition,
    /// The member of a [`Condition::Drawn`] this episode runs under.
    drawn: usize,
    dynamic: DynamicWeather,
    limits: Limits,
    ego: Ego,
    traffic: Traffic,
    plan: TrafficPlan,
    /// Draws of persistent traffic, apart from `rng` so that traffic does not depend on which
    /// sensors render.
    traffic_rng: ChaCha8Rng,
    rng: ChaCha8Rng,
    needs: Needs,
    renderer: Option<Renderer>,
    camera: RgbCamera,
    dvs: Dvs,
    previous_camera: CameraPose,
    previous_cars: Vec<SceneCar>,
    previous_ego: Ego,
    steps: usize,
    colliding_steps: usize,
    time: f64,
    rgb: Vec<f32>,
    grey: Vec<f32>,
    log: Vec<f32>,
    lum: Vec<f32>,
    events: Vec<Event>,
}

impl Highway {
    /// The weather now.
    pub fn weather(&self) -> WeatherParams {
        match self.condition {
            Condition::Fixed(w) => w,
            Condition::Dynamic => self.dynamic.params(),
            Condition::Drawn(ref members) => members[self.drawn],
        }
    }

    /// The road.
    pub fn road(&self) -> &Road {
        &self.road
    }

    /// The ego.
    pub fn ego(&self) -> &Ego {
        &self.ego
    }

    /// Mutable ego (tests and scripted scenarios).
    pub fn ego_mut(&mut self) -> &mut Ego {
        &mut self.ego
    }

    /// The traffic.
    pub fn traffic(&self) -> &Traffic {
        &self.traffic
    }

    /// Mutable traffic (tests and scripted scenarios).
    pub fn traffic_mut(&mut self) -> &mut Traffic {
        &mut self.traffic
    }

    /// The renderer's last frame (when any image modality is rendered).
    pub fn renderer(&self) -> Option<&Renderer> {
        self.renderer.as_ref()
    }

    /// The events of the last step.
    pub fn last_events(&self) -> &[Event] {
        &self.events
    }

    fn camera_pose(&self, ego: &Ego) -> CameraPose {
        let (s, c) = ego.yaw.sin_cos();
        let f = self.cfg.camera.mount_forward;
        CameraPose { x: ego.x + f * c, y: ego.y + f * s, z: self.cfg.camera.mount_height, yaw: ego.yaw }
    }

    /// The cars the cameras draw: those within `CAR_DRAW_DISTANCE` of the camera.
    fn scene_cars(&self) -> Vec<SceneCar> {
        let cam = self.camera_pose(&self.ego);
        self.traffic
            .cars
            .iter()
            .filter_map(|c| {
                let obb = c.footprint(&self.road);
                ((obb.x - cam.x).hypot(obb.y - cam.y) <= render::CAR_DRAW_DISTANCE).then(|| SceneCar {
                    id: c.id,
                    obb,
                    height: c.body.height,
                    paint: c.paint,
                    lights_on: c.lights_on,
                    braking: c.braking || c.crashed,
                    velocity: c.velocity(&self.road),
                })
            })
            .collect()
    }

    fn lights(&self, ego: &Ego, cars: &[SceneCar], cam: &CameraPose) -> Vec<SpotLight> {
        let lamp = |x: f32, y: f32, yaw: f32, half: f32| {
            let (s, c) = yaw.sin_cos();
            SpotLight { position: [x + half * c, y + half * s, 0.7], aim: (c, s), intensity: LOW_BEAMS_CD }
        };
        let mut out = Vec::new();
        if self.cfg.ego_lights {
            out.push(lamp(ego.x, ego.y, ego.yaw, ego.body.length * 0.5));
        }
        let (s, c) = cam.yaw.sin_cos();
        for car in cars.iter().filter(|c| c.lights_on) {
            let fwd = (car.obb.x - cam.x) * c + (car.obb.y - cam.y) * s;
            if (-10.0..250.0).contains(&fwd) {
                out.push(lamp(car.obb.x, car.obb.y, car.obb.yaw, car.obb.half_length));
            }
        }
        out
    }

    /// Render the world interpolated `alpha` of the way from the previous tick to now.
    fn render_at(&mut self, alpha: f32, weather: WeatherParams, cars_now: &[SceneCar]) {
        let lerp = |a: f32, b: f32| a + (b - a) * alpha;
        let ego = Ego {
            x: lerp(self.previous_ego.x, self.ego.x),
            y: lerp(self.previous_ego.y, self.ego.y),
            yaw: lerp(self.previous_ego.yaw, self.ego.yaw),
            ..self.ego
        };
        // Each car between where it was one tick ago (the same id) and where it is now; a car
        // drawn for the first time is drawn where it is.
        let cars: Vec<SceneCar> = if alpha >= 1.0 {
            cars_now.to_vec()
        } else {
            cars_now
                .iter()
                .map(|n| {
                    let mut c = *n;
                    if let Some(p) = self.previous_cars.iter().find(|p| p.id == n.id) {
                        c.obb.x = lerp(p.obb.x, n.obb.x);
                        c.obb.y = lerp(p.obb.y, n.obb.y);
                        c.obb.yaw = lerp(p.obb.yaw, n.obb.yaw);
                    }
                    c
                })
                .collect()
        };
        let cam = self.camera_pose(&ego);
        let lights = self.lights(&ego, &cars, &cam);
        let rain_seed = self.rng.r#gen::<u64>();
        let renderer = self.renderer.as_mut().expect("rendering needs an image modality");
        let scene = Scene {
            road: &self.road,
            camera: cam,
            previous_camera: self.previous_camera,
            frame_dt: TICK / self.cfg.dvs.sub_frames.max(1) as f32,
            cars: &cars,
            lights: &lights,
            weather,
            rain_seed,
        };
        let atm = Atmosphere::new(&weather, renderer.pixel_angle);
        renderer.render(&scene, &atm);
        self.previous_camera = cam;
    }

    /// The observation right after a reset: this tick's frames and events.
    fn first_observation(&mut self) -> Observation {
        self.events.clear();
        self.sense(true);
        self.frames(1)
    }

    /// Render and develop this tick's frames for the cameras (all sub-frames for the DVS; nothing
    /// without an image modality) and append the event camera's events of the tick to
    /// `self.events`.
    fn sense(&mut self, first: bool) {
        if self.needs.image.is_some() {
            let weather = self.weather();
            let cars = self.scene_cars();
            let subs = if self.needs.events && !first { self.cfg.dvs.sub_frames } else { 1 };
            let t1 = self.time;
            let t0 = t1 - f64::from(TICK);
            for k in 1..=subs {
                let alpha = k as f32 / subs as f32;
                self.render_at(alpha, weather, &cars);
                let last = k == subs;
                let seed = self.rng.r#gen::<u64>();
                let renderer = self.renderer.as_ref().expect("image modality");
                if self.needs.rgb || self.needs.events {
                    let rgb = (last && self.needs.rgb).then_some(&mut self.rgb[..]);
                    // Exposure adapts once per tick, on the last sub-frame, over the whole tick.
                    self.camera.develop(renderer, TICK, last, seed, rgb, &mut self.grey);
                }
                if self.needs.events {
                    match self.cfg.dvs.source {
                        DvsSource::Tonemapped => self.dvs.log_of_grey(&self.grey, &mut self.log),
                        DvsSource::Hdr => {
                            for (l, c) in self.lum.iter_mut().zip(&renderer.radiance) {
                                *l = camera::luminance(*c);
                            }
                            self.dvs.log_of_luminance(&self.lum, &mut self.log);
                        }
                    }
                    let ta = t0 + f64::from(TICK) * (k - 1) as f64 / subs as f64;
                    let tb = t0 + f64::from(TICK) * k as f64 / subs as f64;
                    self.dvs.step(&self.log, &self.grey, ta, tb, &mut self.rng, &mut self.events);
                }
            }
            self.previous_cars = cars;
        }
        self.previous_ego = self.ego;
    }

    /// The observation now: the last rendered frames, the state, and the events gathered over
    /// the last `ticks` ticks (voxelised over their time window).
    fn frames(&self, ticks: usize) -> Observation {
        let t1 = self.time;
        let t0 = t1 - f64::from(TICK) * ticks as f64;
        let frames = self
            .spec
            .modalities
            .iter()
            .map(|m| match (SensorKind::of(m), &m.frame) {
                (Some(SensorKind::Rgb), _) => self.rgb.clone(),
                (Some(SensorKind::Depth), _) => self.renderer.as_ref().map(|r| r.depth.clone()).unwrap_or_default(),
                (Some(SensorKind::Events), FrameShape::Image { channels, height, width }) => {
                    let mut out = vec![0.0; channels * height * width];
                    let options = EventOptions::of(m);
                    if options.representation == EventRepresentation::Polarity {
                        dvs::polarity_frame(&self.events, *width, *height, &mut out);
                    } else {
                        let time = options.time_normalisation;
                        dvs::voxel_grid(&self.events, (t0, t1), time, *channels, (*width, *height), &mut out);
                    }
                    out
                }
                _ => self.state_vector(self.needs.vehicles, self.needs.lanes, self.needs.ego_lanes),
            })
            .collect();
        Observation { frames }
    }

    /// The `state` modality's vector: `[speed / 30, lane offset / half width, heading error,
    /// wheel angle]`, then `vehicles` x `[present, ds / 100, dd / lane width, dv_s / 30,
    /// dv_d / 30]` for the nearest cars by |ds| (nearest first, zeros where there are fewer).
    /// Relative values are the car's minus the ego's, in road coordinates.
    pub fn state(&self, vehicles: usize, lanes: bool) -> Vec<f32> {
        self.state_vector(vehicles, lanes, false)
    }

    /// [`Self::state`], then the ego-lane view ([`Self::ego_lane_view`]) when `ego_lanes` is set;
    /// the ego is located and the per-lane neighbours are found once for all the views.
    fn state_vector(&self, vehicles: usize, lanes: bool, ego_lanes: bool) -> Vec<f32> {
        let (s, d, h) = self.road.locate(self.ego.x, self.ego.y);
        let lane_values = if lanes { LANE_FEATURES * self.road.lanes } else { 0 };
        let ego_lane_values = if ego_lanes { EGO_LANE_FEATURES } else { 0 };
        let mut out = Vec::with_capacity(STATE_DIM + VEHICLE_FEATURES * vehicles + lane_values + ego_lane_values);
        out.extend([self.ego.speed / 30.0, d / self.road.half_width, self.ego.yaw - h, self.ego.wheel_angle]);
        if vehicles == 0 && !lanes && !ego_lanes {
            return out;
        }
        let (ego_vs, ego_vd) = (self.ego.speed * (self.ego.yaw - h).cos(), self.ego.speed * (self.ego.yaw - h).sin());
        if vehicles > 0 {
            let mut near: Vec<(f32, usize)> =
                self.traffic.cars.iter().enumerate().map(|(i, c)| ((c.s - s).abs(), i)).collect();
            near.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            for k in 0..vehicles {
                match near.get(k) {
                    Some(&(_, i)) => {
                        let c = &self.traffic.cars[i];
                        out.extend([
                            1.0,
                            (c.s - s) / 100.0,
                            (c.d - d) / self.road.lane_width,
                            (c.speed - ego_vs) / 30.0,
                            (c.lateral_speed - ego_vd) / 30.0,
                        ]);
                    }
                    None => out.extend([0.0; VEHICLE_FEATURES]),
                }
            }
        }
        if lanes || ego_lanes {
            let near = self.nearest_per_lane(s, ego_vs);
            if lanes {
                for lane in 0..self.road.lanes {
                    push_neighbours(&near, lane, &mut out);
                }
            }
            if ego_lanes {
                self.push_ego_lanes(d, &near, &mut out);
            }
        }
        out
    }

    /// The ego-lane view ([`EGO_LANE_FEATURES`] values) appended to `out`: the ego's offset
    /// from the centre of the lane it is in (/ lane width), then for the lane to its right
    /// (index - 1), its own and the one to its left (index + 1): `[1, ahead, behind]` with
    /// ahead and behind as in the lane view (`[present, ds / 100, dv / 30]`), or zeros where
    /// the road has no such lane. The same traffic as `lanes = true`, in the ego's frame, so
    /// the car ahead in the ego's lane is always in the same place.
    pub fn ego_lane_view(&self, out: &mut Vec<f32>) {
        let (s, d, h) = self.road.locate(self.ego.x, self.ego.y);
        let near = self.nearest_per_lane(s, self.ego.speed * (self.ego.yaw - h).cos());
        self.push_ego_lanes(d, &near, out);
    }

    /// The ego-lane view of an ego at lane offset `d`, from the per-lane neighbours `near`.
    fn push_ego_lanes(&self, d: f32, near: &LaneNeighbours, out: &mut Vec<f32>) {
        let lanes = self.road.lanes;
        let own = self.road.lane_at(d).unwrap_or(if d < 0.0 { 0 } else { lanes - 1 });
        out.push((d - self.road.lane_centre(own)) / self.road.lane_width);
        for lane in [own.wrapping_sub(1), own, own + 1] {
            if lane >= lanes {
                out.extend([0.0; 7]);
            } else {
                out.push(1.0);
                push_neighbours(near, lane, out);
            }
        }
    }

    /// Per lane: `(ds, dv)` of the nearest car ahead (ds >= 0) and of the nearest behind within
    /// [`LANE_VIEW_RANGE`] of arc length `s`, relative to a speed along the road of `ego_vs`.
    fn nearest_per_lane(&self, s: f32, ego_vs: f32) -> LaneNeighbours {
        let lanes = self.road.lanes;
        let mut ahead: Vec<Option<(f32, f32)>> = vec![None; lanes];
        let mut behind: Vec<Option<(f32, f32)>> = vec![None; lanes];
        for c in &self.traffic.cars {
            let ds = c.s - s;
            let Some(lane) = self.road.lane_at(c.d) else { continue };
            if ds.abs() > LANE_VIEW_RANGE {
                continue;
            }
            let slot = if ds >= 0.0 { &mut ahead[lane] } else { &mut behind[lane] };
            if slot.is_none_or(|(best, _)| ds.abs() < best.abs()) {
                *slot = Some((ds, c.speed - ego_vs));
            }
        }
        (ahead, behind)
    }

    /// The ego as traffic sees it (road coordinates, speed along the road, size), and the road's
    /// heading where it is.
    fn ego_obstacle(&self) -> (Obstacle, f32) {
        let (s, d, h) = self.road.locate(self.ego.x, self.ego.y);
        let speed = self.ego.speed * (self.ego.yaw - h).cos();
        (Obstacle { s, d, speed, length: self.ego.body.length, width: self.ego.body.width }, h)
    }

    /// The persistent-traffic window, if this env keeps one.
    fn window(&self) -> Option<TrafficWindow> {
        match self.plan {
            TrafficPlan::Persistent { ahead, behind, desired_speed, .. } => Some(TrafficWindow {
                ahead,
                behind,
                hidden_beyond: render::CAR_DRAW_DISTANCE + 40.0,
                desired_speed: desired_speed.map(|f| f * self.cfg.speed_limit),
            }),
            TrafficPlan::Released { .. } => None,
        }
    }

    /// Advance the world one tick: ego, traffic, collisions, weather. Returns the impulse (N s)
    /// the ego received and whether it is in contact.
    fn tick(&mut self, steer: f32, throttle: f32, brake: f32) -> (f32, bool) {
        self.ego.step(&self.limits, steer, throttle, brake, TICK);
        let (ego_obstacle, h) = self.ego_obstacle();
        self.traffic.step(&self.road, TICK, &[ego_obstacle]);
        if let Condition::Dynamic = self.condition {
            self.dynamic.advance(TICK * self.cfg.dynamic.speed);
        }
        self.time += f64::from(TICK);
        let (mut total, mut contact) = (0.0f32, false);
        let ego_box = self.ego.footprint();
        let mut boxes: Vec<_> = self.traffic.cars.iter().map(|c| c.footprint(&self.road)).collect();
        for (i, car_box) in boxes.iter_mut().enumerate() {
            let car = self.traffic.cars[i];
            if let Some(c) = ego_box.overlap(car_box) {
                contact = true;
                let n = (c.nx, c.ny);
                let j = impulse(
                    self.ego.body.mass,
                    car.body.mass,
                    self.ego.velocity(),
                    car.velocity(&self.road),
                    n,
                    RESTITUTION,
                );
                self.apply_to_ego(j, n, c.depth);
                let hit = &mut self.traffic.cars[i];
                hit.crashed = true;
                hit.speed = 0.0;
                // A stopped car's yaw loses its lane-change part: its box for the checks below.
                *car_box = hit.footprint(&self.road);
                total += j;
            }
        }
        // Barriers: immovable.
        let (sin, cos) = h.sin_cos();
        for (cx, cy) in self.ego.footprint().corners() {
            let (_, dc) = self.road.locate_fast(cx, cy);
            let over = dc.abs() - self.road.barrier_offset;
            if over > 0.0 {
                contact = true;
                let side = -dc.signum();
                let n = (-sin * side, cos * side);
                let j = impulse(self.ego.body.mass, f32::INFINITY, self.ego.velocity(), (0.0, 0.0), n, RESTITUTION);
                self.apply_to_ego(j, n, over);
                total += j;
                break;
            }
        }
        // Traffic among itself.
        for i in 0..boxes.len() {
            for j in i + 1..boxes.len() {
                if (self.traffic.cars[i].s - self.traffic.cars[j].s).abs() < 7.0
                    && boxes[i].overlap(&boxes[j]).is_some()
                {
                    self.traffic.cars[i].crashed = true;
                    self.traffic.cars[j].crashed = true;
                }
            }
        }
        // Last, once every position of this tick is final: keep the traffic around the ego.
        if let Some(window) = self.window() {
            let (ego, _) = self.ego_obstacle();
            self.traffic.keep_around(&self.road, &ego, &window, &mut self.traffic_rng);
        }
        (total, contact)
    }

    fn apply_to_ego(&mut self, j: f32, n: (f32, f32), depth: f32) {
        let (vx, vy) = self.ego.velocity();
        let m = self.ego.body.mass;
        let (vx, vy) = (vx + j / m * n.0, vy + j / m * n.1);
        let (s, c) = self.ego.yaw.sin_cos();
        self.ego.speed = (vx * c + vy * s).max(0.0);
        self.ego.x += n.0 * depth;
        self.ego.y += n.1 * depth;
    }

    /// Number of traffic cars that have crashed (among themselves or with the ego).
    pub fn crashed_cars(&self) -> usize {
        self.traffic.cars.iter().filter(|c| c.crashed).count()
    }
}

impl Env for Highway {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: u64) -> Observation {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        self.traffic_rng = ChaCha8Rng::seed_from_u64(seed ^ 0x7472_6166_6669_6300);
        match self.plan {
            TrafficPlan::Released { cars, spawn, desired_speed } => {
                let limit = self.cfg.speed_limit;
                self.traffic = Traffic::spawn(&self.road, cars, spawn, limit, desired_speed, &mut self.rng);
                let (lane, s) = loop {
                    let lane = self.rng.gen_range(0..self.road.lanes);
                    let s = self.rng.gen_range(100.0..=110.0f32);
                    let d = self.road.lane_centre(lane);
                    if self.traffic.cars.iter().all(|c| (c.s - s).hypot(c.d - d) > 8.0) {
                        break (lane, s);
                    }
                };
                let (x, y, h) = self.road.world(s, self.road.lane_centre(lane));
                self.ego = Ego::new(x, y, h);
            }
            TrafficPlan::Persistent { cars, .. } => {
                let lane = self.rng.gen_range(0..self.road.lanes);
                let s = self.rng.gen_range(100.0..=110.0f32);
                let (x, y, h) = self.road.world(s, self.road.lane_centre(lane));
                self.ego = Ego::new(x, y, h);
                let window = self.window().expect("persistent traffic has a window");
                let (ego, _) = self.ego_obstacle();
                self.traffic = Traffic::spawn_window(&self.road, cars, &ego, &window, &mut self.traffic_rng);
            }
        }
        if let Condition::Drawn(members) = &self.condition {
            // Its own stream, so that every other draw of the episode is the fixed condition's.
            let mut draw = ChaCha8Rng::seed_from_u64(seed ^ 0x6d69_7865_6400_0000);
            self.drawn = draw.gen_range(0..members.len());
        }
        let phase = [self.rng.r#gen(), self.rng.r#gen(), self.rng.r#gen()];
        self.dynamic = DynamicWeather::start(&self.cfg.dynamic, phase);
        self.camera.reset();
        self.dvs.reset();
        self.time = 0.0;
        for _ in 0..self.cfg.warmup_ticks {
            self.tick(0.0, 0.0, 0.0);
        }
        self.steps = 0;
        self.colliding_steps = 0;
        self.previous_ego = self.ego;
        self.previous_camera = self.camera_pose(&self.ego);
        self.previous_cars.clear();
        self.first_observation()
    }

    fn step(&mut self, action: &[f32]) -> Transition {
        let steer = action.first().copied().unwrap_or(0.0).clamp(-1.0, 1.0);
        let tb = action.get(1).copied().unwrap_or(0.0).clamp(-1.0, 1.0);
        let (throttle, brake) = (tb.max(0.0), (-tb).max(0.0));
        let r = self.cfg.reward;
        self.events.clear();
        let (mut reward, mut distance, mut impulse_sum) = (0.0f32, 0.0f32, 0.0f32);
        let (mut ticks, mut contact_ticks) = (0usize, 0usize);
        let (mut terminated, mut truncated, mut lane_offset) = (false, false, 0.0f32);
        while !(terminated || truncated) && ticks < self.cfg.action_repeat {
            if ticks > 0 {
                // The previous tick's frame: the cameras see every tick, the agent the last.
                self.sense(false);
            }
            let (impulse, contact) = self.tick(steer, throttle, brake);
            ticks += 1;
            self.steps += 1;
            self.colliding_steps = if contact { self.colliding_steps + 1 } else { 0 };
            contact_ticks += usize::from(impulse > 0.0);
            let (_, d, h) = self.road.locate(self.ego.x, self.ego.y);
            let (vx, vy) = self.ego.velocity();
            let progress = vx * h.cos() + vy * h.sin();
            reward += progress * r.dt - r.collision * impulse - r.steer * steer.abs() - r.brake * brake;
            distance += progress * TICK;
            impulse_sum += impulse;
            lane_offset = d;
            let off_road = d.abs() > self.road.half_width + self.cfg.off_road_margin;
            let stuck = self.steps.is_multiple_of(100) && self.ego.speed < 0.02;
            let crashed = self.cfg.crash_impulse > 0.0 && impulse >= self.cfg.crash_impulse;
            terminated = self.colliding_steps >= self.cfg.collision_steps_to_end || crashed || off_road || stuck;
            truncated = !terminated && self.steps >= self.cfg.episode_length;
        }
        self.sense(false);
        let observation = self.frames(ticks);
        let info = BTreeMap::from([
            ("distance".to_string(), f64::from(distance)),
            ("collision".to_string(), f64::from(impulse_sum)),
            ("collision_ticks".to_string(), contact_ticks as f64),
            ("ticks".to_string(), ticks as f64),
            ("steer".to_string(), f64::from(steer)),
            ("brake".to_string(), f64::from(brake)),
            ("speed".to_string(), f64::from(self.ego.speed)),
            ("lane_offset".to_string(), f64::from(lane_offset)),
        ]);
        Transition { observation, reward, terminated, truncated, info }
    }
}

pub(crate) fn needs(modalities: &[ModalitySpec]) -> Needs {
    let mut n = Needs::default();
    for m in modalities {
        if let FrameShape::Image { height, width, .. } = m.frame {
            n.image = Some((height, width));
        }
        let kind = SensorKind::of(m);
        n.rgb |= kind == Some(SensorKind::Rgb);
        n.events |= kind == Some(SensorKind::Events);
        if kind == Some(SensorKind::State) {
            let views = state_views(m).unwrap_or_default();
            (n.vehicles, n.lanes, n.ego_lanes) = (views.vehicles, views.lanes, views.ego_lanes);
        }
    }
    n
}

impl HighwayConfig {
    /// The env itself (not boxed), for tools that look inside: `mmrl render`, tests, benches.
    pub fn build_highway(&self, modalities: &[ModalitySpec], condition: &str) -> Result<Highway, InvalidConfig> {
        self.validate(modalities)?;
        let condition = weather::condition(condition, &self.weather, &self.mixed)?;
        let spec = self.spec(modalities);
        let needs = needs(&spec.modalities);
        let (h, w) = needs.image.unwrap_or((1, 1));
        let road = Road::new(&self.road);
        let ego = Ego::new(0.0, 0.0, 0.0);
        let camera_pose = CameraPose { x: 0.0, y: 0.0, z: 1.5, yaw: 0.0 };
        let plan = self.traffic.plan(self.cars, self.road.lanes)?;
        Ok(Highway {
            spec,
            cfg: self.clone(),
            condition,
            drawn: 0,
            dynamic: DynamicWeather::new([0.0; 3]),
            limits: Limits::default(),
            ego,
            traffic: Traffic::empty(),
            plan,
            traffic_rng: ChaCha8Rng::seed_from_u64(0),
            road,
            rng: ChaCha8Rng::seed_from_u64(0),
            needs,
            renderer: needs.image.map(|(h, w)| Renderer::new(w, h, self.camera.fov, self.camera.pitch)),
            camera: RgbCamera::new(&self.camera),
            dvs: Dvs::new(&self.dvs, w, h),
            previous_camera: camera_pose,
            previous_cars: Vec::new(),
            previous_ego: ego,
            steps: 0,
            colliding_steps: 0,
            time: 0.0,
            rgb: vec![0.0; 3 * w * h],
            grey: vec![0.0; w * h],
            log: vec![0.0; w * h],
            lum: vec![0.0; w * h],
            events: Vec::new(),
        })
    }
}
