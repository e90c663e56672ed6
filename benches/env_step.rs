//! Highway env speed: a full step (physics + render + RGB pipeline + DVS + depth) with all
//! three cameras at 64 and 128 px, at noon, at night and in hard rain; the renderer alone (a
//! depth-only step); the event model alone; the default persistent traffic against the released
//! code's at noon and physics-only. Single-threaded by construction (the env uses one core).

use criterion::{Criterion, criterion_group, criterion_main};
use mmrl::plugin::{EnvConfig, ModalityConfig, ModalitySpec};
use mmrl::plugins::env::highway::HighwayConfig;
use mmrl::plugins::env::highway::dvs::{Dvs, DvsConfig};
use std::hint::black_box;

fn cameras(side: usize) -> Vec<ModalitySpec> {
    let text = format!(
        "[[m]]\nkind = \"rgb\"\nheight = {side}\nwidth = {side}\n[[m]]\nkind = \"events\"\nheight = {side}\nwidth = {side}\n\
         [[m]]\nkind = \"depth\"\nheight = {side}\nwidth = {side}\n"
    );
    let t: toml::Table = toml::from_str(&text).unwrap();
    let mods: Vec<Box<dyn ModalityConfig>> = t["m"].clone().try_into().unwrap();
    mods.iter().map(|m| m.spec()).collect()
}

fn bench(c: &mut Criterion) {
    let cfg = HighwayConfig::default();
    // The released code's traffic (20 cars spawned once) beside the default persistent traffic
    // (54 cars kept around the ego), measured in the same run: what the traffic costs.
    let released: HighwayConfig = toml::from_str("traffic = { preset = \"released\" }").unwrap();
    // The camera pipeline before CARLA's bloom and the opt-in noise / depth blur (bit-identical
    // to the earlier defaults), beside today's defaults in the same run: what bloom costs.
    let earlier_camera: HighwayConfig =
        toml::from_str("[camera]\nbloom_intensity = 0.0\nblur_radius = 2.0\nnoise_read = 0.6\nnoise_shot = 0.06\n")
            .unwrap();
    for side in [64usize, 128] {
        let cases = [
            ("ClearNoon", &cfg, ""),
            ("ClearNoon", &released, "_released_traffic"),
            ("ClearNoon", &earlier_camera, "_earlier_camera"),
            ("ClearNight", &cfg, ""),
            ("ClearNight", &earlier_camera, "_earlier_camera"),
            ("HardRainNoon", &cfg, ""),
        ];
        for (condition, cfg, suffix) in cases {
            let mods = cfg.spec(&cameras(side)).modalities;
            let mut env = cfg.build(&mods, condition).unwrap();
            env.reset(0);
            let mut k = 0u32;
            c.bench_function(&format!("highway_step_rgb_events_depth_{side}px_{condition}{suffix}"), |b| {
                b.iter(|| {
                    k += 1;
                    let t = env.step(&[0.02 * ((k % 20) as f32 - 10.0) / 10.0, 0.5]);
                    if t.terminated || t.truncated {
                        env.reset(u64::from(k));
                    }
                    black_box(t.reward)
                })
            });
        }
    }
    // The renderer alone (plus ~6 us of physics): a depth camera needs no RGB pipeline or DVS.
    for side in [64usize, 128] {
        let mods = cfg.spec(&cameras(side)[2..]).modalities;
        let mut env = cfg.build(&mods, "ClearNoon").unwrap();
        env.reset(0);
        c.bench_function(&format!("highway_step_depth_only_renderer_{side}px"), |b| {
            b.iter(|| {
                let t = env.step(&[0.0, 0.5]);
                if t.terminated || t.truncated {
                    env.reset(1);
                }
                black_box(t.reward)
            })
        });
    }
    for (cfg, suffix) in [(&cfg, ""), (&released, "_released_traffic")] {
        c.bench_function(&format!("highway_physics_only_state_modality{suffix}"), |b| {
            let state: toml::Table = toml::from_str("[[m]]\nkind = \"state\"\n").unwrap();
            let mods: Vec<Box<dyn ModalityConfig>> = state["m"].clone().try_into().unwrap();
            let specs = cfg.spec(&mods.iter().map(|m| m.spec()).collect::<Vec<_>>()).modalities;
            let mut env = cfg.build(&specs, "ClearNoon").unwrap();
            env.reset(0);
            b.iter(|| {
                let t = env.step(&[0.0, 0.5]);
                if t.terminated || t.truncated {
                    env.reset(1);
                }
                black_box(t.reward)
            })
        });
    }
    // The event model alone at 128 px, worst case: every pixel's log intensity swings by up to
    // 3 per step (several threshold crossings per pixel, ~50k events per step).
    let n = 128 * 128;
    let mut dvs = Dvs::new(&DvsConfig::default(), 128, 128);
    let grey = vec![128.0f32; n];
    let mut frames: Vec<Vec<f32>> =
        (0..8).map(|k| (0..n).map(|p| ((p % 128) as f32 * 0.2 + k as f32).sin() * 1.5 - 2.0).collect()).collect();
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0);
    let mut events = Vec::new();
    let mut i = 0usize;
    c.bench_function("dvs_event_model_128px", |b| {
        b.iter(|| {
            i += 1;
            events.clear();
            let f = &mut frames[i % 8];
            dvs.step(f, &grey, i as f64 * 0.05, (i + 1) as f64 * 0.05, &mut rng, &mut events);
            black_box(events.len())
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).measurement_time(std::time::Duration::from_secs(3));
    targets = bench
}
criterion_main!(benches);
