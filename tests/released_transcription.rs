//! The `released` preset's update against a transcription of the released code's update
//! (Yara-HYR/HAVE at ca4fe73: `DeepMDPAgent.update_critic`, `update_transition_reward_model_pixelCat`
//! with its undefined global transition model supplied, `update_actor_and_alpha` and `update`'s soft
//! updates), written in PyTorch in scripts/released_update.py from reading that code.
//!
//! A small HAVE agent (two 3-value `state` modalities, `mlp` encoders, f^g by `concat`) starts
//! from the parameters in tests/data/released_update_inputs.json (written by this file's ignored
//! test `write_inputs` from mmrl's initialisation), runs six updates on the recorded batches at the
//! env steps of a start burst and the two steps after it (so the actor and target periods count
//! env steps), and must reproduce the losses of every update and every parameter after the first
//! and the last update that the script recorded in tests/data/released_update.json. The script
//! computes in float64 from the same float32 inputs and the same policy noise; mmrl computes in
//! float32, so each comparison has a stated tolerance. CI reads the JSON and never installs
//! PyTorch. To regenerate (after a change to the preset's arithmetic or to the inputs):
//!
//!     cargo test --release --test released_transcription -- --ignored write_inputs
//!     python3 scripts/released_update.py   # needs `pip install torch numpy`

use mmrl::config::{Study, parse_study};
use mmrl::engine::NamedTensor;
use mmrl::engine::device::cpu;
use mmrl::replay::Batch;
use mmrl::sac::Agent;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};
use sha2::Digest;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

const STUDY: &str = r#"
[study]
name = "released-transcription"
seeds = 1
steps = 100

[env]
kind = "synthetic"
action_dim = 2

[[modality]]
kind = "state"
name = "a"
dim = 3

[[modality]]
kind = "state"
name = "b"
dim = 3

[encoder]
kind = "mlp"
hidden = [6]
latent = 4

[fusion]
kind = "concat"

[value]
kind = "have"
hidden = [8, 8]
mixer = { embed = 4, hidden = 5 }
hyper = { embed = 4, hidden = 5 }

[sac]
preset = "released"
batch_size = 5
init_steps = 4
actor_hidden = [8, 8]
aux = { hidden = 8 }
"#;

/// The agent's seed.
const SEED: u64 = 0;
/// The env step (1-based) of each update: `init_steps` = 4, so the burst's 4 updates at step 5
/// (the released loop's step 4: actor and targets at each), then step 6 (neither) and 7 (both).
const STEPS: [usize; 6] = [5, 5, 5, 5, 6, 7];
/// A tensor the transcription moves by less than this is "still" (see the parameter check).
const STILL: f64 = 1e-5;
/// How far float32 rounding may move a frozen parameter (soft updates toward an unchanged one).
const FROZEN: f64 = 1e-6;
/// The critic's learning rate in the study.
const LR: f64 = 1e-3;
/// The updates after which every parameter is compared (0-based).
const CHECKED: [usize; 2] = [0, 5];

/// One recorded update batch (as [`Batch`] lays it out: per modality `[B * 3]`).
#[derive(Clone, Debug, Serialize, Deserialize)]
struct RecordedBatch {
    obs: Vec<Vec<f32>>,
    next_obs: Vec<Vec<f32>>,
    actions: Vec<f32>,
    rewards: Vec<f32>,
    not_terminated: Vec<f32>,
}

/// tests/data/released_update_inputs.json.
#[derive(Debug, Serialize, Deserialize)]
struct Inputs {
    study: String,
    seed: u64,
    steps: Vec<usize>,
    checked: Vec<usize>,
    modalities: Vec<String>,
    sac: serde_json::Value,
    /// Every parameter of every network at the start, by mmrl's name: `(shape, values)`.
    params: BTreeMap<String, (Vec<usize>, Vec<f32>)>,
    batches: Vec<RecordedBatch>,
    /// The agent's policy noise, in the order it draws it (per update: the next action's `[B, |A|]`,
    /// then, when the actor is due, the current action's).
    noise: Vec<f32>,
}

/// tests/data/released_update.json (the script's output).
#[derive(Debug, Deserialize)]
struct Reference {
    inputs_sha256: String,
    torch: String,
    /// Per update: metric name (mmrl's) -> value.
    losses: Vec<BTreeMap<String, f64>>,
    /// Update index (as a string) -> parameter name -> values after that update.
    params_after: BTreeMap<String, BTreeMap<String, Vec<f64>>>,
}

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data").join(name)
}

fn study() -> Study {
    parse_study(Path::new("released-transcription.toml"), STUDY).unwrap_or_else(|e| panic!("{e}"))
}

fn batch(b: &RecordedBatch) -> Batch {
    Batch {
        size: b.rewards.len(),
        obs: b.obs.clone(),
        next_obs: b.next_obs.clone(),
        actions: b.actions.clone(),
        rewards: b.rewards.clone(),
        not_terminated: b.not_terminated.clone(),
        truncated: vec![0.0; b.rewards.len()],
    }
}

#[test]
#[ignore = "writes tests/data/released_update_inputs.json; run by hand before scripts/released_update.py"]
fn write_inputs() {
    let s = study();
    let v = &s.variants[0];
    let agent = Agent::new(v, SEED, &cpu()).unwrap();
    let b = v.config.sac.batch_size;
    let a = v.env.action.dim();
    let dims: Vec<usize> = v.env.modalities.iter().map(|m| m.observation_shape().iter().product()).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut uniform = |n: usize, lo: f32, hi: f32| -> Vec<f32> { (0..n).map(|_| rng.gen_range(lo..hi)).collect() };
    let batches: Vec<RecordedBatch> = STEPS
        .iter()
        .map(|_| RecordedBatch {
            obs: dims.iter().map(|d| uniform(b * d, -1.0, 1.0)).collect(),
            next_obs: dims.iter().map(|d| uniform(b * d, -1.0, 1.0)).collect(),
            actions: uniform(b * a, -1.0, 1.0),
            rewards: uniform(b, -1.0, 1.0),
            // One terminal transition per batch: the bootstrap mask matters.
            not_terminated: (0..b).map(|i| if i == 1 { 0.0 } else { 1.0 }).collect(),
        })
        .collect();
    let mut noise_rng = agent.state().noise.restore();
    let noise: Vec<f32> = (0..STEPS.len() * 2 * b * a).map(|_| StandardNormal.sample(&mut noise_rng)).collect();
    let inputs = Inputs {
        study: STUDY.to_string(),
        seed: SEED,
        steps: STEPS.to_vec(),
        checked: CHECKED.to_vec(),
        modalities: v.env.modalities.iter().map(|m| m.name.clone()).collect(),
        sac: serde_json::to_value(&v.config.sac).unwrap(),
        params: agent.named_params().into_iter().map(|p| (p.name, (p.shape, p.values))).collect(),
        batches,
        noise,
    };
    std::fs::write(data("released_update_inputs.json"), serde_json::to_string_pretty(&inputs).unwrap() + "\n").unwrap();
}

/// `|a - b| <= abs + rel * |b|`.
fn close(a: f64, b: f64, abs: f64, rel: f64) -> bool {
    (a - b).abs() <= abs + rel * b.abs()
}

#[test]
fn the_released_preset_reproduces_the_transcribed_update() {
    let text = std::fs::read_to_string(data("released_update_inputs.json")).unwrap();
    let inputs: Inputs = serde_json::from_str(&text).unwrap();
    let reference: Reference =
        serde_json::from_str(&std::fs::read_to_string(data("released_update.json")).unwrap()).unwrap();
    let digest: String = sha2::Sha256::digest(text.as_bytes()).iter().map(|b| format!("{b:02x}")).collect();
    assert_eq!(
        digest, reference.inputs_sha256,
        "tests/data/released_update.json was computed from other inputs: rerun scripts/released_update.py"
    );
    assert_eq!((inputs.study.as_str(), inputs.seed, inputs.steps.as_slice()), (STUDY, SEED, STEPS.as_slice()));

    let s = study();
    let mut agent = Agent::new(&s.variants[0], SEED, &cpu()).unwrap();
    // Start from the recorded parameters (the comparison does not depend on the initialisation).
    let start: Vec<NamedTensor> = inputs
        .params
        .iter()
        .map(|(name, (shape, values))| NamedTensor { name: name.clone(), shape: shape.clone(), values: values.clone() })
        .collect();
    agent.load_params(start.clone()).unwrap();
    // The agent draws the recorded noise.
    let mut noise_rng = agent.state().noise.restore();
    let drawn: Vec<f32> = (0..inputs.noise.len()).map(|_| StandardNormal.sample(&mut noise_rng)).collect();
    assert_eq!(drawn, inputs.noise, "the policy noise stream changed: rerun write_inputs and the script");

    let initial: BTreeMap<String, Vec<f32>> = start.into_iter().map(|p| (p.name, p.values)).collect();
    let mut compared = 0;
    let mut failures = Vec::new();
    for (i, (&step, b)) in STEPS.iter().zip(&inputs.batches).enumerate() {
        let metrics = agent.update_at_step(batch(b), step);
        for (name, &want) in &reference.losses[i] {
            let got = *metrics.get(name).unwrap_or_else(|| panic!("update {i}: mmrl logged no `{name}`"));
            // float32 against float64: losses agree to 1e-4 of their size.
            assert!(
                close(got, want, 1e-6, 1e-4),
                "update {i} (env step {step}): {name} {got} vs the transcription's {want}"
            );
            compared += 1;
        }
        if let Some(after) = reference.params_after.get(&i.to_string()) {
            let ours: BTreeMap<String, Vec<f32>> =
                agent.named_params().into_iter().map(|p| (p.name, p.values)).collect();
            assert_eq!(ours.keys().collect::<Vec<_>>(), after.keys().collect::<Vec<_>>(), "the same parameters");
            for (name, want) in after {
                let got = &ours[name];
                let start = &initial[name];
                // Each parameter's change since the start agrees to 1e-3 of the largest change in its
                // tensor (Adam moves a parameter ~lr = 1e-3 per step, so float32 rounding shows well
                // below that), except in two kinds of tensor the transcription leaves still:
                // - frozen ones (H, and H' and the per-modality target heads, which move by rounding
                //   only): mmrl's may move by float32 rounding, FROZEN at most;
                // - the LVE key's bias, whose gradient is zero (a shift of every key moves no
                //   softmax weight): there Adam turns rounding into steps of up to lr each, so mmrl's
                //   may move by lr per critic step (its float32 rounding is larger than float64's).
                let scale = want.iter().zip(start).map(|(w, s)| (w - f64::from(*s)).abs()).fold(0.0, f64::max);
                let tolerance = if scale < 1e-12 {
                    FROZEN
                } else if scale < STILL {
                    LR * (i + 1) as f64
                } else {
                    1e-7 + 1e-3 * scale
                };
                for (k, ((g, w), s)) in got.iter().zip(want).zip(start).enumerate() {
                    let (dg, dw) = (f64::from(*g) - f64::from(*s), w - f64::from(*s));
                    if (dg - dw).abs() > tolerance {
                        failures.push(format!(
                            "after update {i}: {name}[{k}] moved {dg:e}, the transcription {dw:e} (largest change in the tensor {scale:e})"
                        ));
                    }
                }
                compared += 1;
            }
        }
    }
    assert!(failures.is_empty(), "{} parameter values differ:\n{}", failures.len(), failures.join("\n"));
    assert!(compared > 100, "losses and parameters were compared ({compared}; torch {})", reference.torch);
}
