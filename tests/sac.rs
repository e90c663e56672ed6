//! The shared SAC loop: every method trains end to end, updates reach every parameter, targets
//! follow their online twins, a fixed batch can be overfitted, and runs are deterministic.

use mmrl::config::{Study, parse_study};
use mmrl::engine::device::cpu;
use mmrl::experiment::{TrainOptions, train};
use mmrl::plugin::registry::{PluginKind, plugins_of};
use mmrl::sac::Agent;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::Path;

mod common;
use common::{filled_buffer, tiny_pixels};

fn study(text: &str) -> Study {
    parse_study(Path::new("test.toml"), text).unwrap_or_else(|e| panic!("{e}"))
}

fn small_value(example: &str) -> String {
    example.replace("[256, 256]", "[16, 16]")
}

#[test]
fn every_fusion_and_value_pair_trains_end_to_end() {
    let dir = tempfile::tempdir().unwrap();
    for f in plugins_of(PluginKind::Fusion) {
        for v in plugins_of(PluginKind::Value) {
            let s = study(&tiny_pixels(f.example, &small_value(v.example), ""));
            let opts = TrainOptions::quiet(dir.path());
            let summary = train(&s, &s.variants[0], "default", 0, &opts)
                .unwrap_or_else(|e| panic!("{} + {}: {e}", f.name, v.name));
            assert!(summary.final_eval.mean_return.is_finite(), "{} + {}", f.name, v.name);
            assert_eq!(summary.updates, 80, "one update per step after init_steps");
            for file in ["config.toml", "metrics.csv", "eval.csv", "summary.json", "checkpoint/params.safetensors"] {
                assert!(summary.dir.join(file).is_file(), "{} + {}: {file}", f.name, v.name);
            }
        }
    }
}

#[test]
fn one_update_changes_every_parameter_and_targets_follow_their_twins() {
    // transfuser, and the supplement's fc-concat f^g of the paper configs.
    let fusions = ["kind = \"transfuser\"\nheads = 2\ngrid = 2\nlatent = 8", "kind = \"fc-concat\""];
    for (f, v) in fusions.iter().flat_map(|f| plugins_of(PluginKind::Value).into_iter().map(move |v| (f, v))) {
        let tau = 0.25;
        let text = tiny_pixels(
            f,
            &small_value(v.example),
            &format!(
                // encoder_lr differs from critic_lr: under the paper schedule an encoder takes a
                // critic step and an encoder step, each of about +-lr on Adam's first step, which
                // would cancel exactly with equal rates where the two gradients have opposite signs.
                "actor_update_every = 1\ntarget_update_every = 1\ncritic_tau = {tau}\nencoder_tau = {tau}\nmixer_tau = {tau}\nencoder_lr = 0.0007"
            ),
        );
        let s = study(&text);
        // When neither the fusion nor the value estimator reads the per-modality latents (gve on
        // a map-only fusion), the critic's projection heads feed nothing and stay as built.
        let heads_unread = !s.variants[0].critic_reads_local_latents();
        let mut agent = Agent::new(&s.variants[0], 3, &cpu()).unwrap();
        let batch = filled_buffer(&s, 50, 1).sample(8, &mut ChaCha8Rng::seed_from_u64(2));
        let before = agent.named_params();
        agent.update(batch);
        let after = agent.named_params();
        let find =
            |set: &[mmrl::engine::NamedTensor], n: &str| set.iter().find(|p| p.name == n).unwrap().values.clone();
        for (b, a) in before.iter().zip(&after) {
            assert_eq!(b.name, a.name);
            let unread_head = b.name.contains(".encoder.") && b.name.contains(".head.");
            if heads_unread && unread_head {
                assert_eq!(b.values, a.values, "{}: unread `{}` changed", v.name, b.name);
                continue;
            }
            assert_ne!(b.values, a.values, "{} + {f}: `{}` did not change after one update", v.name, b.name);
            if let Some(online) = b.name.strip_prefix("target.") {
                // Target was a copy of the online net; now (1 - tau) old + tau new online.
                let (old, new) =
                    (find(&before, &format!("critic.{online}")), find(&after, &format!("critic.{online}")));
                assert_eq!(b.values, old, "{}: target starts as a copy", b.name);
                for ((t, o0), o1) in a.values.iter().zip(&old).zip(&new) {
                    let expect = (1.0 - tau as f32) * o0 + tau as f32 * o1;
                    assert!((t - expect).abs() <= 1e-5 * (1.0 + expect.abs()), "{}: {t} vs {expect}", b.name);
                }
            }
        }
    }
}

#[test]
fn the_critic_loss_falls_when_overfitting_one_batch() {
    let s = study(&tiny_pixels(
        "kind = \"concat\"",
        "kind = \"have\"\nhidden = [32, 32]",
        "critic_lr = 0.003\nencoder_lr = 0.003",
    ));
    let mut agent = Agent::new(&s.variants[0], 5, &cpu()).unwrap();
    let batch = filled_buffer(&s, 60, 4).sample(16, &mut ChaCha8Rng::seed_from_u64(5));
    let losses: Vec<f64> = (0..150).map(|_| agent.update(batch.clone())["losses/qf_loss"]).collect();
    let first: f64 = losses[..10].iter().sum::<f64>() / 10.0;
    let last: f64 = losses[140..].iter().sum::<f64>() / 10.0;
    assert!(last < 0.5 * first, "qf_loss {first:.4} -> {last:.4}");
}

#[test]
fn same_config_and_seed_give_identical_metrics() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/examples/pendulum-tiny.toml")).unwrap();
    let s = study(&text);
    let run = |root: &Path| {
        let opts = TrainOptions { steps: Some(500), ..TrainOptions::quiet(root) };
        let summary = train(&s, &s.variants[0], "default", 7, &opts).unwrap();
        let csv = std::fs::read_to_string(summary.dir.join("metrics.csv")).unwrap();
        let lines: Vec<String> = csv.lines().filter(|l| !l.contains(",perf/")).map(String::from).collect();
        (lines, summary.final_eval.returns)
    };
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let (ma, ra) = run(a.path());
    let (mb, rb) = run(b.path());
    assert!(ma.len() > 20, "metrics were recorded");
    assert_eq!(ma, mb);
    assert_eq!(ra, rb);
}

fn first_qf_loss(text: &str) -> f64 {
    let s = study(text);
    let mut agent = Agent::new(&s.variants[0], 9, &cpu()).unwrap();
    let batch = filled_buffer(&s, 50, 3).sample(8, &mut ChaCha8Rng::seed_from_u64(4));
    agent.update(batch)["losses/qf_loss"]
}

#[test]
fn mixed_targets_reduce_to_the_standard_target_for_gve_and_differ_for_have() {
    let mode = |value: &str, m: &str| tiny_pixels("kind = \"concat\"", value, &format!("critic_target = \"{m}\""));
    let gve = "kind = \"gve\"\nhidden = [16, 16]";
    assert_eq!(first_qf_loss(&mode(gve, "standard")), first_qf_loss(&mode(gve, "mixed-targets")));
    let have = "kind = \"have\"\nhidden = [16, 16]";
    assert_ne!(first_qf_loss(&mode(have, "standard")), first_qf_loss(&mode(have, "mixed-targets")));
}

#[test]
fn every_value_plugin_trains_with_mixed_targets() {
    let dir = tempfile::tempdir().unwrap();
    for v in plugins_of(PluginKind::Value) {
        let s = study(&tiny_pixels("kind = \"concat\"", &small_value(v.example), "critic_target = \"mixed-targets\""));
        let opts = TrainOptions { steps: Some(60), ..TrainOptions::quiet(dir.path()) };
        let summary = train(&s, &s.variants[0], "default", 0, &opts).unwrap_or_else(|e| panic!("{}: {e}", v.name));
        assert!(summary.final_eval.mean_return.is_finite());
    }
}

#[test]
fn a_random_policy_never_updates_and_evaluates_the_same_way_twice() {
    let text =
        tiny_pixels("kind = \"concat\"", &small_value("kind = \"gve\"\nhidden = [256, 256]"), "policy = \"random\"");
    let s = study(&text);
    let dir = tempfile::tempdir().unwrap();
    let a = train(&s, &s.variants[0], "default", 0, &TrainOptions::quiet(dir.path().join("a"))).unwrap();
    let b = train(&s, &s.variants[0], "default", 0, &TrainOptions::quiet(dir.path().join("b"))).unwrap();
    assert_eq!(a.updates, 0, "a random policy never updates");
    assert_eq!(a.final_eval, b.final_eval, "the same seed evaluates the same random actions");
    // Its evaluation is not the untrained actor's deterministic mean action.
    let learned = study(&text.replace("policy = \"random\"", "").replace("init_steps = 40", "init_steps = 110"));
    let c = train(&learned, &learned.variants[0], "default", 0, &TrainOptions::quiet(dir.path().join("c"))).unwrap();
    assert_eq!(c.updates, 10, "a learned policy updates after init_steps");
    assert_ne!(a.final_eval.returns, c.final_eval.returns);
}

#[test]
fn the_start_burst_runs_init_steps_updates_at_the_first_learning_step() {
    let dir = tempfile::tempdir().unwrap();
    let plain = study(&tiny_pixels("kind = \"concat\"", "kind = \"gve\"\nhidden = [16, 16]", ""));
    let burst = study(&tiny_pixels("kind = \"concat\"", "kind = \"gve\"\nhidden = [16, 16]", "start_burst = true"));
    let sac = &burst.variants[0].config.sac;
    let init = sac.init_steps;
    assert_eq!((sac.updates_at(init), sac.updates_at(init + 1), sac.updates_at(init + 2)), (0, init, 1));
    let a = train(&plain, &plain.variants[0], "default", 0, &TrainOptions::quiet(dir.path().join("a"))).unwrap();
    let b = train(&burst, &burst.variants[0], "default", 0, &TrainOptions::quiet(dir.path().join("b"))).unwrap();
    assert_eq!(a.updates, 80);
    assert_eq!(b.updates, init as u64 + 79, "init_steps at the first learning step, then one per step");
    assert_eq!(b.updates, sac.updates_by(120));
    // The switch is written into the run's config only when on, so default runs keep their
    // resolved config (and --reuse / resume identity) unchanged.
    let config = |dir: &Path| std::fs::read_to_string(dir.join("config.toml")).unwrap();
    assert!(config(&b.dir).contains("start_burst = true") && !config(&a.dir).contains("start_burst"));
    let err = parse_study(
        Path::new("t.toml"),
        &tiny_pixels("kind = \"concat\"", "kind = \"gve\"", "start_burst = true")
            .replace("init_steps = 40", "init_steps = 0"),
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("sac.start_burst") && err.contains("init_steps >= 1"), "{err}");
}

#[test]
fn aux_models_start_at_pytorch_s_default_init_or_orthogonal() {
    let text = |extra: &str| tiny_pixels("kind = \"concat\"", "kind = \"gve\"\nhidden = [16, 16]", extra);
    let orthogonal = text("").replace("aux = { hidden = 16 }", "aux = { hidden = 16, init = \"orthogonal\" }");
    let (orthogonal, pytorch) = (study(&orthogonal), study(&text("")));
    assert_eq!(pytorch.variants[0].config.sac.aux.init, mmrl::engine::LinearInit::Pytorch, "the default");
    assert_eq!(orthogonal.variants[0].config.sac.aux.init, mmrl::engine::LinearInit::Orthogonal);
    // The first update's aux losses differ (other initial aux models), the critic's does not.
    let batch = |s: &Study| filled_buffer(s, 50, 3).sample(8, &mut ChaCha8Rng::seed_from_u64(4));
    let first = |s: &Study| Agent::new(&s.variants[0], 9, &cpu()).unwrap().update(batch(s));
    let (o, p) = (first(&orthogonal), first(&pytorch));
    assert_eq!(o["losses/qf_loss"], p["losses/qf_loss"], "the critic step comes before the aux models act");
    let aux: Vec<&String> = o.keys().filter(|k| k.starts_with("losses/") && k.contains("aux")).collect();
    assert!(!aux.is_empty(), "{:?}", o.keys().collect::<Vec<_>>());
    assert!(
        aux.iter().any(|k| o[*k] != p[*k]),
        "aux losses: {:?}",
        aux.iter().map(|k| (o[*k], p[*k])).collect::<Vec<_>>()
    );
}
