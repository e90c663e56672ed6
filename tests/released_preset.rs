//! `[sac] preset = "released"`: each behaviour of the authors' released update that the preset
//! selects, checked on the agent (docs/guides/fidelity.md, "The released algorithm"). The
//! update's arithmetic itself is checked against a PyTorch transcription in
//! tests/released_transcription.rs.

use mmrl::config::{CriticTarget, PeriodsIn, Study, ValueMixerTau, parse_study};
use mmrl::engine::LinearInit;
use mmrl::engine::NamedTensor;
use mmrl::engine::device::cpu;
use mmrl::sac::Agent;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;
use std::path::Path;

mod common;
use common::{filled_buffer, tiny_pixels};

const HAVE: &str =
    "kind = \"have\"\nhidden = [16, 16]\nmixer = { embed = 8, hidden = 8 }\nhyper = { embed = 8, hidden = 8 }";

fn study(extra_sac: &str) -> Study {
    let text = tiny_pixels("kind = \"concat\"", HAVE, extra_sac);
    parse_study(Path::new("released.toml"), &text).unwrap_or_else(|e| panic!("{e}"))
}

fn released(extra: &str) -> Study {
    study(&format!("preset = \"released\"\n{extra}"))
}

fn params(agent: &Agent) -> HashMap<String, NamedTensor> {
    agent.named_params().into_iter().map(|p| (p.name.clone(), p)).collect()
}

/// The agent of `s` after `updates` updates at the first learning step (the burst's step).
fn trained(s: &Study, updates: usize) -> (HashMap<String, NamedTensor>, Agent) {
    let mut agent = Agent::new(&s.variants[0], 3, &cpu()).unwrap();
    let before = params(&agent);
    let buffer = filled_buffer(s, 60, 1);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let step = s.variants[0].config.sac.init_steps + 1;
    for _ in 0..updates {
        agent.update_at_step(buffer.sample(8, &mut rng), step);
    }
    (before, agent)
}

/// Whether every parameter whose name starts with `prefix` equals its value in `before`
/// (`None`: no such parameter).
fn unchanged(before: &HashMap<String, NamedTensor>, after: &Agent, prefix: &str) -> Option<bool> {
    let mut any = None;
    for p in after.named_params().into_iter().filter(|p| p.name.starts_with(prefix)) {
        let same = before[&p.name].values == p.values;
        any = Some(any.unwrap_or(true) && same);
    }
    any
}

#[test]
fn the_preset_resolves_to_the_released_values_and_the_study_wins() {
    let s = released("");
    let sac = &s.variants[0].config.sac;
    assert_eq!(sac.actor_update_every, 2);
    assert!(sac.start_burst);
    assert_eq!(sac.periods_in, PeriodsIn::EnvSteps);
    assert_eq!(sac.critic_target, CriticTarget::MixedTargets);
    assert!(!sac.train_refusion && !sac.update_local_targets);
    assert_eq!(sac.value_mixer_tau, ValueMixerTau::Encoder);
    assert_eq!(sac.aux.init, LinearInit::Pytorch);
    assert!(sac.aux.transition_global, "the one fix the preset keeps: the global transition loss");
    // tiny_pixels sets replay_capacity = 500 beside the preset, and the study's key wins.
    assert_eq!(sac.replay_capacity, 500);
    let bare = parse_study(
        Path::new("bare.toml"),
        &tiny_pixels("kind = \"concat\"", HAVE, "preset = \"released\"").replace("replay_capacity = 500\n", ""),
    )
    .unwrap();
    assert_eq!(bare.variants[0].config.sac.replay_capacity, 10_000, "the run script's capacity");
    // A variant may select it too, and its own keys win there.
    let text = tiny_pixels("kind = \"concat\"", HAVE, "")
        + "\n[[variant]]\nname = \"mmrl\"\n\n[[variant]]\nname = \"released\"\nsac = { preset = \"released\", actor_update_every = 3 }\n";
    let s = parse_study(Path::new("variants.toml"), &text).unwrap();
    assert!(s.variants[0].config.sac.preset.is_none() && s.variants[0].config.sac.train_refusion);
    let r = &s.variants[1].config.sac;
    assert_eq!((r.actor_update_every, r.train_refusion), (3, false));
    let err = parse_study(Path::new("bad.toml"), &tiny_pixels("kind = \"concat\"", HAVE, "preset = \"authors\""))
        .unwrap_err()
        .to_string();
    assert!(err.contains("sac.preset") && err.contains("`released`") && err.contains("authors"), "{err}");
}

#[test]
fn mmrl_validate_prints_what_the_preset_sets() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("released.toml");
    std::fs::write(&file, tiny_pixels("kind = \"fc-concat\"", HAVE, "preset = \"released\"")).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_mmrl")).arg("validate").arg(&file).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}{}", String::from_utf8_lossy(&out.stderr));
    for line in [
        "[sac] preset released sets:",
        "train_refusion = false",
        "update_local_targets = false",
        "value_mixer_tau = \"encoder\"",
        "periods_in = \"env-steps\"",
        "start_burst = true",
        "aux.init = \"pytorch\"",
        "replay_capacity = 500 (set by the study; the preset's is 10000)",
        "this variant's is `fc-concat`",
    ] {
        assert!(text.contains(line), "`{line}` missing from:\n{text}");
    }
}

#[test]
fn h_is_in_no_optimiser_so_it_and_its_target_keep_their_init() {
    let (before, agent) = trained(&released(""), 3);
    assert_eq!(unchanged(&before, &agent, "critic.value.hyper."), Some(true), "H keeps its init");
    // H' is soft-updated toward an H that never moves: (1 - tau) h + tau h is h up to rounding
    // (as in the released code's soft_update_params).
    let drift = agent
        .named_params()
        .into_iter()
        .filter(|p| p.name.starts_with("target.value.hyper."))
        .flat_map(|p| {
            let b = before[&p.name].values.clone();
            p.values.into_iter().zip(b).map(|(a, b)| (a - b).abs() / b.abs().max(1e-3))
        })
        .fold(0.0f32, f32::max);
    assert!(drift < 1e-5, "H' keeps H's init up to rounding, drifted {drift}");
    assert_eq!(unchanged(&before, &agent, "critic.value.global."), Some(false), "the rest of the critic trains");
    assert_eq!(unchanged(&before, &agent, "critic.value.local.mixer."), Some(false), "the LVE mixer trains");
    let (before, agent) = trained(&released("train_refusion = true"), 3);
    assert_eq!(unchanged(&before, &agent, "critic.value.hyper."), Some(false), "mmrl's fix trains H");
}

#[test]
fn the_per_modality_target_heads_never_move() {
    let (before, agent) = trained(&released(""), 3);
    assert_eq!(unchanged(&before, &agent, "target.value.local.heads."), Some(true));
    assert_eq!(unchanged(&before, &agent, "critic.value.local.heads."), Some(false), "their online heads train");
    assert_eq!(unchanged(&before, &agent, "target.value.global."), Some(false), "the global targets move");
    let (before, agent) = trained(&released("update_local_targets = true"), 3);
    assert_eq!(unchanged(&before, &agent, "target.value.local.heads."), Some(false), "mmrl's fix moves them");
}

#[test]
fn the_value_mixers_targets_follow_encoder_tau_and_the_heads_critic_tau() {
    let check = |extra: &str, mixer_tau: f64| {
        let (before, agent) = trained(&released(&format!("critic_tau = 0.5\nencoder_tau = 0.25\n{extra}")), 1);
        let after = params(&agent);
        let mut seen = 0;
        for (name, tau) in [("local.mixer.", mixer_tau), ("global.", 0.5)] {
            for p in agent.named_params().into_iter().filter(|p| p.name.starts_with(&format!("target.value.{name}"))) {
                let online = &after[&p.name.replacen("target.", "critic.", 1)];
                // One update, then one soft update: the target was the online init.
                for ((t, o), b) in p.values.iter().zip(&online.values).zip(&before[&p.name].values) {
                    let want = (1.0 - tau) * f64::from(*b) + tau * f64::from(*o);
                    assert!((f64::from(*t) - want).abs() < 1e-6, "{}: {t} vs {want}", p.name);
                }
                seen += 1;
            }
        }
        assert!(seen > 4, "mixer and head parameters were checked");
    };
    check("", 0.25);
    check("value_mixer_tau = \"critic\"", 0.5);
}

#[test]
fn the_burst_does_an_actor_and_a_target_step_per_update_as_the_released_loop() {
    let run = |extra: &str| {
        let s = released(extra);
        let sac = s.variants[0].config.sac.clone();
        let mut agent = Agent::new(&s.variants[0], 3, &cpu()).unwrap();
        let buffer = filled_buffer(&s, 60, 1);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut counts = Vec::new();
        // The training loop's schedule: updates_at(step) updates at each step.
        for step in sac.init_steps + 1..=sac.init_steps + 3 {
            for _ in 0..sac.updates_at(step) {
                agent.update_at_step(buffer.sample(8, &mut rng), step);
            }
            counts.push((agent.updates(), agent.actor_steps(), agent.target_updates()));
        }
        counts
    };
    // init_steps = 40: the burst's 40 updates at env step 41 (the released loop's step 40, even)
    // each step the actor and the targets; step 42 (odd there) neither; step 43 both.
    assert_eq!(run(""), [(40, 40, 40), (41, 40, 40), (42, 41, 41)]);
    // Counted in updates, the burst does half of each (mmrl's count before), and update 40 (at
    // step 42) is on both periods.
    assert_eq!(run("periods_in = \"updates\""), [(40, 20, 20), (41, 21, 21), (42, 21, 21)]);
}

#[test]
fn without_an_env_step_the_periods_count_updates() {
    let s = released("");
    let mut agent = Agent::new(&s.variants[0], 3, &cpu()).unwrap();
    let buffer = filled_buffer(&s, 60, 1);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for _ in 0..4 {
        agent.update(buffer.sample(8, &mut rng));
    }
    assert_eq!((agent.actor_steps(), agent.target_updates()), (2, 2));
}
