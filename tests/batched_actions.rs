//! `Agent::act_batch`: one batched forward over several envs' stacks gives each env the action
//! that `Agent::act` gives it alone up to float rounding, and leaves the agent's noise generator
//! where the one-at-a-time calls leave it. Not bit for bit: the matmuls' blocking depends on the
//! batch's rows (measured: some rows identical, others a few 1e-4 apart after the encoder,
//! fusion and policy), so a batched evaluation would not reproduce a one-at-a-time evaluation's
//! episodes exactly; this test records how far apart they are.

use mmrl::config::parse_study;
use mmrl::engine::device::cpu;
use mmrl::replay::FrameStacker;
use mmrl::sac::Agent;
use std::path::Path;

mod common;
use common::tiny_pixels;

#[test]
fn batched_actions_equal_one_at_a_time_actions() {
    for value in ["kind = \"gve\"", "kind = \"have\"\nhidden = [16, 16]"] {
        let text = tiny_pixels("kind = \"concat\"", value, "");
        let study = parse_study(Path::new("t.toml"), &text).unwrap();
        let v = &study.variants[0];
        let specs: Vec<_> = v.config.modality.iter().map(|m| m.spec()).collect();
        let (mut one, mut batched) = (Agent::new(v, 3, &cpu()).unwrap(), Agent::new(v, 3, &cpu()).unwrap());
        // Eight envs in different states: each reset with its own seed and stepped a while.
        let mut stackers = Vec::new();
        for k in 0..8u64 {
            let mut env = v.config.env.build(&specs, "default").unwrap();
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
                let worst = alone
                    .iter()
                    .flatten()
                    .zip(together.iter().flatten())
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0f32, f32::max);
                eprintln!("{value}: largest difference of a batched mean action: {worst:e}");
                assert!(worst < 1e-3, "{value}: batched mean actions differ by {worst}");
            } else {
                // Sampled actions use the noise in another order; only their count must agree.
                assert_eq!(alone.len(), together.len());
            }
        }
        // The generators drew the same number of values: the next draws agree.
        assert_eq!(one.act(&stackers[0], false), batched.act(&stackers[0], false), "{value}");
    }
}

/// `evaluate_batched`: one env is `evaluate` exactly; with several, a random policy (whose
/// actions need no forward) gives `evaluate`'s episodes exactly, so the envs run the same
/// episodes side by side; a learned policy gives the same episode count with finite values, and
/// the agent's generator ends where `evaluate` leaves it (training after it goes on the same).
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
    // A learned policy: seven episodes in two waves, and the generators agree afterwards.
    let (mut a, mut b, mut envs) = build("");
    let one = evaluate(&mut a, envs[0].as_mut(), 7, 7, 0);
    let batched = evaluate_batched(&mut b, &mut envs, 7, 7, 0);
    assert_eq!(batched.returns.len(), 7);
    assert!(batched.returns.iter().all(|r| r.is_finite()));
    eprintln!("one at a time {:?}\nbatched       {:?}", one.returns, batched.returns);
    let mut stacker = FrameStacker::new(&envs[0].spec().modalities);
    stacker.reset(&envs[0].reset(1));
    assert_eq!(a.act(&stacker, false), b.act(&stacker, false), "the noise generators went apart");
}
