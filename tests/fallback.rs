//! The path every non-CPU backend takes (burn's conv2d and gelu instead of mmrl's flex
//! kernels) trains the same networks to the same values, within float tolerance: forced on the
//! CPU with `with_burn_ops`, an agent with conv encoders and a Transfuser-like fusion (GELU)
//! takes the same updates from the same seed as one on mmrl's kernels.

use mmrl::config::parse_study;
use mmrl::engine::device::cpu;
use mmrl::engine::kernel_choice::with_burn_ops;
use mmrl::sac::Agent;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::Path;

mod common;
use common::filled_buffer;

/// The aux models keep the orthogonal init the tolerances below were set with: at PyTorch's init
/// (the default since) the two paths' losses drift further apart through the same rounding (7e-4
/// of their size at the fourth update, measured once), which says nothing about the kernels.
const STUDY: &str = r#"
[study]
name = "fallback"
seeds = 1
steps = 200
[env]
kind = "synthetic"
episode_length = 30
[[modality]]
kind = "rgb"
height = 24
width = 24
stack = 2
[[modality]]
kind = "events"
height = 24
width = 24
stack = 2
bins = 2
[encoder]
kind = "sac-ae"
filters = 8
latent = 8
[fusion]
kind = "transfuser"
heads = 2
grid = 2
latent = 8
[value]
kind = "have"
hidden = [32]
[sac]
batch_size = 8
init_steps = 40
replay_capacity = 500
actor_hidden = [16, 16]
actor_update_every = 1
aux = { hidden = 16, init = "orthogonal" }
"#;

/// Train `updates` updates from seed 5 on a fixed replay buffer; returns the losses of every
/// update and the final parameters.
fn train(updates: usize) -> (Vec<f64>, Vec<mmrl::engine::NamedTensor>) {
    let study = parse_study(Path::new("fallback.toml"), STUDY).unwrap();
    let v = &study.variants[0];
    let buffer = filled_buffer(&study, 60, 1);
    let mut agent = Agent::new(v, 5, &cpu()).unwrap();
    let mut sample_rng = ChaCha8Rng::seed_from_u64(2);
    let losses = (0..updates)
        .map(|_| {
            let m = agent.update(buffer.sample(8, &mut sample_rng));
            m["losses/qf_loss"] + m["losses/actor_loss"]
        })
        .collect();
    (losses, agent.named_params())
}

#[test]
fn burns_ops_train_the_same_networks_as_mmrls_kernels() {
    let (ours, ours_params) = train(4);
    let (theirs, theirs_params) = with_burn_ops(|| train(4));
    for (k, (a, b)) in ours.iter().zip(&theirs).enumerate() {
        assert!((a - b).abs() <= 1e-4 * (1.0 + a.abs()), "update {k}: losses {a} vs {b}");
    }
    assert_eq!(ours_params.len(), theirs_params.len());
    let mut worst = (0.0f32, String::new());
    let (mut total, mut loose) = (0usize, 0usize);
    for (a, b) in ours_params.iter().zip(&theirs_params) {
        assert_eq!(a.name, b.name);
        // A key's bias (the attention's and the LVE mixer's) adds the same q . b to every logit
        // a query's softmax sees, which softmax ignores: its gradient is zero up to rounding,
        // and Adam scales that rounding noise to whole steps (about lr each) whichever path
        // computed it (up to 2e-3 here after 4 updates). Nothing downstream depends on it.
        if a.name.ends_with("attention.k.bias") || a.name.ends_with("mixer.key.bias") {
            continue;
        }
        for (x, y) in a.values.iter().zip(&b.values) {
            let d = (x - y).abs();
            total += 1;
            loose += usize::from(d > 1e-5);
            if d > worst.0 {
                worst = (d, a.name.clone());
            }
        }
    }
    println!(
        "largest parameter difference after 4 updates: {} in `{}`; {loose} of {total} weights differ by more than 1e-5",
        worst.0, worst.1
    );
    // Adam moves each weight by about lr (1e-3) per step, whatever the gradient's size, so a
    // weight whose gradient is near zero can be moved by float differences by a fraction of a
    // step; no weight may move by a quarter step, and nearly all must agree to 1e-5.
    assert!(worst.0 < 2.5e-4, "largest difference {} in `{}`", worst.0, worst.1);
    assert!(loose * 100 <= total, "{loose} of {total} weights differ by more than 1e-5");
    // The two paths really differ in code: the flex kernels and burn's ops do not give
    // bit-identical parameters (otherwise this test would not exercise the fallback).
    assert!(worst.0 > 0.0, "identical to the bit: the fallback path was not taken");
}
