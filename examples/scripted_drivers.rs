//! Hand-written drivers on the highway, to see how far each observation can take an agent on a
//! traffic setting before any learning: the "blind" state (speed, lane offset, heading error,
//! wheel angle) allows no more than cruising at a fixed speed; the privileged state (`vehicles =
//! 8`) also allows following the car ahead and changing to the lane with the most room.
//!
//!   cargo run --release --example scripted_drivers -- [ENV_TOML] [EPISODES]
//!   cargo run --release --example scripted_drivers -- 'traffic = { preset = "released" }'
//!
//! Prints one Markdown row per driver: mean D (m) over the episodes (1000 steps, ClearNoon, seeds
//! 1000..), its per-episode values, and the collision steps (all, and after the first 10 s).

use mmrl::plugin::{Env, EnvConfig, ModalityConfig};
use mmrl::plugins::env::highway::{HighwayConfig, STATE_DIM, VEHICLE_FEATURES};

/// Nearest cars in the privileged state.
const VEHICLES: usize = 8;

/// A driver: the target speed (m/s) and lateral target (m, road offset) for a state vector.
enum Driver {
    /// Hold a fixed speed in the lane it starts in (all a blind driver can do).
    Cruise(f32),
    /// Stand for the given seconds, then hold a speed (a blind driver that waits for traffic
    /// spawned ahead of it to leave).
    WaitThenCruise(f32, f32),
    /// Hold a speed and sweep between the start lane and the next one inwards with the given
    /// period (s): what the blind SAC learner does (docs/results/calibration-repeat/traces/).
    Weave(f32, f32),
    /// Keep the lane; slow to keep a gap behind the car ahead.
    Follow,
    /// Follow, and move to an adjacent lane with more room ahead when it is clear beside.
    Overtake,
}

/// One car of the privileged state: (ds m, dd m, dv_s m/s).
fn cars(v: &[f32], lane_width: f32) -> impl Iterator<Item = (f32, f32, f32)> + '_ {
    (0..VEHICLES).filter_map(move |k| {
        let b = STATE_DIM + k * VEHICLE_FEATURES;
        (v.get(b) == Some(&1.0)).then(|| (v[b + 1] * 100.0, v[b + 2] * lane_width, v[b + 3] * 30.0))
    })
}

/// The speed to hold behind the nearest car ahead within 1.7 m laterally of `offset` (relative).
fn follow_speed(v: &[f32], lane_width: f32, offset: f32, speed: f32) -> f32 {
    let mut target = 40.0f32;
    for (ds, dd, dv) in cars(v, lane_width) {
        if ds > 0.0 && (dd - offset).abs() < 1.7 {
            let gap = ds - 5.0;
            target = target.min(speed + dv + (gap - 10.0 - speed) * 0.3);
        }
    }
    target
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let extra = args.get(1).cloned().unwrap_or_default();
    let episodes: u64 = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(10);
    let cfg: HighwayConfig = toml::from_str(&extra).unwrap_or_else(|e| panic!("the env table: {e}"));
    let modality: Box<dyn ModalityConfig> =
        toml::from_str(&format!("kind = \"state\"\nvehicles = {VEHICLES}")).unwrap();
    let spec = cfg.spec(&[modality.spec()]);
    let mut env = cfg.build_highway(&spec.modalities, "ClearNoon").unwrap_or_else(|e| panic!("{e}"));
    let (half, lane_width, lanes) = (env.road().half_width, env.road().lane_width, env.road().lanes);
    let drivers = [
        ("blind: cruise 3 m/s", Driver::Cruise(3.0)),
        ("blind: cruise 5 m/s", Driver::Cruise(5.0)),
        ("blind: cruise 8 m/s", Driver::Cruise(8.0)),
        ("blind: cruise 10 m/s", Driver::Cruise(10.0)),
        ("blind: cruise 12 m/s", Driver::Cruise(12.0)),
        ("blind: cruise 15 m/s", Driver::Cruise(15.0)),
        ("blind: cruise 20 m/s", Driver::Cruise(20.0)),
        ("blind: cruise 25 m/s", Driver::Cruise(25.0)),
        ("blind: wait 8 s, then 30 m/s", Driver::WaitThenCruise(8.0, 30.0)),
        ("blind: weave 12 m/s, 5 s", Driver::Weave(12.0, 5.0)),
        ("blind: weave 17 m/s, 5 s", Driver::Weave(17.0, 5.0)),
        ("blind: weave 17 m/s, 10 s", Driver::Weave(17.0, 10.0)),
        ("privileged: follow", Driver::Follow),
        ("privileged: follow + overtake", Driver::Overtake),
    ];
    println!("env: `{}`, {episodes} episodes each\n", if extra.is_empty() { "(defaults)" } else { &extra });
    println!("| driver | mean D (m) | per-episode D (m) | collision steps | after 10 s |\n|---|---|---|---|---|");
    for (name, driver) in drivers {
        let (mut distances, mut collisions, mut late) = (Vec::new(), 0, 0);
        for episode in 0..episodes {
            let mut obs = env.reset(1000 + episode);
            let mut distance = 0.0;
            let mut lane_target: Option<f32> = None;
            for step in 0..1000 {
                let v = &obs.frames[0];
                let (speed, d_ego) = (v[0] * 30.0, v[1] * half);
                let lane_of = |d: f32| ((d + half) / lane_width).floor().clamp(0.0, lanes as f32 - 1.0);
                let centre = |lane: f32| lane * lane_width - half + lane_width * 0.5;
                let mut want_d = *lane_target.get_or_insert(centre(lane_of(d_ego)));
                let target = match driver {
                    Driver::Cruise(v0) => v0,
                    Driver::WaitThenCruise(wait, v0) => {
                        if step as f32 * 0.05 < wait {
                            0.5
                        } else {
                            v0
                        }
                    }
                    Driver::Weave(v0, period) => {
                        let start = lane_target.map_or(0.0, lane_of);
                        let other = if start + 1.0 < lanes as f32 { start + 1.0 } else { start - 1.0 };
                        let phase = (step as f32 * 0.05 / period).fract();
                        want_d = centre(if phase < 0.5 { start } else { other });
                        v0
                    }
                    Driver::Follow => follow_speed(v, lane_width, want_d - d_ego, speed),
                    Driver::Overtake => {
                        // The adjacent or current lane with the most room ahead, if nobody is beside.
                        let mut best = (f32::NEG_INFINITY, want_d);
                        let here = lane_of(want_d);
                        for lane in [here - 1.0, here, here + 1.0] {
                            if !(0.0..lanes as f32).contains(&lane) {
                                continue;
                            }
                            let offset = centre(lane) - d_ego;
                            let mut room = 200.0f32;
                            let mut beside = false;
                            for (ds, dd, dv) in cars(v, lane_width) {
                                if (dd - offset).abs() < 2.5 {
                                    if ds > 0.0 {
                                        room = room.min(ds + 4.0 * dv);
                                    }
                                    beside |= lane != here && ds.abs() < 12.0;
                                }
                            }
                            let score = room - if lane == here { 0.0 } else { 15.0 };
                            if !beside && score > best.0 {
                                best = (score, centre(lane));
                            }
                        }
                        want_d = best.1;
                        lane_target = Some(want_d);
                        follow_speed(v, lane_width, want_d - d_ego, speed)
                    }
                };
                let throttle_brake = ((target - speed) * 0.5).clamp(-1.0, 1.0);
                let steer = ((d_ego - want_d) / half * 0.8 + v[2] * 2.0).clamp(-1.0, 1.0);
                let t = env.step(&[steer, throttle_brake]);
                distance += t.info["distance"];
                if t.info["collision"] > 0.0 {
                    collisions += 1;
                    late += usize::from(step >= 200);
                }
                obs = t.observation;
                if t.terminated || t.truncated {
                    break;
                }
            }
            distances.push(distance);
        }
        let mean = distances.iter().sum::<f64>() / distances.len() as f64;
        let each: Vec<String> = distances.iter().map(|d| format!("{d:.0}")).collect();
        println!("| {name} | {mean:.0} | {} | {collisions} | {late} |", each.join(", "));
    }
}
