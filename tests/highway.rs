//! The driving simulator end to end: determinism, weather effects on the cameras, traffic
//! safety, impacts, and the event camera on a static scene.

use mmrl::plugin::{Env, EnvConfig, ModalityConfig, ModalitySpec};
use mmrl::plugins::env::highway::render::Surface;
use mmrl::plugins::env::highway::traffic::Traffic;
use mmrl::plugins::env::highway::weather::BUILT_IN;
use mmrl::plugins::env::highway::{Highway, HighwayConfig, TICK};
use rand::SeedableRng;
use std::collections::hash_map::DefaultHasher;
use std::hash::{Hash, Hasher};

fn cameras(side: usize) -> Vec<ModalitySpec> {
    let text = format!(
        "[[m]]\nkind = \"rgb\"\nheight = {side}\nwidth = {side}\nstack = 1\n\
         [[m]]\nkind = \"events\"\nheight = {side}\nwidth = {side}\nstack = 1\n\
         [[m]]\nkind = \"depth\"\nheight = {side}\nwidth = {side}\nstack = 1\n"
    );
    let t: toml::Table = toml::from_str(&text).unwrap();
    let mods: Vec<Box<dyn ModalityConfig>> = t["m"].clone().try_into().unwrap();
    mods.iter().map(|m| m.spec()).collect()
}

fn config(extra: &str) -> HighwayConfig {
    toml::from_str(extra).unwrap()
}

fn env(cfg: &HighwayConfig, condition: &str, side: usize) -> Highway {
    cfg.build_highway(&cfg.spec(&cameras(side)).modalities, condition).unwrap()
}

fn hash(frames: &[Vec<f32>]) -> u64 {
    let mut h = DefaultHasher::new();
    for f in frames {
        for v in f {
            v.to_bits().hash(&mut h);
        }
    }
    h.finish()
}

fn mean(v: &[f32]) -> f32 {
    v.iter().sum::<f32>() / v.len() as f32
}

#[test]
fn the_same_seed_gives_identical_frames_and_another_seed_does_not() {
    let cfg = HighwayConfig::default();
    let run = |seed| {
        let mut e = env(&cfg, "HardRainNight", 48);
        let mut hashes = vec![hash(&e.reset(seed).frames)];
        for k in 0..15 {
            hashes.push(hash(&e.step(&[0.05 * (k % 3) as f32 - 0.05, 0.7]).observation.frames));
        }
        hashes
    };
    assert_eq!(run(7), run(7));
    assert_ne!(run(7), run(8));
}

#[test]
fn every_condition_renders_a_different_image_and_night_is_darker_than_noon() {
    let cfg = HighwayConfig::default();
    let mut seen = Vec::new();
    let mut brightness = std::collections::BTreeMap::new();
    for name in BUILT_IN {
        let mut e = env(&cfg, name, 48);
        e.reset(3);
        let obs = e.step(&[0.0, 0.5]).observation;
        brightness.insert(name, mean(&obs.frames[0]));
        let h = hash(&obs.frames[..1]);
        assert!(!seen.contains(&h), "{name} renders the same RGB as an earlier condition");
        seen.push(h);
    }
    for (night, noon) in [("ClearNight", "ClearNoon"), ("CloudyNight", "CloudyNoon"), ("WetNight", "WetNoon")] {
        assert!(
            brightness[night] < 0.3 * brightness[noon],
            "{night} {} vs {noon} {}",
            brightness[night],
            brightness[noon]
        );
    }
}

#[test]
fn dazzling_sun_saturates_rgb_near_the_sun_while_depth_is_unchanged() {
    let cfg = config("cars = 0");
    let mut sunny = env(&cfg, "DazzlingSunlight", 64);
    let mut noon = env(&cfg, "ClearNoon", 64);
    let a = sunny.reset(1);
    let b = noon.reset(1);
    assert_eq!(a.frames[2], b.frames[2], "depth does not depend on the weather");
    // The sun is straight ahead 10 deg up: row = 32 - 32 * tan(10) / tan(30), column 32.
    let row = (32.0 - 32.0 * 10f32.to_radians().tan() / 30f32.to_radians().tan()) as usize;
    let n = 64 * 64;
    let mut saturated = 0;
    for dr in 0..5 {
        for dc in 0..5 {
            let p = (row + dr - 2) * 64 + 30 + dc;
            if (0..3).all(|k| a.frames[0][k * n + p] >= 250.0) {
                saturated += 1;
            }
        }
    }
    assert!(saturated >= 3, "only {saturated} saturated pixels around the sun");
    let noon_max = (0..n).filter(|&p| (0..3).all(|k| b.frames[0][k * n + p] >= 250.0)).count();
    assert!(noon_max < saturated.max(1) * 4, "noon has {noon_max} saturated pixels");
}

#[test]
fn fog_lowers_contrast_with_distance() {
    // Lane markings against asphalt: their contrast at 10 m vs at 120 m, with and without fog.
    let fog = config("cars = 0\n[weather.Fog]\nfog_density = 60.0\nfog_distance = 5.0\nfog_falloff = 0.1\n");
    let contrast = |condition: &str, far: bool| {
        let mut e = env(&fog, condition, 128);
        e.reset(2);
        let r = e.renderer().unwrap();
        let (lo, hi) = if far { (100.0, 140.0) } else { (8.0, 12.0) };
        let lum: Vec<f32> = r
            .depth
            .iter()
            .zip(&r.radiance)
            .zip(&r.surfaces)
            .filter(|((d, _), s)| **s == Surface::Ground && (lo..hi).contains(*d))
            .map(|((_, c), _)| 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2])
            .collect();
        let max = lum.iter().copied().fold(0.0f32, f32::max);
        let min = lum.iter().copied().fold(f32::INFINITY, f32::min);
        (max - min) / (max + min)
    };
    let (near, far) = (contrast("Fog", false), contrast("Fog", true));
    let clear_far = contrast("ClearNoon", true);
    assert!(far < 0.5 * near, "fog: near contrast {near}, far {far}");
    assert!(far < 0.5 * clear_far, "far contrast with fog {far} vs clear {clear_far}");
}

#[test]
fn a_static_scene_gives_zero_events() {
    let cfg = config("cars = 0\n[dvs]\nhot_pixel_fraction = 0.0\n");
    let mut e = env(&cfg, "ClearNoon", 48);
    e.reset(0);
    for _ in 0..5 {
        let obs = e.step(&[0.0, -1.0]).observation;
        assert!(obs.frames[1].iter().all(|&v| v == 0.0), "a stopped ego in an empty world sees no events");
    }
    // Driving makes events.
    let mut moving = 0.0;
    for _ in 0..20 {
        moving += e.step(&[0.0, 1.0]).observation.frames[1].iter().map(|v| v.abs()).sum::<f32>();
    }
    assert!(moving > 0.0);
}

#[test]
fn released_traffic_alone_runs_1000_steps_without_collisions() {
    let cfg = HighwayConfig::default();
    let road = mmrl::plugins::env::highway::road::Road::new(&cfg.road);
    for seed in 0..3 {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut t = Traffic::spawn(&road, 20, (114.0, 300.0), cfg.speed_limit, [1.3, 1.6], &mut rng);
        let mut changes = 0;
        for _ in 0..1000 {
            let lanes: Vec<usize> = t.cars.iter().map(|c| c.lane).collect();
            t.step(&road, TICK, &[]);
            changes += t.cars.iter().zip(&lanes).filter(|(c, l)| c.lane != **l).count();
            let boxes: Vec<_> = t.cars.iter().map(|c| c.footprint(&road)).collect();
            for i in 0..boxes.len() {
                for j in i + 1..boxes.len() {
                    assert!(boxes[i].overlap(&boxes[j]).is_none(), "seed {seed}: cars {i} and {j} collide");
                }
            }
        }
        assert!(changes > 0, "MOBIL changed no lane in 1000 steps");
        assert!(t.cars.iter().all(|c| c.speed > 20.0), "traffic flows at speed");
    }
}

#[test]
fn a_head_on_impact_yields_the_expected_impulse_and_penalty() {
    let cfg = config("cars = 1");
    let spec = cfg.spec(&cameras(32)[2..]).modalities;
    let mut e = cfg.build_highway(&spec, "ClearNoon").unwrap();
    e.reset(0);
    // Put the one car stopped 10 m ahead of the ego in its lane; the ego at 20 m/s.
    let (s, d, _) = e.road().locate(e.ego().x, e.ego().y);
    {
        let car = &mut e.traffic_mut().cars[0];
        car.s = s + 10.0;
        car.d = d;
        car.speed = 0.0;
        car.desired_speed = 0.01;
    }
    e.ego_mut().speed = 20.0;
    let mut total = 0.0;
    let mut reward = 0.0;
    for _ in 0..10 {
        let t = e.step(&[0.0, 1.0]);
        total += t.info["collision"];
        reward += t.reward;
        if total > 0.0 {
            break;
        }
    }
    // Reduced mass 1850 * m / (1850 + m) for the 1200..2500 kg bodies, times ~20 m/s, times 1.1.
    assert!((1.0e4..4.0e4).contains(&total), "impulse {total} N s");
    assert!(reward < -5.0, "lambda_c * impulse dominates the step reward: {reward}");
    assert_eq!(e.crashed_cars(), 1);
}

#[test]
fn bad_highway_configs_are_refused_with_the_field_and_the_valid_values() {
    let cfg = HighwayConfig::default();
    let mut mods = cameras(64);
    mods[2] = cameras(48)[2].clone();
    let err = cfg.validate(&mods).unwrap_err().to_string();
    assert!(err.contains("share one render"), "{err}");
    let err = cfg.validate(&cameras(16)).unwrap_err().to_string();
    assert!(err.contains("at least 32x32"), "{err}");
    let err = cfg.build(&cameras(32), "Foggy").err().unwrap().to_string();
    assert!(err.contains("ClearNoon") && err.contains("DazzlingSunlight"), "{err}");
    let bad: Result<HighwayConfig, _> = toml::from_str("[dvs]\nthreshold = 0.3\n");
    assert!(bad.unwrap_err().to_string().contains("positive_threshold"));
    let err = config("[camera]\nfov = 0.0\n").validate(&cameras(32)).unwrap_err().to_string();
    assert!(err.contains("camera.fov"), "{err}");
}

#[test]
fn every_weather_parameter_has_a_visible_effect() {
    let base = "cloudiness = 30.0\nprecipitation = 50.0\nprecipitation_deposits = 50.0\nwind_intensity = 30.0\n\
                sun_azimuth_angle = 200.0\nsun_altitude_angle = 30.0\nfog_density = 30.0\nfog_distance = 20.0\n\
                fog_falloff = 0.5\nwetness = 50.0\nscattering_intensity = 1.0\nmie_scattering_scale = 0.03\n\
                rayleigh_scattering_scale = 0.0331\n";
    let changed = [
        ("cloudiness", "80.0"),
        ("precipitation", "90.0"),
        ("precipitation_deposits", "90.0"),
        ("wind_intensity", "90.0"),
        ("sun_azimuth_angle", "100.0"),
        ("sun_altitude_angle", "60.0"),
        ("fog_density", "70.0"),
        ("fog_distance", "60.0"),
        ("fog_falloff", "2.0"),
        ("wetness", "100.0"),
        ("scattering_intensity", "0.2"),
        ("mie_scattering_scale", "0.3"),
        ("rayleigh_scattering_scale", "0.1"),
    ];
    let render = |params: &str| {
        // The released spawn: five cars just ahead, in view of every effect.
        let cfg = config(&format!("cars = 5\ntraffic = {{ preset = \"released\" }}\n[weather.Test]\n{params}"));
        let mut e = env(&cfg, "Test", 48);
        e.reset(4);
        e.step(&[0.0, 0.5]).observation.frames[0].clone()
    };
    let reference = render(base);
    for (field, value) in changed {
        let params: String =
            base.lines()
                .map(|l| {
                    if l.starts_with(&format!("{field} =")) { format!("{field} = {value}\n") } else { format!("{l}\n") }
                })
                .collect();
        let img = render(&params);
        let diff: f32 = img.iter().zip(&reference).map(|(a, b)| (a - b).abs()).sum::<f32>() / img.len() as f32;
        assert!(diff > 0.05, "changing {field} to {value} changed the RGB image by only {diff} grey levels per value");
    }
}

#[test]
fn the_papers_replay_buffer_fits_in_10_gib_at_the_highways_event_density() {
    // The densest weather for events (rain streaks, puddle reflections), 128 px, stacks of 3,
    // a lane-keeping driver; the real replay buffer, full, gives bytes per transition (its
    // frame slack is larger at this small capacity than at 100,000, so this over-estimates).
    let cfg = HighwayConfig::default();
    let mut specs = cfg.spec(&cameras(128)).modalities;
    for m in &mut specs {
        m.stack = 3;
    }
    let mut e = cfg.build_highway(&specs, "HardRainNoon").unwrap();
    let steps = 150;
    let mut buffer = mmrl::replay::ReplayBuffer::new(&specs, 2, steps);
    buffer.start_episode(&e.reset(0));
    let mut nonzero = 0usize;
    for _ in 0..steps {
        let ego = *e.ego();
        let (_, d, h) = e.road().locate(ego.x, ego.y);
        let lane = e.road().lane_centre(e.road().lane_at(d).unwrap_or(1));
        let action = [(0.08 * (d - lane) + (ego.yaw - h)).clamp(-0.3, 0.3), if ego.speed < 20.0 { 0.6 } else { 0.0 }];
        let t = e.step(&action);
        nonzero += t.observation.frames[1].iter().filter(|v| **v != 0.0).count();
        buffer.push(&action, t.reward, &t.observation, t.terminated, t.truncated);
        if t.terminated || t.truncated {
            buffer.start_episode(&e.reset(1));
        }
    }
    let per_transition = buffer.bytes_per_transition();
    let total = 100_000.0 * per_transition;
    eprintln!(
        "{:.0} non-zero event values per frame; {per_transition:.0} B per transition -> {:.2} GiB for 100,000",
        nonzero as f64 / steps as f64,
        total / (1u64 << 30) as f64
    );
    assert!(nonzero > 0, "the drive produced events");
    assert!(total < 10.0 * (1u64 << 30) as f64, "{per_transition} B per transition");
}

#[test]
fn dvs_sub_frames_spread_sorted_events_over_the_step() {
    let cfg = config("cars = 10\n[dvs]\nsub_frames = 4\nhot_pixel_fraction = 0.0\n");
    let mut e = env(&cfg, "ClearNoon", 48);
    e.reset(5);
    let mut seen = [false; 4];
    for k in 1..=30 {
        e.step(&[0.0, 1.0]);
        let (t1, t0) = (f64::from(TICK) * (k + 5) as f64, f64::from(TICK) * (k + 4) as f64);
        let events = e.last_events();
        assert!(events.windows(2).all(|w| w[0].t <= w[1].t), "sorted across sub-frames");
        for ev in events {
            assert!(ev.t > t0 - 1e-9 && ev.t <= t1 + 1e-9, "{} outside ({t0}, {t1}]", ev.t);
            seen[(((ev.t - t0) / f64::from(TICK) * 4.0).ceil() as usize).clamp(1, 4) - 1] = true;
        }
    }
    assert_eq!(seen, [true; 4], "every quarter of the step has events");
}

/// Share of RGB pixels with every channel at 250 or more, after `steps` steps straight ahead.
fn saturated_share(cfg: &HighwayConfig, condition: &str, steps: usize) -> f32 {
    let mut e = env(cfg, condition, 64);
    let mut obs = e.reset(3);
    for _ in 0..steps {
        obs = e.step(&[0.0, 0.4]).observation;
    }
    let n = 64 * 64;
    let rgb = &obs.frames[0];
    (0..n).filter(|&p| (0..3).all(|k| rgb[k * n + p] >= 250.0)).count() as f32 / n as f32
}

#[test]
fn dazzling_sunlight_saturates_a_larger_share_of_rgb_pixels_than_clear_noon() {
    let cfg = config("cars = 0");
    let (dazzle, noon) = (saturated_share(&cfg, "DazzlingSunlight", 20), saturated_share(&cfg, "ClearNoon", 20));
    println!(
        "saturated RGB pixels after 1 s: DazzlingSunlight {:.1} %, ClearNoon {:.1} %",
        100.0 * dazzle,
        100.0 * noon
    );
    assert!(dazzle > 0.05 && dazzle > 5.0 * noon.max(0.001), "dazzle {dazzle}, noon {noon}");
    // CARLA's own metering range (1..12 EV100) on mmrl's physical radiance: every daylit
    // pixel lands in the top bin, so noon is overexposed too (why it is an option, not the default).
    let carla = config("cars = 0\n[camera]\nhistogram_log_min = 1.0\nhistogram_log_max = 12.0\n");
    let noon_carla = saturated_share(&carla, "ClearNoon", 20);
    println!("ClearNoon with CARLA's histogram range: {:.1} %", 100.0 * noon_carla);
    assert!(noon_carla > noon, "{noon_carla} vs {noon}");
}

#[test]
fn dynamic_weather_reaches_night_and_day_within_one_cycle() {
    // speed 40: one 785 s sun cycle in 19.6 env seconds (393 steps).
    let cfg = config("cars = 0\n[dynamic]\nspeed = 40.0\nstart = \"script\"\n");
    let mut e = env(&cfg, "Dynamic", 32);
    e.reset(0);
    let (mut night_frames, mut day_frames, mut lowest, mut highest) = (0, 0, f32::MAX, f32::MIN);
    let (mut darkest, mut brightest) = (f32::MAX, f32::MIN);
    for _ in 0..400 {
        let obs = e.step(&[0.0, 0.3]).observation;
        let altitude = e.weather().sun_altitude_angle;
        lowest = lowest.min(altitude);
        highest = highest.max(altitude);
        let brightness = mean(&obs.frames[0]);
        if altitude < -10.0 {
            night_frames += 1;
            darkest = darkest.min(brightness);
        } else if altitude > 30.0 {
            day_frames += 1;
            brightest = brightest.max(brightness);
        }
    }
    assert!(lowest < 0.0 && highest > 40.0, "sun altitude {lowest} .. {highest}");
    assert!(night_frames > 100 && day_frames > 30, "{night_frames} night, {day_frames} day frames");
    assert!(brightest > 4.0 * darkest, "day {brightest} vs night {darkest}");
    // The speed factor is validated.
    let bad: Result<HighwayConfig, _> = toml::from_str("[dynamic]\nspeed = -1.0\n");
    let err = bad.unwrap().validate(&cameras(32)).unwrap_err();
    assert!(err.to_string().contains("dynamic.speed"), "{err}");
}

#[test]
fn carlas_camera_defaults_have_no_sensor_noise_and_bloom_on() {
    let cfg = HighwayConfig::default();
    assert_eq!((cfg.camera.noise_read, cfg.camera.noise_shot, cfg.camera.blur_radius), (0.0, 0.0, 0.0));
    assert_eq!(cfg.camera.bloom_intensity, 0.675);
    // Without noise two renders of the same step agree exactly, whatever the noise seed would be;
    // bloom brightens the night's headlamp pool.
    let night = |extra: &str| {
        let mut e = env(&config(&format!("cars = 0\n[camera]\n{extra}")), "ClearNight", 48);
        mean(&e.reset(2).frames[0])
    };
    assert!(night("bloom_intensity = 0.675\n") > night("bloom_intensity = 0.0\n"));
}

#[test]
fn a_mixed_condition_draws_one_weather_per_episode_and_keeps_the_fixed_conditions_traffic() {
    let cfg = config("[mixed]\nDayNight = [\"ClearNoon\", \"ClearNight\"]\n");
    assert!(cfg.conditions().contains(&"DayNight".to_string()));
    let mut mixed = env(&cfg, "DayNight", 32);
    let (mut noon, mut night) = (env(&cfg, "ClearNoon", 32), env(&cfg, "ClearNight", 32));
    let mut seen = [0; 2];
    for seed in 0..16 {
        let frames = mixed.reset(seed).frames;
        let altitude = mixed.weather().sun_altitude_angle;
        // Every other draw of the episode is the fixed condition's: same frames as that weather.
        let fixed = if altitude > 0.0 { &mut noon } else { &mut night };
        assert_eq!(hash(&frames), hash(&fixed.reset(seed).frames), "seed {seed}");
        seen[usize::from(altitude < 0.0)] += 1;
        // The weather holds all episode.
        mixed.step(&[0.0, 0.5]);
        assert_eq!(mixed.weather().sun_altitude_angle, altitude);
    }
    assert!(seen[0] >= 3 && seen[1] >= 3, "noon / night episodes: {seen:?}");
    // A member that is not a fixed weather is refused where it is.
    let bad = config("[mixed]\nStorm = [\"ClearNoon\", \"Dynamic\"]\n");
    let err = bad.validate(&cameras(32)).unwrap_err();
    assert!(err.to_string().contains("mixed.Storm[1]"), "{err}");
}
