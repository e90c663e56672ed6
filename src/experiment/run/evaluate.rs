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

/// The reset seed of evaluation episode `e` of a run seeded `seed`.
fn episode_seed(seed: u64, e: usize) -> u64 {
    EVAL_SEED_BASE + seed * 10_007 + e as u64
}

/// One episode's running totals.
#[derive(Default)]
struct Totals {
    ret: f64,
    dist: f64,
    coll: f64,
    late: f64,
    ticks: usize,
}

impl Totals {
    /// Add a step's outcome; returns (reports distance, reports collision).
    fn add(&mut self, t: &Transition) -> (bool, bool) {
        self.ticks += t.info.get("ticks").map_or(1, |&n| n as usize);
        self.ret += f64::from(t.reward);
        let mut reports = (false, false);
        if let Some(d) = t.info.get("distance") {
            self.dist += d;
            reports.0 = true;
        }
        if let Some(&c) = t.info.get("collision") {
            let hit = t.info.get("collision_ticks").copied().unwrap_or(f64::from(u8::from(c > 0.0)));
            self.coll += hit;
            if self.ticks > LATE_AFTER_TICKS {
                self.late += hit;
            }
            reports.1 = true;
        }
        reports
    }
}

/// The result of finished episodes' totals, in episode order.
fn result(step: usize, totals: &[Totals], reports_distance: bool, reports_collision: bool) -> EvalResult {
    let returns: Vec<f64> = totals.iter().map(|t| t.ret).collect();
    let pick = |on: bool, f: fn(&Totals) -> f64| if on { totals.iter().map(f).collect() } else { Vec::new() };
    let (mean_return, std_return) = mean_std(&returns);
    EvalResult {
        step,
        returns,
        mean_return,
        std_return,
        distances: pick(reports_distance, |t| t.dist),
        collisions: pick(reports_collision, |t| t.coll),
        late_collisions: pick(reports_collision, |t| t.late),
    }
}

/// [`evaluate`] with `envs.len()` episodes at a time: each env runs one episode (the same reset
/// seeds as [`evaluate`]), every tick one forward over the envs still running
/// ([`Agent::act_batch`]), then the next wave. The agent draws as many noise values as
/// [`evaluate`] would, so training after it goes on identically, and each env's actions are the
/// ones [`evaluate`]'s forward of one gives, bit for bit, so the episodes are [`evaluate`]'s
/// (`tests/batched_actions.rs`).
pub fn evaluate_batched(
    agent: &mut Agent,
    envs: &mut [Box<dyn Env>],
    episodes: usize,
    seed: u64,
    step: usize,
) -> EvalResult {
    assert!(!envs.is_empty(), "a batched evaluation needs at least one env");
    if envs.len() == 1 {
        return evaluate(agent, envs[0].as_mut(), episodes, seed, step);
    }
    let specs = envs[0].spec().clone();
    let mut totals: Vec<Totals> = Vec::with_capacity(episodes);
    let (mut reports_distance, mut reports_collision) = (false, false);
    for wave in (0..episodes).step_by(envs.len()) {
        let count = envs.len().min(episodes - wave);
        let mut stackers: Vec<FrameStacker> = (0..count).map(|_| FrameStacker::new(&specs.modalities)).collect();
        let mut randoms: Vec<Option<ChaCha8Rng>> = Vec::with_capacity(count);
        for (k, (env, stacker)) in envs.iter_mut().zip(&mut stackers).enumerate() {
            let s = episode_seed(seed, wave + k);
            stacker.reset(&env.reset(s));
            randoms.push(agent.is_random().then(|| ChaCha8Rng::seed_from_u64(s ^ 0x6576_616c)));
        }
        let mut wave_totals: Vec<Totals> = (0..count).map(|_| Totals::default()).collect();
        let mut running: Vec<usize> = (0..count).collect();
        while !running.is_empty() {
            let actions: Vec<Vec<f32>> = if agent.is_random() {
                running
                    .iter()
                    .map(|&k| {
                        let rng = randoms[k].as_mut().expect("a random agent's generator");
                        (0..specs.action.dim()).map(|_| rng.gen_range(-1.0f32..1.0)).collect()
                    })
                    .collect()
            } else {
                let refs: Vec<&FrameStacker> = running.iter().map(|&k| &stackers[k]).collect();
                agent.act_batch(&refs, true)
            };
            let mut still = Vec::with_capacity(running.len());
            for (&k, unit) in running.iter().zip(&actions) {
                let t = envs[k].step(&specs.action.scale(unit));
                let (d, c) = wave_totals[k].add(&t);
                reports_distance |= d;
                reports_collision |= c;
                stackers[k].push(&t.observation);
                if !(t.terminated || t.truncated) {
                    still.push(k);
                }
            }
            running = still;
        }
        totals.extend(wave_totals);
    }
    result(step, &totals, reports_distance, reports_collision)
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
    let mut totals: Vec<Totals> = Vec::with_capacity(episodes);
    let (mut reports_distance, mut reports_collision) = (false, false);
    for e in 0..episodes {
        let episode_seed = episode_seed(seed, e);
        let obs = env.reset(episode_seed);
        observe(EvalEvent::Reset { episode: e, observation: &obs });
        stacker.reset(&obs);
        let mut random = agent.is_random().then(|| ChaCha8Rng::seed_from_u64(episode_seed ^ 0x6576_616c));
        let mut episode = Totals::default();
        loop {
            let unit = match random.as_mut() {
                Some(rng) => (0..env.spec().action.dim()).map(|_| rng.gen_range(-1.0f32..1.0)).collect(),
                None => agent.act(&stacker, true),
            };
            observe(EvalEvent::Act { episode: e, agent, stacks: &stacker, action: &unit });
            let t = env.step(&env.spec().action.scale(&unit));
            let (d, c) = episode.add(&t);
            reports_distance |= d;
            reports_collision |= c;
            observe(EvalEvent::Step { episode: e, transition: &t });
            stacker.push(&t.observation);
            if t.terminated || t.truncated {
                break;
            }
        }
        totals.push(episode);
    }
    result(step, &totals, reports_distance, reports_collision)
}
