//! One SAC update pinned down: the TD target against a hand computation (termination masks,
//! truncation bootstraps), the temperature's direction, an actor step that touches only the actor,
//! the `paper` and `fused` schedules' optimiser steps and what the actor reads, each `[sac.aux]`
//! switch removing exactly its term, both schedules restoring exactly from saved optimiser states,
//! the value options no other test trains, and the weights' batch spread.

use mmrl::config::{Study, parse_study};
use mmrl::engine::device::cpu;
use mmrl::engine::{NamedTensor, OptimizerSlot};
use mmrl::experiment::{TrainOptions, train};
use mmrl::replay::Batch;
use mmrl::sac::{Agent, ENCODER_OPTIMIZER_SUFFIX, UpdateMetrics};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::Path;

mod common;
use common::{filled_buffer, tiny_pixels};

const HAVE: &str = "kind = \"have\"\nhidden = [16, 16]";

fn study(text: &str) -> Study {
    parse_study(Path::new("test.toml"), text).unwrap_or_else(|e| panic!("{e}"))
}

/// An agent of `text` (seed 3) and a batch of 8 from a random-policy buffer.
fn agent_and_batch(text: &str) -> (Agent, Batch) {
    let s = study(text);
    let agent = Agent::new(&s.variants[0], 3, &cpu()).unwrap();
    let batch = filled_buffer(&s, 50, 1).sample(8, &mut ChaCha8Rng::seed_from_u64(2));
    (agent, batch)
}

fn params(agent: &Agent) -> Vec<NamedTensor> {
    agent.named_params()
}

#[test]
fn the_td_target_equals_a_hand_computation_and_only_termination_stops_bootstrapping() {
    let (mut agent, mut batch) = agent_and_batch(&tiny_pixels("kind = \"concat\"", HAVE, "discount = 0.9"));
    // Hand-built rewards and ends: row 0 terminated, row 1 truncated by the time limit, others go on.
    batch.rewards = (0..8).map(|i| 0.25 * i as f32 - 1.0).collect();
    batch.not_terminated = vec![1.0; 8];
    batch.truncated = vec![0.0; 8];
    batch.not_terminated[0] = 0.0;
    batch.truncated[1] = 1.0;
    let t = agent.td_terms(batch.clone());
    let min_q = t.next_min_q.as_ref().expect("the standard target has a min over twins");
    for (i, ((&y, &q), &log_prob)) in t.target.iter().zip(min_q).zip(&t.next_log_prob).enumerate() {
        let by_hand =
            batch.rewards[i] as f64 + 0.9 * batch.not_terminated[i] as f64 * (q as f64 - t.alpha * log_prob as f64);
        assert!((y as f64 - by_hand).abs() < 1e-5, "row {i}: {y} vs {by_hand}");
    }
    assert_eq!(t.target.len(), 8);
    assert_eq!(t.target[0], batch.rewards[0], "a terminated transition does not bootstrap");
    assert_ne!(t.target[1], batch.rewards[1], "a truncated one does");
    assert!((t.alpha - 0.01).abs() < 1e-7, "the initial temperature is used: {}", t.alpha);
}

fn alpha_after_actor_steps(log_std: (f64, f64)) -> f64 {
    let extra = format!("log_std_min = {}\nlog_std_max = {}", log_std.0, log_std.1);
    let (mut agent, batch) = agent_and_batch(&tiny_pixels("kind = \"concat\"", HAVE, &extra));
    let mut alpha = f64::NAN;
    for _ in 0..3 {
        let m = agent.actor_step(batch.clone());
        alpha = m["losses/alpha"];
    }
    alpha
}

#[test]
fn the_temperature_rises_below_the_target_entropy_and_falls_above_it() {
    // |A| = 2 in the synthetic env, so the target entropy is -2. A policy with std about e^-9 has
    // an entropy far below it (about -7.6 per dimension); one with std about 1 before the tanh
    // far above it (a squashed unit Gaussian has about +0.3 per dimension; much wider ones pile
    // up at +-1 and lose entropy again).
    let narrow = alpha_after_actor_steps((-9.1, -9.0));
    let wide = alpha_after_actor_steps((-0.1, 0.0));
    assert!(narrow > 0.01, "entropy below target: alpha must rise from 0.01, got {narrow}");
    assert!(wide < 0.01, "entropy above target: alpha must fall from 0.01, got {wide}");
}

#[test]
fn an_actor_step_changes_the_actor_and_temperature_only() {
    for fusion in ["kind = \"concat\"", "kind = \"fc-concat\""] {
        let (mut agent, batch) = agent_and_batch(&tiny_pixels(fusion, HAVE, ""));
        let before = params(&agent);
        agent.actor_step(batch);
        let after = params(&agent);
        for (b, a) in before.iter().zip(&after) {
            let actor = b.name.starts_with("actor.") || b.name.starts_with("alpha.");
            if actor {
                if b.name.starts_with("actor.policy") || b.name.starts_with("alpha.") {
                    assert_ne!(b.values, a.values, "{fusion}: `{}` should change", b.name);
                }
            } else {
                assert_eq!(b.values, a.values, "{fusion}: an actor step changed `{}`", b.name);
            }
        }
    }
}

fn one_update(schedule: &str) -> (Agent, Batch, UpdateMetrics) {
    let text = tiny_pixels("kind = \"concat\"", HAVE, &format!("schedule = \"{schedule}\""));
    let (mut agent, batch) = agent_and_batch(&text);
    agent.trace_actor_inputs(true);
    let metrics = agent.update(batch.clone());
    (agent, batch, metrics)
}

#[test]
fn the_paper_schedule_steps_encoders_twice_and_the_actor_reads_the_updated_encoders() {
    for (schedule, encoder_steps) in [("paper", 1), ("fused", 0)] {
        let (agent, batch, _) = one_update(schedule);
        for (prefix, net) in agent.networks() {
            if prefix.starts_with("critic.encoder.") || prefix == "critic.fusion" {
                assert_eq!(net.optimizer_steps(OptimizerSlot::Main), 1, "{schedule}: {prefix} main steps");
                assert_eq!(
                    net.optimizer_steps(OptimizerSlot::Encoder),
                    encoder_steps,
                    "{schedule}: {prefix} encoder-optimiser steps"
                );
            } else if !prefix.starts_with("target.") {
                assert_eq!(net.optimizer_steps(OptimizerSlot::Main), 1, "{schedule}: {prefix}");
                assert_eq!(net.optimizer_steps(OptimizerSlot::Encoder), 0, "{schedule}: {prefix}");
            }
        }
        let read = agent.last_actor_inputs().expect("the actor stepped").to_vec();
        let now = agent.feature_maps(&batch);
        if schedule == "paper" {
            assert_eq!(read, now, "paper: the actor reads the encoders after both steps");
        } else {
            assert_ne!(read, now, "fused: the actor reads the maps from before the encoder step");
        }
    }
}

#[test]
fn the_schedules_differ_and_each_is_deterministic() {
    let qf = |schedule: &str| {
        let (mut agent, batch, first) = one_update(schedule);
        let second = agent.update(batch);
        (first["losses/qf_loss"], second["losses/qf_loss"], agent.named_params())
    };
    let (p1, p2, pp) = qf("paper");
    let (f1, f2, fp) = qf("fused");
    assert_eq!(p1, f1, "the first critic loss is computed before any step under both");
    assert_ne!(p2, f2, "after one update the schedules have moved the networks differently");
    assert_ne!(pp.iter().map(|p| &p.values).collect::<Vec<_>>(), fp.iter().map(|p| &p.values).collect::<Vec<_>>());
    let (p1b, p2b, ppb) = qf("paper");
    assert_eq!((p1, p2), (p1b, p2b));
    assert_eq!(pp.iter().map(|p| &p.values).collect::<Vec<_>>(), ppb.iter().map(|p| &p.values).collect::<Vec<_>>());
}

#[test]
fn restored_optimiser_states_continue_exactly_under_both_schedules() {
    for schedule in ["paper", "fused"] {
        let text = tiny_pixels("kind = \"fc-concat\"", HAVE, &format!("schedule = \"{schedule}\""));
        let s = study(&text);
        let batch = filled_buffer(&s, 50, 1).sample(8, &mut ChaCha8Rng::seed_from_u64(2));
        let mut a = Agent::new(&s.variants[0], 3, &cpu()).unwrap();
        a.update(batch.clone());
        let states = a.optimizer_states();
        let has_encoder_states = states.iter().any(|(n, _)| n.ends_with(ENCODER_OPTIMIZER_SUFFIX));
        assert_eq!(has_encoder_states, schedule == "paper", "{schedule}: encoder-optimiser states saved");
        let mut b = Agent::new(&s.variants[0], 99, &cpu()).unwrap();
        b.load_params(a.named_params()).unwrap();
        b.load_optimizer_states(&states).unwrap();
        b.set_state(&a.state());
        a.update(batch.clone());
        b.update(batch.clone());
        let values = |x: &Agent| x.named_params().into_iter().map(|p| p.values).collect::<Vec<_>>();
        assert!(values(&a) == values(&b), "{schedule}: the restored agent diverged");
        if schedule == "paper" {
            let without: Vec<_> = states.into_iter().filter(|(n, _)| !n.ends_with(ENCODER_OPTIMIZER_SUFFIX)).collect();
            let err = b.load_optimizer_states(&without).unwrap_err().to_string();
            assert!(err.contains(ENCODER_OPTIMIZER_SUFFIX), "{err}");
        }
    }
}

fn aux_terms(aux: &str) -> UpdateMetrics {
    let text = tiny_pixels("kind = \"concat\"", HAVE, "")
        .replace("aux = { hidden = 16 }", &format!("aux = {{ hidden = 16{aux} }}"));
    let (mut agent, batch) = agent_and_batch(&text);
    agent.update(batch).into_iter().filter(|(k, _)| k.starts_with("losses/aux_") || k == "losses/qf_loss").collect()
}

#[test]
fn each_aux_switch_removes_exactly_its_own_term() {
    let all = aux_terms("");
    let keys: Vec<&str> = all.keys().map(String::as_str).collect();
    assert_eq!(
        keys,
        [
            "losses/aux_reward",
            "losses/aux_transition_events",
            "losses/aux_transition_global",
            "losses/aux_transition_rgb",
            "losses/qf_loss"
        ]
    );
    for (switch, removed) in [
        ("transition_global", vec!["losses/aux_transition_global"]),
        ("transition_local", vec!["losses/aux_transition_events", "losses/aux_transition_rgb"]),
        ("reward", vec!["losses/aux_reward"]),
    ] {
        let without = aux_terms(&format!(", {switch} = false"));
        let mut expected = all.clone();
        for r in &removed {
            expected.remove(*r);
        }
        // The remaining terms are the same numbers: nothing else moved.
        assert_eq!(without, expected, "{switch} = false");
    }
    let none = aux_terms(", transition_global = false, transition_local = false, reward = false");
    assert_eq!(none.keys().collect::<Vec<_>>(), ["losses/qf_loss"]);
}

#[test]
fn per_modality_transitions_run_only_on_latents_the_critic_reads() {
    let keys = |fusion: &str, value: &str| -> Vec<String> {
        let (mut agent, batch) = agent_and_batch(&tiny_pixels(fusion, value, ""));
        agent.update(batch).into_keys().filter(|k| k.starts_with("losses/aux_transition_")).collect()
    };
    let gve = "kind = \"gve\"\nhidden = [16, 16]";
    assert_eq!(keys("kind = \"fc-concat\"", gve), ["losses/aux_transition_global"], "nothing reads the latents");
    assert_eq!(keys("kind = \"concat\"", gve).len(), 3, "concat reads the latents");
    assert_eq!(keys("kind = \"fc-concat\"", HAVE).len(), 3, "have's local critics read them");
}

#[test]
fn direct_mean_with_a_learned_weight_and_monotonic_have_train_end_to_end() {
    let dir = tempfile::tempdir().unwrap();
    for value in [
        "kind = \"direct-mean\"\nhidden = [16, 16]\nlearned_weight = true",
        "kind = \"have\"\nhidden = [16, 16]\nmonotonic = true",
    ] {
        let s = study(&tiny_pixels("kind = \"fc-concat\"", value, ""));
        let summary = train(&s, &s.variants[0], "default", 0, &TrainOptions::quiet(dir.path().join(&value[8..12])))
            .unwrap_or_else(|e| panic!("{value}: {e}"));
        assert_eq!(summary.updates, 80, "{value}");
        assert!(summary.final_eval.mean_return.is_finite(), "{value}");
        let mut agent = Agent::new(&s.variants[0], 1, &cpu()).unwrap();
        let batch = filled_buffer(&s, 50, 1).sample(8, &mut ChaCha8Rng::seed_from_u64(2));
        let before = agent.named_params();
        let m = agent.update(batch);
        assert!(m.values().all(|v| v.is_finite()), "{value}: {m:?}");
        let after = agent.named_params();
        for (b, a) in before.iter().zip(&after) {
            if b.name.starts_with("critic.value.") {
                assert_ne!(b.values, a.values, "{value}: `{}` did not train", b.name);
            }
        }
    }
}

#[test]
fn the_weights_are_logged_with_their_batch_spread() {
    let (_, _, m) = one_update("paper");
    let (rgb, events) = (m["fusion/weight_rgb"], m["fusion/weight_events"]);
    assert!((rgb + events - 1.0).abs() < 1e-5, "the two weights are a simplex: {rgb} + {events}");
    let (s_rgb, s_events) = (m["fusion_spread/weight_rgb"], m["fusion_spread/weight_events"]);
    // w_events = 1 - w_rgb per sample, so both spread alike; a std of values in [0, 1] is <= 0.5.
    assert!((s_rgb - s_events).abs() < 1e-5, "{s_rgb} vs {s_events}");
    assert!(s_rgb > 0.0 && s_rgb <= 0.5, "state-dependent weights differ across a batch: {s_rgb}");
}
