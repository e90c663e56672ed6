//! Evaluation with the deterministic mean action on fixed seeds distinct from training seeds
//! (a `random` policy draws uniform actions from a generator seeded by the evaluation seed).

use crate::experiment::metrics::mean_std;
use crate::plugin::{Env, Observation, Transition};
use crate::replay::FrameStacker;
use crate::sac::Agent;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Evaluation seeds live far from training seeds (training uses `seed * 1_000_003 + episode`).
pub const EVAL_SEED_BASE: u64 = 0x8000_0000_0000_0000;

/// Simulator ticks after which a collision counts as late (10 s at the driving env's 20 Hz):
/// collisions spread over an episode, not just its first seconds, show that the task needs
/// perception all the way. An env step covers the ticks its `ticks` info says (1 when absent).
pub const LATE_AFTER_TICKS: usize = 200;

/// The outcome of one evaluation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalResult {
    /// Environment steps of training when it ran.
    pub step: usize,
    /// Each episode's return (ER).
    pub returns: Vec<f64>,
    /// Mean and std of the returns.
    pub mean_return: f64,
    /// Std of the returns.
    pub std_return: f64,
    /// Each episode's summed `distance` info; empty when the env reports no `distance`
    /// (every env but the driving one).
    pub distances: Vec<f64>,
    /// Each episode's count of simulator ticks with a collision (the `collision_ticks` info, or,
    /// where the env reports none, steps whose `collision` info is > 0); empty when the env
    /// reports no `collision`.
    pub collisions: Vec<f64>,
    /// Each episode's count of collision ticks after the first [`LATE_AFTER_TICKS`] ticks (a
    /// step's ticks count as late when the step ends after it);
    /// empty when the env reports no `collision` (and in summaries written before it existed).
    #[serde(default)]
    pub late_collisions: Vec<f64>,
}

/// What [`evaluate_observed`] shows its observer: each episode's first observation, then for
/// each step the action chosen (with the agent and the stacks it chose from) and the transition.
#[derive(Clone, Copy)]
pub enum EvalEvent<'a> {
    /// Episode `episode` was reset to this observation.
    Reset {
        /// Episode index (0-based).
        episode: usize,
        /// The first observation.
        observation: &'a Observation,
    },
    /// Episode `episode` is about to take `action` (in `[-1, 1]^|A|`, before the env's scaling),
    /// chosen by `agent` from `stacks`; its [`EvalEvent::Step`] follows.
    Act {
        /// Episode index (0-based).
        episode: usize,
        /// The agent acting (for diagnostics such as [`Agent::critic_view`]).
        agent: &'a Agent,
        /// The frame stacks the action was chosen from.
        stacks: &'a FrameStacker,
        /// The action.
        action: &'a [f32],
    },
    /// Episode `episode` took a step.
    Step {
        /// Episode index (0-based).
        episode: usize,
        /// The step's outcome (its observation, reward, info).
        transition: &'a Transition,
    },
}

/// Run `episodes` deterministic episodes seeded from `seed`.
pub fn evaluate(agent: &mut Agent, env: &mut dyn Env, episodes: usize, seed: u64, step: usize) -> EvalResult {
    evaluate_observed(agent, env, episodes, seed, step, &mut |_| {})
}

/// [`evaluate`], showing every reset and step to `observe` (e.g. to record a GIF); the result is
/// the same as without an observer.
pub fn evaluate_observed(
    agent: &mut Agent,
    env: &mut dyn Env,
    episodes: usize,
    seed: u64,
    step: usize,
    observe: &mut dyn FnMut(EvalEvent<'_>),
) -> EvalResult {
    let mut stacker = FrameStacker::new(&env.spec().modalities);
    let mut returns = Vec::new();
    let mut distances = Vec::new();
    let mut collisions = Vec::new();
    let mut late_collisions = Vec::new();
    let (mut reports_distance, mut reports_collision) = (false, false);
    for e in 0..episodes {
        let episode_seed = EVAL_SEED_BASE + seed * 10_007 + e as u64;
        let obs = env.reset(episode_seed);
        observe(EvalEvent::Reset { episode: e, observation: &obs });
        stacker.reset(&obs);
        let mut random = agent.is_random().then(|| ChaCha8Rng::seed_from_u64(episode_seed ^ 0x6576_616c));
        let (mut ret, mut dist, mut coll, mut late) = (0.0, 0.0, 0.0, 0.0);
        let mut ticks = 0usize;
        loop {
            let unit = match random.as_mut() {
                Some(rng) => (0..env.spec().action.dim()).map(|_| rng.gen_range(-1.0f32..1.0)).collect(),
                None => agent.act(&stacker, true),
            };
            observe(EvalEvent::Act { episode: e, agent, stacks: &stacker, action: &unit });
            let t = env.step(&env.spec().action.scale(&unit));
            ticks += t.info.get("ticks").map_or(1, |&n| n as usize);
            ret += f64::from(t.reward);
            if let Some(d) = t.info.get("distance") {
                dist += d;
                reports_distance = true;
            }
            if let Some(&c) = t.info.get("collision") {
                let hit = t.info.get("collision_ticks").copied().unwrap_or(f64::from(u8::from(c > 0.0)));
                coll += hit;
                if ticks > LATE_AFTER_TICKS {
                    late += hit;
                }
                reports_collision = true;
            }
            observe(EvalEvent::Step { episode: e, transition: &t });
            stacker.push(&t.observation);
            if t.terminated || t.truncated {
                break;
            }
        }
        returns.push(ret);
        distances.push(dist);
        collisions.push(coll);
        late_collisions.push(late);
    }
    if !reports_distance {
        distances.clear();
    }
    if !reports_collision {
        collisions.clear();
        late_collisions.clear();
    }
    let (mean_return, std_return) = mean_std(&returns);
    EvalResult { step, returns, mean_return, std_return, distances, collisions, late_collisions }
}
