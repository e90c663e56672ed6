//! Persistent traffic and the task's rules: the window keeps its density at any ego speed, no
//! car appears or vanishes where the cameras can see, the privileged state matches the scene,
//! and the off-road rule fires when the ego's centre leaves the driving lanes.

use mmrl::plugin::{Env, EnvConfig, ModalityConfig, ModalitySpec};
use mmrl::plugins::env::highway::render::CAR_DRAW_DISTANCE;
use mmrl::plugins::env::highway::traffic_config::TrafficPlan;
use mmrl::plugins::env::highway::{Highway, HighwayConfig, STATE_DIM, VEHICLE_FEATURES};
use std::collections::BTreeMap;

fn state_modality(extra: &str) -> Vec<ModalitySpec> {
    let m: Box<dyn ModalityConfig> = toml::from_str(&format!("kind = \"state\"\n{extra}")).unwrap();
    vec![m.spec()]
}

fn config(extra: &str) -> HighwayConfig {
    toml::from_str(extra).unwrap()
}

fn build(cfg: &HighwayConfig, mods: &[ModalitySpec]) -> Highway {
    cfg.build_highway(&cfg.spec(mods).modalities, "ClearNoon").unwrap()
}

/// The ego's arc length and lateral offset.
fn ego_sd(e: &Highway) -> (f32, f32) {
    let (s, d, _) = e.road().locate(e.ego().x, e.ego().y);
    (s, d)
}

/// Put the ego at `(s, d)` along the road, heading down it at `speed`.
fn place_ego(e: &mut Highway, s: f32, d: f32, speed: f32) {
    let (x, y, h) = e.road().world(s, d);
    let ego = e.ego_mut();
    (ego.x, ego.y, ego.yaw, ego.speed, ego.wheel_angle) = (x, y, h, speed, 0.0);
}

/// Drive the ego down its lane at a fixed `speed` (placed by hand every tick, so collisions do not
/// slow it) for `steps` ticks, calling `check` after each.
fn drive(e: &mut Highway, speed: f32, steps: usize, mut check: impl FnMut(&Highway, usize)) {
    let (s0, d0) = ego_sd(e);
    for k in 0..steps {
        place_ego(e, s0 + speed * 0.05 * k as f32, d0, speed);
        e.step(&[0.0, 0.0]);
        check(e, k);
    }
}

#[test]
fn the_window_holds_its_density_for_a_whole_episode_at_any_ego_speed() {
    let cfg = HighwayConfig::default();
    let TrafficPlan::Persistent { cars, ahead, behind, .. } = cfg.traffic.plan(cfg.cars, 4).unwrap() else {
        panic!("persistent is the default")
    };
    assert_eq!(cars, 54, "18 cars per lane per km over 750 m and 4 lanes");
    for speed in [0.0, 12.0, 25.0, 45.0] {
        let mut e = build(&cfg, &state_modality(""));
        e.reset(11);
        let mut respawns = 0;
        let mut last_ids: Vec<u32> = Vec::new();
        drive(&mut e, speed, 1000, |e, k| {
            let (s, _) = ego_sd(e);
            let inside = e.traffic().cars.iter().filter(|c| (-behind..=ahead).contains(&(c.s - s))).count();
            let out: Vec<(f32, f32, bool)> = e
                .traffic()
                .cars
                .iter()
                .map(|c| (c.s - s, c.speed, c.crashed))
                .filter(|c| !(-behind..=ahead).contains(&c.0))
                .collect();
            assert_eq!(inside, cars, "ego at {speed} m/s, step {k}: {inside} cars in the window; outside: {out:?}");
            let ids: Vec<u32> = e.traffic().cars.iter().map(|c| c.id).collect();
            respawns += ids.iter().filter(|id| !last_ids.is_empty() && !last_ids.contains(id)).count();
            last_ids = ids;
        });
        if speed == 0.0 || speed == 45.0 {
            assert!(respawns > 0, "at {speed} m/s cars leave the window and re-spawn");
        }
    }
}

/// Whether the camera of the ego could see a car centred at `(x, y)`: within the car draw
/// distance and the horizontal field of view (with a margin of a car's size).
fn in_view(e: &Highway, cfg: &HighwayConfig, x: f32, y: f32) -> bool {
    let ego = e.ego();
    let (sin, cos) = ego.yaw.sin_cos();
    let (cx, cy) = (ego.x + cfg.camera.mount_forward * cos, ego.y + cfg.camera.mount_forward * sin);
    let (rx, ry) = (x - cx, y - cy);
    let dist = rx.hypot(ry);
    let fwd = rx * cos + ry * sin;
    let side = -rx * sin + ry * cos;
    let margin = 3.0 / dist.max(1.0);
    dist <= CAR_DRAW_DISTANCE + 5.0
        && fwd > -3.0
        && side.atan2(fwd).abs() <= (cfg.camera.fov * 0.5).to_radians() + margin
}

#[test]
fn no_car_appears_or_disappears_where_the_cameras_can_see() {
    let cfg = HighwayConfig::default();
    for (seed, speed) in [(1, 0.0), (2, 20.0), (3, 45.0)] {
        let mut e = build(&cfg, &state_modality(""));
        e.reset(seed);
        let positions = |e: &Highway| -> BTreeMap<u32, (f32, f32, bool)> {
            let road = e.road();
            e.traffic()
                .cars
                .iter()
                .map(|c| {
                    let (x, y, _) = road.world(c.s, c.d);
                    (c.id, (c.s, c.d, in_view(e, &cfg, x, y)))
                })
                .collect()
        };
        let mut before = positions(&e);
        let mut seen = 0;
        drive(&mut e, speed, 1000, |e, k| {
            let now = positions(e);
            for (id, &(s, _, visible)) in &now {
                if visible {
                    seen += 1;
                    let was = before.get(id);
                    assert!(was.is_some(), "seed {seed}, step {k}: car {id} appeared in view at s {s}");
                    assert!((was.unwrap().0 - s).abs() < 3.0, "car {id} jumped in view");
                }
            }
            for (id, &(s, _, visible)) in &before {
                assert!(!visible || now.contains_key(id), "seed {seed}, step {k}: car {id} vanished in view at s {s}");
            }
            before = now;
        });
        assert!(seen > 1000, "cars are in view most of the episode ({seen} car-steps)");
    }
}

#[test]
fn traffic_keeps_coming_so_collisions_are_possible_all_episode() {
    // A blind ego at 30 m/s in its lane keeps meeting slower cars ahead, long after 10 s.
    let cfg = HighwayConfig::default();
    let mut e = build(&cfg, &state_modality(""));
    e.reset(5);
    let mut late_leaders = 0;
    drive(&mut e, 30.0, 1000, |e, k| {
        let (s, d) = ego_sd(e);
        let close_ahead = e.traffic().cars.iter().any(|c| (c.d - d).abs() < 1.5 && (0.0..20.0).contains(&(c.s - s)));
        if k > 200 && close_ahead {
            late_leaders += 1;
        }
    });
    assert!(late_leaders > 20, "only {late_leaders} steps after 10 s with a car close ahead in the ego's lane");
}

#[test]
fn persistent_traffic_alone_does_not_crash_among_itself() {
    let cfg = HighwayConfig::default();
    for seed in 0..3 {
        let mut e = build(&cfg, &state_modality(""));
        e.reset(seed);
        // The ego moves with traffic at 18 m/s in its lane; cars must never overlap each other.
        let mut changes = 0;
        let mut lanes: BTreeMap<u32, usize> = BTreeMap::new();
        drive(&mut e, 18.0, 1000, |e, _| {
            let road = e.road();
            let cars = &e.traffic().cars;
            for c in cars {
                if lanes.insert(c.id, c.lane).is_some_and(|l| l != c.lane) {
                    changes += 1;
                }
            }
            let boxes: Vec<_> = cars.iter().map(|c| c.footprint(road)).collect();
            for i in 0..boxes.len() {
                for j in i + 1..boxes.len() {
                    assert!(boxes[i].overlap(&boxes[j]).is_none(), "seed {seed}: cars {i} and {j} collide");
                }
            }
        });
        assert!(changes > 0, "MOBIL changed no lane in 1000 steps");
    }
}

#[test]
fn the_privileged_state_lists_a_hand_placed_car_relative_to_the_ego() {
    let cfg = config("cars = 1");
    let mods = state_modality("vehicles = 2");
    let spec = cfg.spec(&mods);
    assert_eq!(spec.modalities[0].frame_len(), STATE_DIM + 2 * VEHICLE_FEATURES);
    let mut e = build(&cfg, &mods);
    e.reset(0);
    let lane_width = e.road().lane_width;
    let (s, d) = (200.0, e.road().lane_centre(1));
    place_ego(&mut e, s, d, 20.0);
    {
        let car = &mut e.traffic_mut().cars[0];
        (car.s, car.d, car.lane, car.speed, car.lateral_speed) = (s + 30.0, d + lane_width, 2, 26.0, 0.0);
    }
    let v = e.state(2, false);
    assert_eq!(v.len(), 14);
    let want = [1.0, 0.3, 1.0, 6.0 / 30.0, 0.0];
    for (k, (a, b)) in v[4..9].iter().zip(want).enumerate() {
        assert!((a - b).abs() < 1e-3, "feature {k}: {a} vs {b} ({v:?})");
    }
    assert_eq!(&v[9..], &[0.0; 5], "the missing second car is zero-padded");
    assert!((v[0] - 20.0 / 30.0).abs() < 1e-5);
    // The observation carries the same vector.
    let obs = e.step(&[0.0, 0.0]).observation;
    assert_eq!(obs.frames[0].len(), 14);
    assert_eq!(obs.frames[0][4], 1.0);
}

#[test]
fn the_lane_view_lists_the_nearest_car_ahead_and_behind_in_each_lane() {
    use mmrl::plugins::env::highway::LANE_FEATURES;
    let cfg = config("cars = 3");
    let mods = state_modality("lanes = true");
    let lanes = 4;
    assert_eq!(cfg.spec(&mods).modalities[0].frame_len(), STATE_DIM + lanes * LANE_FEATURES);
    let mut e = build(&cfg, &mods);
    e.reset(0);
    let (s, d) = (200.0, e.road().lane_centre(1));
    place_ego(&mut e, s, d, 20.0);
    let centre = |k| e.road().lane_centre(k);
    let (c0, c2) = (centre(0), centre(2));
    {
        let cars = &mut e.traffic_mut().cars;
        // Lane 0: one 40 m ahead at 23 m/s; lane 2: one 25 m behind at 26 m/s and one 200 m
        // ahead (beyond the 150 m view).
        (cars[0].s, cars[0].d, cars[0].lane, cars[0].speed) = (s + 40.0, c0, 0, 23.0);
        (cars[1].s, cars[1].d, cars[1].lane, cars[1].speed) = (s - 25.0, c2, 2, 26.0);
        (cars[2].s, cars[2].d, cars[2].lane, cars[2].speed) = (s + 200.0, c2, 2, 26.0);
    }
    let v = e.state(0, true);
    assert_eq!(v.len(), STATE_DIM + lanes * LANE_FEATURES);
    let lane = |k: usize| &v[STATE_DIM + k * LANE_FEATURES..STATE_DIM + (k + 1) * LANE_FEATURES];
    let close = |a: &[f32], b: &[f32]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-3);
    assert!(close(lane(0), &[1.0, 0.4, 0.1, 0.0, 0.0, 0.0]), "{:?}", lane(0));
    assert!(close(lane(1), &[0.0; 6]), "{:?}", lane(1));
    assert!(close(lane(2), &[0.0, 0.0, 0.0, 1.0, -0.25, 0.2]), "{:?}", lane(2));
    assert!(close(lane(3), &[0.0; 6]), "{:?}", lane(3));
    // Envs without traffic refuse the option, naming it.
    let pendulum: Box<dyn mmrl::plugin::EnvConfig> =
        toml::from_str::<toml::Table>("kind = \"pendulum\"").unwrap().try_into().unwrap();
    let err = pendulum.validate(&mods).unwrap_err();
    assert!(err.to_string().contains("lanes") && err.to_string().contains("highway"), "{err}");
}

#[test]
fn the_nearest_cars_come_first_and_the_blind_state_has_none() {
    let cfg = HighwayConfig::default();
    let mut e = build(&cfg, &state_modality("vehicles = 6"));
    let obs = e.reset(4);
    let v = &obs.frames[0];
    assert_eq!(v.len(), STATE_DIM + 6 * VEHICLE_FEATURES);
    let ds: Vec<f32> = (0..6).map(|k| v[STATE_DIM + k * VEHICLE_FEATURES + 1].abs()).collect();
    assert!(ds.windows(2).all(|w| w[0] <= w[1]), "sorted by |ds|: {ds:?}");
    assert!((0..6).all(|k| v[STATE_DIM + k * VEHICLE_FEATURES] == 1.0), "54 cars fill 6 slots");
    let mut blind = build(&cfg, &state_modality(""));
    assert_eq!(blind.reset(4).frames[0].len(), STATE_DIM);
}

#[test]
fn bad_vehicle_counts_are_refused_with_the_field() {
    let cfg = HighwayConfig::default();
    let err = cfg.validate(&state_modality("vehicles = 99")).unwrap_err().to_string();
    assert!(err.contains("vehicles") && err.contains("0..=32"), "{err}");
    let err = cfg.validate(&state_modality("vehicles = 2\ndim = 4")).unwrap_err().to_string();
    assert!(err.contains("14 values"), "{err}");
    let pendulum: Box<dyn EnvConfig> = toml::from_str("kind = \"pendulum\"").unwrap();
    let err = pendulum.validate(&state_modality("vehicles = 2")).unwrap_err().to_string();
    assert!(err.contains("highway"), "{err}");
}

#[test]
fn the_off_road_rule_fires_when_the_centre_crosses_the_outer_lane_line() {
    for margin in [0.0f32, 1.0] {
        let cfg = config(&format!("cars = 0\noff_road_margin = {margin}"));
        let half = {
            let mut e = build(&cfg, &state_modality(""));
            e.reset(0);
            e.road().half_width
        };
        for (d, off) in [
            (half + margin - 0.05, false),
            (half + margin + 0.05, true),
            (-(half + margin) + 0.05, false),
            (-(half + margin) - 0.05, true),
        ] {
            let mut e = build(&cfg, &state_modality(""));
            e.reset(0);
            place_ego(&mut e, 300.0, d, 0.0);
            let t = e.step(&[0.0, 0.0]);
            assert_eq!(t.terminated, off, "margin {margin}: centre at d = {d} (lanes end at {half})");
        }
    }
}

#[test]
fn persistent_traffic_is_deterministic_and_independent_of_the_sensors() {
    let cfg = HighwayConfig::default();
    let trace = |mods: Vec<ModalitySpec>| {
        let mut e = build(&cfg, &mods);
        e.reset(9);
        let mut out = Vec::new();
        for k in 0..300 {
            e.step(&[0.0, if k < 100 { 1.0 } else { 0.2 }]);
            out.extend(e.traffic().cars.iter().map(|c| (c.id, c.s.to_bits(), c.d.to_bits())));
        }
        out
    };
    let camera: Box<dyn ModalityConfig> = toml::from_str("kind = \"rgb\"\nheight = 32\nwidth = 32").unwrap();
    let a = trace(state_modality(""));
    assert_eq!(a, trace(state_modality("")));
    assert_eq!(a, trace(vec![camera.spec()]), "rendering draws no traffic randomness");
}

#[test]
fn the_ego_lane_view_puts_the_lanes_beside_and_at_the_ego_in_fixed_places() {
    use mmrl::plugins::env::highway::EGO_LANE_FEATURES;
    let cfg = config("cars = 3");
    let mods = state_modality("ego_lanes = true");
    assert_eq!(cfg.spec(&mods).modalities[0].frame_len(), STATE_DIM + EGO_LANE_FEATURES);
    let mut e = build(&cfg, &mods);
    e.reset(0);
    let s = 200.0;
    let centre = |e: &Highway, k| e.road().lane_centre(k);
    let (c0, c1, c2) = (centre(&e, 0), centre(&e, 1), centre(&e, 2));
    {
        let cars = &mut e.traffic_mut().cars;
        // Lane 0: one 40 m ahead at 23 m/s; lane 1: one 30 m ahead at 14 m/s; lane 2: one 25 m
        // behind at 26 m/s.
        (cars[0].s, cars[0].d, cars[0].lane, cars[0].speed) = (s + 40.0, c0, 0, 23.0);
        (cars[1].s, cars[1].d, cars[1].lane, cars[1].speed) = (s + 30.0, c1, 1, 14.0);
        (cars[2].s, cars[2].d, cars[2].lane, cars[2].speed) = (s - 25.0, c2, 2, 26.0);
    }
    let close = |a: &[f32], b: &[f32]| a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-3);
    let view = |e: &Highway| {
        let mut v = Vec::new();
        e.ego_lane_view(&mut v);
        v
    };
    // In lane 1, 0.7 m off its centre towards lane 2: right is lane 0, own lane 1, left lane 2.
    let offset = 0.7 * (c2 - c1).signum();
    place_ego(&mut e, s, c1 + offset, 20.0);
    let v = view(&e);
    assert_eq!(v.len(), EGO_LANE_FEATURES);
    assert!((v[0] - offset / 3.5).abs() < 1e-3, "offset {}", v[0]);
    assert!(close(&v[1..8], &[1.0, 1.0, 0.4, 0.1, 0.0, 0.0, 0.0]), "right {:?}", &v[1..8]);
    assert!(close(&v[8..15], &[1.0, 1.0, 0.3, -0.2, 0.0, 0.0, 0.0]), "own {:?}", &v[8..15]);
    assert!(close(&v[15..22], &[1.0, 0.0, 0.0, 0.0, 1.0, -0.25, 0.2]), "left {:?}", &v[15..22]);
    // In lane 0 the lane to its right does not exist, and the car 40 m ahead is its own.
    place_ego(&mut e, s, c0, 20.0);
    let v = view(&e);
    assert!(close(&v[1..8], &[0.0; 7]), "no lane right of lane 0: {:?}", &v[1..8]);
    assert!(close(&v[8..15], &[1.0, 1.0, 0.4, 0.1, 0.0, 0.0, 0.0]), "own {:?}", &v[8..15]);
    // The observation carries it after the blind state.
    let obs = e.reset(0).frames[0].clone();
    assert_eq!(obs.len(), STATE_DIM + EGO_LANE_FEATURES);
}

#[test]
fn a_rear_end_at_speed_is_a_crash_that_ends_the_episode_unless_the_rule_is_off() {
    let outcome = |extra: &str| {
        let cfg = config(&format!("cars = 1\n{extra}"));
        let mut e = build(&cfg, &state_modality(""));
        e.reset(0);
        let (s, d) = (300.0, e.road().lane_centre(1));
        place_ego(&mut e, s, d, 20.0);
        {
            let car = &mut e.traffic_mut().cars[0];
            (car.s, car.d, car.lane, car.speed, car.desired_speed) = (s + 15.0, d, 1, 5.0, 5.0);
        }
        let mut first_contact = None;
        for k in 0..60 {
            let t = e.step(&[0.0, 1.0]);
            if t.info["collision"] > 0.0 && first_contact.is_none() {
                first_contact = Some((k, t.info["collision"]));
            }
            if t.terminated {
                return (first_contact, Some(k));
            }
        }
        (first_contact, None)
    };
    let (contact, end) = outcome("");
    let (k, impulse) = contact.expect("the ego hits the slow car");
    assert!(impulse >= 2500.0, "a 15 m/s closing speed gives {impulse} N s");
    assert_eq!(end, Some(k), "the crash ends the episode at the impact");
    let (contact, end) = outcome("crash_impulse = 0.0");
    assert!(contact.is_some());
    assert_ne!(end, Some(contact.unwrap().0), "without the rule the impact alone ends nothing");
}

#[test]
fn a_lane_change_into_a_cars_side_is_a_crash_by_default_but_was_not_at_2500_n_s() {
    // The ego drifts into the next lane at 1.2 m/s sideways, a car there 2 m ahead at its speed
    // (level with it, the car would take the ego for its leader and brake away).
    let outcome = |extra: &str| {
        let cfg = config(&format!("cars = 1\n{extra}"));
        let mut e = build(&cfg, &state_modality(""));
        e.reset(0);
        let (s, d) = (300.0, e.road().lane_centre(1));
        let d_next = e.road().lane_centre(2);
        let (x0, y0, h) = e.road().world(s, d);
        let (x1, y1, _) = e.road().world(s, d + (d_next - d).signum());
        let (lx, ly) = (x1 - x0, y1 - y0);
        let (fx, fy) = (h.cos(), h.sin());
        place_ego(&mut e, s, d, 15.0);
        e.ego_mut().yaw = (15.0 * fy + 1.2 * ly).atan2(15.0 * fx + 1.2 * lx);
        {
            let car = &mut e.traffic_mut().cars[0];
            (car.s, car.d, car.lane, car.speed, car.desired_speed) = (s + 2.0, d_next, 2, 15.0, 15.0);
        }
        for k in 0..60 {
            let t = e.step(&[0.0, 0.0]);
            if t.info["collision"] > 0.0 {
                return (k, t.info["collision"], t.terminated);
            }
            assert!(!t.terminated, "ended at tick {k} before any contact");
        }
        panic!("the ego never reached the car beside it");
    };
    let (k, impulse, ended) = outcome("");
    assert!((500.0..2500.0).contains(&impulse), "a 1.2 m/s side swipe gives {impulse} N s");
    assert!(ended, "the side swipe at tick {k} ends the episode by default");
    let (_, _, ended) = outcome("crash_impulse = 2500.0");
    assert!(!ended, "at the old 2500 N s threshold the same swipe ended nothing");
}

#[test]
fn a_state_agent_meets_the_same_episode_under_every_weather() {
    // State agents do not render, so a calibration study's ClearNight repeats its ClearNoon.
    let cfg = HighwayConfig::default();
    let run = |condition: &str| {
        let mods = state_modality("vehicles = 4");
        let mut e = cfg.build_highway(&cfg.spec(&mods).modalities, condition).unwrap();
        let mut out = e.reset(3).frames;
        for k in 0..400 {
            let t = e.step(&[0.1 * ((k % 7) as f32 - 3.0) / 3.0, 0.6]);
            out.extend(t.observation.frames);
            out.push(vec![t.reward, f32::from(u8::from(t.terminated))]);
        }
        out
    };
    let noon = run("ClearNoon");
    for condition in ["ClearNight", "HardRainNight", "Dynamic"] {
        assert_eq!(noon, run(condition), "{condition}");
    }
}

#[test]
fn the_highway_example_shows_the_default_task() {
    // `mmrl example highway` is what users copy: its crash rule and traffic must be the defaults.
    let info = mmrl::plugin::registry::find("highway").into_iter().next().expect("highway is registered");
    let mut table: toml::Table = toml::from_str(info.example).unwrap();
    assert_eq!(table.remove("kind").and_then(|k| k.as_str().map(String::from)).as_deref(), Some("highway"));
    let shown: HighwayConfig = table.try_into().unwrap();
    let default = HighwayConfig::default();
    assert_eq!(shown.crash_impulse, default.crash_impulse);
    assert_eq!(shown.traffic.plan(None, 4).unwrap(), default.traffic.plan(None, 4).unwrap());
    assert_eq!(shown.action_repeat, default.action_repeat);
}
