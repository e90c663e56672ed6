//! Fixtures shared by the integration tests (each test file that needs them has `mod common;`).

#![allow(dead_code)] // each test binary uses its own part

use mmrl::config::Study;
use mmrl::plugin::Observation;
use mmrl::replay::ReplayBuffer;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Two 16x16 image modalities, tiny networks, the given fusion and value tables. One update per
/// step from the first learning step (`start_burst = false`) unless `extra_sac` names the burst
/// or a preset, so the tests' update counts and times stay small.
pub fn tiny_pixels(fusion: &str, value: &str, extra_sac: &str) -> String {
    let burst =
        if extra_sac.contains("start_burst") || extra_sac.contains("preset") { "" } else { "start_burst = false" };
    format!(
        r#"
[study]
name = "tiny"
seeds = 1
steps = 120
eval_every = 120
eval_episodes = 1
final_eval_episodes = 1

[env]
kind = "synthetic"
episode_length = 30

[[modality]]
kind = "rgb"
height = 16
width = 16
stack = 2

[[modality]]
kind = "events"
height = 16
width = 16
stack = 2
bins = 2

[encoder]
kind = "sac-ae"
filters = 8
latent = 8

[fusion]
{fusion}

[value]
{value}

[sac]
batch_size = 8
init_steps = 40
replay_capacity = 500
actor_hidden = [16, 16]
aux = {{ hidden = 16 }}
{burst}
{extra_sac}
"#
    )
}

/// A replay buffer (capacity 1000) holding `steps` uniformly random transitions of the
/// study's first variant in its `default` condition, the env reset with `seed`.
pub fn filled_buffer(agent_study: &Study, steps: usize, seed: u64) -> ReplayBuffer {
    let v = &agent_study.variants[0];
    let specs: Vec<_> = v.config.modality.iter().map(|m| m.spec()).collect();
    let mut env = v.config.env.build(&specs, "default").unwrap();
    let spec = env.spec().clone();
    let mut buffer = ReplayBuffer::new(&spec.modalities, spec.action.dim(), 1000);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let obs: Observation = env.reset(seed);
    buffer.start_episode(&obs);
    for _ in 0..steps {
        let a: Vec<f32> = (0..spec.action.dim()).map(|_| rng.gen_range(-1.0..1.0)).collect();
        let t = env.step(&a);
        buffer.push(&a, t.reward, &t.observation, t.terminated, t.truncated);
        if t.terminated || t.truncated {
            buffer.start_episode(&env.reset(rng.r#gen()));
        }
    }
    buffer
}

/// Every `.rs` file under `dir`, recursively, sorted (for the tests that read the sources).
pub fn sources(dir: &std::path::Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap_or_else(|e| panic!("{}: {e}", d.display())) {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else if path.extension().is_some_and(|e| e == "rs") {
                out.push(path);
            }
        }
    }
    out.sort();
    out
}
