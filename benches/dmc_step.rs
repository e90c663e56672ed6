//! DMControl env speed (feature `mujoco`): one env step (action repeat 1: one control step of
//! physics plus the RGB + depth render) of cheetah-run and walker-walk at 84 and 128 px, the
//! render alone, and the physics alone. Single-threaded by construction.
//!   eval "$(scripts/setup-mujoco.sh --env)"; cargo bench --features mujoco --bench dmc_step

use criterion::{Criterion, criterion_group, criterion_main};
use mmrl::plugin::{Env, EnvConfig, ModalityConfig, ModalitySpec};
use mmrl::plugins::env::dmc::env::Dmc;
use mmrl::plugins::env::dmc::raycast::{Frame, render};
use mmrl::plugins::env::dmc::{DmcConfig, Task};
use std::hint::black_box;

fn cameras(side: usize) -> Vec<ModalitySpec> {
    let text = format!(
        "[[m]]\nkind = \"rgb\"\nheight = {side}\nwidth = {side}\n\
         [[m]]\nkind = \"depth\"\nheight = {side}\nwidth = {side}\nencoding = \"linear\"\nmax_range = 10.0\n"
    );
    let t: toml::Table = toml::from_str(&text).unwrap();
    let mods: Vec<Box<dyn ModalityConfig>> = t["m"].clone().try_into().unwrap();
    mods.iter().map(|m| m.spec()).collect()
}

fn stepping(env: &mut Dmc, k: &mut u32) -> f32 {
    *k += 1;
    let a = ((*k % 20) as f32 - 10.0) / 10.0;
    let t = env.step(&[a, -a, 0.5 * a, a, -0.5 * a, 0.3]);
    if t.truncated {
        env.reset(u64::from(*k));
    }
    t.reward
}

fn bench(c: &mut Criterion) {
    for task in [Task::CheetahRun, Task::WalkerWalk] {
        let cfg = DmcConfig { action_repeat: Some(1), ..DmcConfig::new(task) };
        for side in [84usize, 128] {
            let mut env = Dmc::new(&cfg, &cfg.spec(&cameras(side)).modalities).unwrap();
            env.reset(0);
            let mut k = 0u32;
            c.bench_function(&format!("dmc_{}_step_rgb_depth_{side}px", task.name()), |b| {
                b.iter(|| black_box(stepping(&mut env, &mut k)))
            });
            let scene = env.physics().scene();
            let mut frame = Frame::default();
            c.bench_function(&format!("dmc_{}_render_only_{side}px", task.name()), |b| {
                b.iter(|| {
                    render(black_box(&scene), side, side, &mut frame);
                    black_box(frame.depth[0])
                })
            });
        }
        let state: toml::Table = toml::from_str("[[m]]\nkind = \"state\"\n").unwrap();
        let mods: Vec<Box<dyn ModalityConfig>> = state["m"].clone().try_into().unwrap();
        let specs = cfg.spec(&mods.iter().map(|m| m.spec()).collect::<Vec<_>>()).modalities;
        let mut env = Dmc::new(&cfg, &specs).unwrap();
        env.reset(0);
        let mut k = 0u32;
        c.bench_function(&format!("dmc_{}_physics_only_state", task.name()), |b| {
            b.iter(|| black_box(stepping(&mut env, &mut k)))
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
