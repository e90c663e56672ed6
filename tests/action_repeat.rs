//! The highway's `action_repeat`: one step of k ticks is k one-tick steps with the action held
//! (the same world, summed reward and distance, the events of every tick), the episode still
//! ends after `episode_length` ticks, and the evaluator counts time in ticks.

use mmrl::plugin::{Env, EnvConfig, ModalityConfig, ModalitySpec, Transition};
use mmrl::plugins::env::highway::{Highway, HighwayConfig};

/// RGB and polarity events (per-pixel event counts, so they add up exactly) at 32 px, plus the
/// privileged state.
fn modalities() -> Vec<ModalitySpec> {
    let text = "[[m]]\nkind = \"rgb\"\nheight = 32\nwidth = 32\nstack = 1\n\
         [[m]]\nkind = \"events\"\nheight = 32\nwidth = 32\nstack = 1\nrepresentation = \"polarity\"\n\
         [[m]]\nkind = \"state\"\nvehicles = 4\nstack = 1\n";
    let t: toml::Table = toml::from_str(text).unwrap();
    let mods: Vec<Box<dyn ModalityConfig>> = t["m"].clone().try_into().unwrap();
    mods.iter().map(|m| m.spec()).collect()
}

fn env(extra: &str) -> Highway {
    let cfg: HighwayConfig = toml::from_str(extra).unwrap();
    cfg.build_highway(&cfg.spec(&modalities()).modalities, "ClearNoon").unwrap()
}

fn info(t: &Transition, key: &str) -> f64 {
    t.info[key]
}

#[test]
fn a_repeated_step_is_its_ticks_with_the_action_held() {
    let k = 4;
    let mut once = env("");
    let mut repeated = env(&format!("action_repeat = {k}"));
    let first = once.reset(7);
    assert_eq!(first, repeated.reset(7));
    let action = [0.15, 0.8];
    for step in 0..5 {
        let mut reward = 0.0f32;
        let (mut distance, mut impulse, mut collision_ticks) = (0.0f64, 0.0f64, 0.0f64);
        let mut events = vec![0.0f32; 2 * 32 * 32];
        let mut last = None;
        for _ in 0..k {
            let t = once.step(&action);
            assert_eq!(info(&t, "ticks"), 1.0);
            reward += t.reward;
            distance += info(&t, "distance");
            impulse += info(&t, "collision");
            collision_ticks += info(&t, "collision_ticks");
            for (sum, e) in events.iter_mut().zip(&t.observation.frames[1]) {
                *sum += e;
            }
            last = Some(t);
        }
        let last = last.unwrap();
        let r = repeated.step(&action);
        assert_eq!(info(&r, "ticks"), k as f64, "step {step}");
        assert_eq!(r.observation.frames[0], last.observation.frames[0], "the last tick's RGB, step {step}");
        assert_eq!(r.observation.frames[2], last.observation.frames[2], "the last tick's state, step {step}");
        assert_eq!(r.observation.frames[1], events, "the events of all {k} ticks, step {step}");
        assert!((r.reward - reward).abs() <= 1e-5 * reward.abs().max(1.0), "reward {} vs {reward}", r.reward);
        assert!((info(&r, "distance") - distance).abs() < 1e-4, "distance, step {step}");
        assert_eq!(info(&r, "collision"), impulse);
        assert_eq!(info(&r, "collision_ticks"), collision_ticks);
        assert_eq!((r.terminated, r.truncated), (last.terminated, last.truncated));
    }
    // The car drove: the comparison above was not between two cars standing still.
    assert!(info(&repeated.step(&action), "distance") > 0.1);
}

#[test]
fn the_episode_still_ends_after_episode_length_ticks() {
    let mut e = env("action_repeat = 4\nepisode_length = 10\ncrash_impulse = 0.0");
    e.reset(3);
    let ticks: Vec<_> = (0..3).map(|_| e.step(&[0.0, 0.2])).map(|t| (info(&t, "ticks"), t.truncated)).collect();
    assert_eq!(ticks, [(4.0, false), (4.0, false), (2.0, true)]);
}

#[test]
fn an_action_repeat_outside_its_range_is_refused_by_name() {
    for bad in ["action_repeat = 0", "action_repeat = 101"] {
        let cfg: HighwayConfig = toml::from_str(bad).unwrap();
        let err = cfg.validate(&modalities()).unwrap_err().to_string();
        assert!(err.contains("action_repeat") && err.contains("1..=100"), "{bad}: {err}");
    }
}

/// The synthetic env, reporting every step as 10 ticks of which 2 collide.
struct TenTickSteps(Box<dyn Env>);

impl Env for TenTickSteps {
    fn spec(&self) -> &mmrl::plugin::EnvSpec {
        self.0.spec()
    }
    fn reset(&mut self, seed: u64) -> mmrl::plugin::Observation {
        self.0.reset(seed)
    }
    fn step(&mut self, action: &[f32]) -> Transition {
        let mut t = self.0.step(action);
        t.info.insert("ticks".into(), 10.0);
        t.info.insert("collision".into(), 1.0);
        t.info.insert("collision_ticks".into(), 2.0);
        t
    }
}

#[test]
fn the_evaluator_counts_collisions_and_their_lateness_in_ticks() {
    let study = mmrl::config::parse_study(
        std::path::Path::new("t.toml"),
        "[study]\nname = \"t\"\nsteps = 10\n[env]\nkind = \"synthetic\"\nepisode_length = 30\n\
         [[modality]]\nkind = \"state\"\n[encoder]\nkind = \"mlp\"\n[fusion]\nkind = \"concat\"\n\
         [value]\nkind = \"gve\"\n[sac]\npolicy = \"random\"\n",
    )
    .unwrap();
    let v = &study.variants[0];
    let specs: Vec<_> = v.config.modality.iter().map(|m| m.spec()).collect();
    let mut env = TenTickSteps(v.config.env.build(&specs, "default").unwrap());
    let mut agent = mmrl::sac::Agent::new(v, 1, &mmrl::engine::device::cpu()).unwrap();
    let r = mmrl::experiment::evaluate::evaluate(&mut agent, &mut env, 2, 0, 0);
    // 30 steps of 10 ticks: 60 collision ticks, of which those of steps 21-30 (ending after tick
    // 200) are late.
    assert_eq!(r.collisions, [60.0, 60.0]);
    assert_eq!(r.late_collisions, [20.0, 20.0]);
}
