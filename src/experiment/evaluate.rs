//! Evaluation with the deterministic mean action on fixed seeds distinct from training seeds.

use super::metrics::mean_std;
use crate::plugin::Env;
use crate::replay::FrameStacker;
use crate::sac::Agent;
use serde::{Deserialize, Serialize};

/// Evaluation seeds live far from training seeds (training uses `seed * 1_000_003 + episode`).
pub const EVAL_SEED_BASE: u64 = 0x8000_0000_0000_0000;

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
    /// Each episode's count of steps with a collision (`collision` info > 0); empty when the env
    /// reports no `collision`.
    pub collisions: Vec<f64>,
}

/// Run `episodes` deterministic episodes seeded from `seed`.
pub fn evaluate(agent: &mut Agent, env: &mut dyn Env, episodes: usize, seed: u64, step: usize) -> EvalResult {
    let mut stacker = FrameStacker::new(&env.spec().modalities);
    let mut returns = Vec::new();
    let mut distances = Vec::new();
    let mut collisions = Vec::new();
    let (mut reports_distance, mut reports_collision) = (false, false);
    for e in 0..episodes {
        let obs = env.reset(EVAL_SEED_BASE + seed * 10_007 + e as u64);
        stacker.reset(&obs);
        let (mut ret, mut dist, mut coll) = (0.0, 0.0, 0.0);
        loop {
            let unit = agent.act(&stacker, true);
            let t = env.step(&env.spec().action.scale(&unit));
            ret += f64::from(t.reward);
            if let Some(d) = t.info.get("distance") {
                dist += d;
                reports_distance = true;
            }
            if let Some(&c) = t.info.get("collision") {
                coll += f64::from(u8::from(c > 0.0));
                reports_collision = true;
            }
            stacker.push(&t.observation);
            if t.terminated || t.truncated {
                break;
            }
        }
        returns.push(ret);
        distances.push(dist);
        collisions.push(coll);
    }
    if !reports_distance {
        distances.clear();
    }
    if !reports_collision {
        collisions.clear();
    }
    let (mean_return, std_return) = mean_std(&returns);
    EvalResult { step, returns, mean_return, std_return, distances, collisions }
}
