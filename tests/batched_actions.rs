//! `Agent::act_batch`: one batched forward over several envs' stacks gives each env exactly the
//! action that `Agent::act` gives it alone, bit for bit, and leaves the agent's noise generator
//! where the one-at-a-time calls leave it; so a batched evaluation runs the one-at-a-time
//! evaluation's episodes. Checked on the conv layer's two routes: the tiny agents' 1 x 1 maps
//! take im2col + gemm (whose rounding depends on its column count: the batch runs item by item
//! there), the 32 px SAC-AE agent's maps the direct kernels; and with an MLP-encoded state beside
//! the cameras (its trunk runs one row at a time).

use mmrl::config::parse_study;
use mmrl::engine::device::cpu;
use mmrl::replay::FrameStacker;
use mmrl::sac::Agent;
use std::path::Path;

mod common;
use common::tiny_pixels;

#[test]
fn batched_actions_equal_one_at_a_time_actions() {
    let studies = [
        ("tiny gve", tiny_pixels("kind = \"concat\"", "kind = \"gve\"", "")),
        ("tiny have", tiny_pixels("kind = \"concat\"", "kind = \"have\"\nhidden = [16, 16]", "")),
        ("32 px rgb + events + state", dashboard_study()),
    ];
    for (value, text) in &studies {
        let study = parse_study(Path::new("t.toml"), text).unwrap();
        let v = &study.variants[0];
        let specs: Vec<_> = v.config.modality.iter().map(|m| m.spec()).collect();
        let (mut one, mut batched) = (Agent::new(v, 3, &cpu()).unwrap(), Agent::new(v, 3, &cpu()).unwrap());
        // Eight envs in different states: each reset with its own seed and stepped a while.
        let mut stackers = Vec::new();
        for k in 0..8u64 {
            let mut env = v
                .config
                .env
                .build(&specs, study.settings.conditions.first().map_or("default", String::as_str))
                .unwrap();
            let obs = env.reset(100 + k);
            let mut stacker = FrameStacker::new(&specs);
            stacker.reset(&obs);
            for _ in 0..k {
                let t = env.step(&env.spec().action.scale(&vec![0.3; env.spec().action.dim()]));
                stacker.push(&t.observation);
            }
            stackers.push(stacker);
        }
        let refs: Vec<&FrameStacker> = stackers.iter().collect();
        for deterministic in [true, false] {
            let alone: Vec<Vec<f32>> = stackers.iter().map(|s| one.act(s, deterministic)).collect();
            let together = batched.act_batch(&refs, deterministic);
            if deterministic {
                assert_eq!(alone, together, "{value}: batched mean actions differ");
            } else {
                // Sampled actions use the noise in another order; only their count must agree.
                assert_eq!(alone.len(), together.len());
            }
        }
        // The generators drew the same number of values: the next draws agree.
        assert_eq!(one.act(&stackers[0], false), batched.act(&stackers[0], false), "{value}");
    }
}

/// `evaluate_batched`: one env is `evaluate` exactly; with several, a random policy and a learned
/// one give `evaluate`'s episodes exactly, and the agent's generator ends where `evaluate` leaves
/// it (training after it goes on the same).
#[test]
fn a_batched_evaluation_runs_the_same_episodes() {
    use mmrl::experiment::evaluate::{evaluate, evaluate_batched};
    let build = |policy: &str| {
        let text = tiny_pixels("kind = \"concat\"", "kind = \"gve\"", policy);
        let study = parse_study(Path::new("t.toml"), &text).unwrap();
        let v = &study.variants[0];
        let specs: Vec<_> = v.config.modality.iter().map(|m| m.spec()).collect();
        let envs = (0..4).map(|_| v.config.env.build(&specs, "default").unwrap()).collect::<Vec<_>>();
        (Agent::new(v, 3, &cpu()).unwrap(), Agent::new(v, 3, &cpu()).unwrap(), envs)
    };
    // One env: the one-at-a-time evaluation itself.
    let (mut a, mut b, mut envs) = build("");
    let alone = evaluate(&mut a, envs[0].as_mut(), 3, 7, 0);
    assert_eq!(evaluate_batched(&mut b, &mut envs[..1], 3, 7, 0), alone);
    // A random policy: four envs side by side run exactly evaluate's seven episodes.
    let (mut a, mut b, mut envs) = build("policy = \"random\"");
    let one = evaluate(&mut a, envs[0].as_mut(), 7, 7, 0);
    assert_eq!(evaluate_batched(&mut b, &mut envs, 7, 7, 0), one);
    // A learned policy: seven episodes in two waves are evaluate's seven episodes, and the
    // generators agree afterwards.
    let (mut a, mut b, mut envs) = build("");
    let one = evaluate(&mut a, envs[0].as_mut(), 7, 7, 0);
    let batched = evaluate_batched(&mut b, &mut envs, 7, 7, 0);
    assert_eq!(batched, one);
    let mut stacker = FrameStacker::new(&envs[0].spec().modalities);
    stacker.reset(&envs[0].reset(1));
    assert_eq!(a.act(&stacker, false), b.act(&stacker, false), "the noise generators went apart");
}

/// The perception task's dashboard agent at 32 px: RGB + events through SAC-AE's 32 filters (the
/// direct conv kernels) and the blind state through an MLP, f^g by `concat`.
fn dashboard_study() -> String {
    r#"
modality = [
    { kind = "rgb", height = 32, width = 32 },
    { kind = "events", height = 32, width = 32 },
    { kind = "state" },
]

[study]
name = "dashboard"
seeds = 1
steps = 100
conditions = ["ClearNoon"]

[env]
kind = "highway"
preset = "perception"

[encoder]
kind = "sac-ae"

[encoders]
state = { kind = "mlp", hidden = [64], latent = 16 }

[fusion]
kind = "concat"

[value]
kind = "gve"

[sac]
start_burst = false
batch_size = 8
init_steps = 40
replay_capacity = 500
"#
    .to_string()
}
