//! Every step of evaluation episodes as CSV rows (`mmrl eval --trace`): what a policy does step
//! by step (speed, lane offset, collisions on the highway) and what its critic makes of each
//! state (final and branch values, modality weights), where a mean over episodes hides it.

use crate::experiment::EvalEvent;
use crate::experiment::metrics::mean_std;
use std::collections::BTreeMap;
use std::fmt::Write;

/// Collects `episode,step,reward,terminated,truncated,<info keys...>,<critic keys...>` rows; the
/// info and critic columns are the first step's keys in their (sorted) order, and a key a later
/// step lacks is left empty. The critic columns ([`crate::sac::Agent::critic_view`] of the state
/// and action of each step, prefixed `critic_`) are there for learning agents, not for `random`.
#[derive(Debug, Default)]
pub struct StepTrace {
    keys: Vec<String>,
    critic_keys: Vec<String>,
    /// The critic's view of the step about to be taken.
    pending: BTreeMap<String, f64>,
    /// Every step's mixing weights, by critic key (`weight_<m>`).
    weights: BTreeMap<String, Vec<f64>>,
    rows: String,
    step: usize,
}

impl StepTrace {
    /// An empty trace.
    pub fn new() -> Self {
        Self::default()
    }

    /// Record one evaluation event (a reset restarts the step count).
    pub fn observe(&mut self, event: EvalEvent<'_>) {
        match event {
            EvalEvent::Reset { .. } => self.step = 0,
            EvalEvent::Act { agent, stacks, action, .. } => {
                self.pending = if agent.is_random() { BTreeMap::new() } else { agent.critic_view(stacks, action) };
            }
            EvalEvent::Step { episode, transition: t } => {
                let critic = std::mem::take(&mut self.pending);
                for (k, v) in critic.iter().filter(|(k, _)| k.starts_with("weight_")) {
                    self.weights.entry(k.clone()).or_default().push(*v);
                }
                self.push_row(episode, t, &critic);
            }
        }
    }

    fn push_row(&mut self, episode: usize, t: &crate::plugin::Transition, critic: &BTreeMap<String, f64>) {
        if self.rows.is_empty() {
            self.keys = t.info.keys().cloned().collect();
            self.critic_keys = critic.keys().cloned().collect();
        }
        self.step += 1;
        let _ = write!(self.rows, "{episode},{},{},{},{}", self.step, t.reward, t.terminated, t.truncated);
        let cells = self.keys.iter().map(|k| t.info.get(k)).chain(self.critic_keys.iter().map(|k| critic.get(k)));
        for v in cells {
            self.rows.push(',');
            if let Some(v) = v {
                let _ = write!(self.rows, "{v}");
            }
        }
        self.rows.push('\n');
    }

    /// Each mixing weight over every traced step: (name without `weight_`, mean, std, min, max),
    /// sorted by name; empty for a critic without weights.
    pub fn weight_summary(&self) -> Vec<(String, f64, f64, f64, f64)> {
        self.weights
            .iter()
            .map(|(k, vs)| {
                let (mean, std) = mean_std(vs);
                let (lo, hi) = vs.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
                (k.trim_start_matches("weight_").to_string(), mean, std, lo, hi)
            })
            .collect()
    }

    /// The CSV text, header first.
    pub fn to_csv(&self) -> String {
        let mut header = String::from("episode,step,reward,terminated,truncated");
        for k in &self.keys {
            header.push(',');
            header.push_str(k);
        }
        for k in &self.critic_keys {
            header.push_str(",critic_");
            header.push_str(k);
        }
        header.push('\n');
        header + &self.rows
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plugin::{Observation, Transition};
    use std::collections::BTreeMap;

    fn step(reward: f32, info: &[(&str, f64)], terminated: bool) -> Transition {
        Transition {
            observation: Observation { frames: vec![] },
            reward,
            terminated,
            truncated: false,
            info: info.iter().map(|(k, v)| (k.to_string(), *v)).collect::<BTreeMap<_, _>>(),
        }
    }

    #[test]
    fn rows_follow_episodes_and_steps_with_the_first_steps_info_columns() {
        let obs = Observation { frames: vec![] };
        let mut trace = StepTrace::new();
        trace.observe(EvalEvent::Reset { episode: 0, observation: &obs });
        trace.observe(EvalEvent::Step {
            episode: 0,
            transition: &step(1.5, &[("speed", 3.0), ("distance", 0.2)], false),
        });
        trace.observe(EvalEvent::Step { episode: 0, transition: &step(-1.0, &[("distance", 0.1)], true) });
        trace.observe(EvalEvent::Reset { episode: 1, observation: &obs });
        trace.observe(EvalEvent::Step {
            episode: 1,
            transition: &step(0.5, &[("speed", 4.0), ("distance", 0.3)], false),
        });
        assert_eq!(
            trace.to_csv(),
            "episode,step,reward,terminated,truncated,distance,speed\n\
             0,1,1.5,false,false,0.2,3\n0,2,-1,true,false,0.1,\n1,1,0.5,false,false,0.3,4\n"
        );
    }
}
