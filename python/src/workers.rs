//! The vector env's threads: each worker owns a contiguous block of sub-envs for the env's whole
//! life (so an env's buffers stay in one core's cache), takes one command per call, and sends
//! back its block already batched in gymnasium's layouts (the RGB conversion and the copies run
//! on the workers, in parallel). Dropping the pool ends and joins every worker.

use crate::arrays::{Batch, Layout};
use crate::episode::{Episodes, StepError};
use mmrl_env::{Observation, Transition};
use std::collections::BTreeMap;
use std::sync::mpsc::{Receiver, Sender, channel};
use std::thread::JoinHandle;

/// One sub-env and whether its next step is an autoreset.
pub struct Slot {
    /// The sub-env.
    pub episodes: Episodes,
    /// Its last step ended an episode: the next step resets it (gymnasium's `NEXT_STEP`).
    pub reset_next: bool,
}

/// What one sub-env did in a call.
enum Outcome {
    /// It was reset (by `reset`, or by the autoreset of `step`).
    Reset(Observation),
    /// It stepped.
    Step(Transition),
}

/// A block of sub-envs' results, batched: per modality the frames of every sub-env in order,
/// and per sub-env the reward, the end flags and the info (`None` for a reset).
pub struct Block {
    /// One batch per modality.
    pub frames: Vec<Batch>,
    /// Rewards (0 for a reset).
    pub rewards: Vec<f64>,
    /// True terminations.
    pub terminated: Vec<bool>,
    /// Truncations.
    pub truncated: Vec<bool>,
    /// The step's info; `None` where the sub-env was reset.
    pub infos: Vec<Option<BTreeMap<String, f64>>>,
}

impl Block {
    fn new(outcomes: Vec<Outcome>, layouts: &[Layout]) -> Self {
        let n = outcomes.len();
        let mut block = Self {
            frames: layouts.iter().map(|l| Batch::with_capacity(*l, n)).collect(),
            rewards: Vec::with_capacity(n),
            terminated: Vec::with_capacity(n),
            truncated: Vec::with_capacity(n),
            infos: Vec::with_capacity(n),
        };
        for outcome in outcomes {
            let frames = match outcome {
                Outcome::Reset(obs) => {
                    block.rewards.push(0.0);
                    block.terminated.push(false);
                    block.truncated.push(false);
                    block.infos.push(None);
                    obs.frames
                }
                Outcome::Step(t) => {
                    block.rewards.push(t.reward as f64);
                    block.terminated.push(t.terminated);
                    block.truncated.push(t.truncated);
                    block.infos.push(Some(t.info));
                    t.observation.frames
                }
            };
            for ((batch, layout), frame) in block.frames.iter_mut().zip(layouts).zip(&frames) {
                batch.push(*layout, frame);
            }
        }
        block
    }

    /// Append `other` (the next sub-envs).
    pub fn append(&mut self, other: Block) {
        for (a, b) in self.frames.iter_mut().zip(other.frames) {
            a.append(b);
        }
        self.rewards.extend(other.rewards);
        self.terminated.extend(other.terminated);
        self.truncated.extend(other.truncated);
        self.infos.extend(other.infos);
    }
}

/// A call for one worker, on its own sub-envs only.
enum Command {
    /// Reset with these seeds (`None`: the env's generator's next).
    Reset(Vec<Option<u64>>),
    /// Step with these actions (2 per sub-env, already checked).
    Step(Vec<f32>),
}

struct Worker {
    commands: Option<Sender<Command>>,
    outcomes: Receiver<Result<Block, StepError>>,
    thread: Option<JoinHandle<()>>,
    envs: usize,
}

/// Sub-envs spread over worker threads.
pub struct Pool {
    workers: Vec<Worker>,
}

/// Why a pooled call failed.
#[derive(Debug)]
pub enum PoolError {
    /// A sub-env refused the step.
    Step(StepError),
    /// A worker died (a sub-env panicked).
    Died,
}

impl Pool {
    /// Spread `slots` over `threads` workers (contiguous blocks, the first ones one larger),
    /// batching frames in `layouts`.
    pub fn new(slots: Vec<Slot>, threads: usize, layouts: Vec<Layout>) -> Self {
        let threads = threads.clamp(1, slots.len().max(1));
        let (base, extra) = (slots.len() / threads, slots.len() % threads);
        let mut slots = slots.into_iter();
        let workers = (0..threads)
            .map(|w| {
                let block: Vec<Slot> = slots.by_ref().take(base + usize::from(w < extra)).collect();
                spawn(block, layouts.clone())
            })
            .collect();
        Self { workers }
    }

    /// How many sub-envs.
    pub fn len(&self) -> usize {
        self.workers.iter().map(|w| w.envs).sum()
    }

    /// Whether it holds none.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// How many worker threads.
    pub fn threads(&self) -> usize {
        self.workers.len()
    }

    /// Reset sub-env `i` with `seeds[i]`; every sub-env's result in order.
    pub fn reset(&self, seeds: &[Option<u64>]) -> Result<Block, PoolError> {
        self.call(|start, n| Command::Reset(seeds[start..start + n].to_vec()))
    }

    /// Step sub-env `i` with `actions[2 i..2 i + 2]`; every sub-env's result in order.
    pub fn step(&self, actions: &[f32]) -> Result<Block, PoolError> {
        self.call(|start, n| Command::Step(actions[2 * start..2 * (start + n)].to_vec()))
    }

    fn call(&self, command: impl Fn(usize, usize) -> Command) -> Result<Block, PoolError> {
        let mut start = 0;
        for w in &self.workers {
            let sent = w.commands.as_ref().is_some_and(|c| c.send(command(start, w.envs)).is_ok());
            if !sent {
                return Err(PoolError::Died);
            }
            start += w.envs;
        }
        let mut out: Option<Block> = None;
        let mut refused = None;
        for w in &self.workers {
            match w.outcomes.recv() {
                Ok(Ok(block)) => match &mut out {
                    None => out = Some(block),
                    Some(all) => all.append(block),
                },
                Ok(Err(e)) => refused = refused.or(Some(PoolError::Step(e))),
                Err(_) => refused = Some(PoolError::Died),
            }
        }
        match (refused, out) {
            (Some(e), _) => Err(e),
            (None, Some(all)) => Ok(all),
            (None, None) => Err(PoolError::Died),
        }
    }
}

impl Drop for Pool {
    fn drop(&mut self) {
        for w in &mut self.workers {
            w.commands.take(); // the worker's loop ends when its channel closes
        }
        for w in &mut self.workers {
            if let Some(t) = w.thread.take() {
                let _ = t.join();
            }
        }
    }
}

fn spawn(mut block: Vec<Slot>, layouts: Vec<Layout>) -> Worker {
    let (commands, inbox) = channel::<Command>();
    let (outbox, outcomes) = channel();
    let envs = block.len();
    let thread = std::thread::Builder::new()
        .name("mmrl-highway-worker".into())
        .spawn(move || {
            for command in inbox {
                let outcomes: Result<Vec<Outcome>, StepError> = match command {
                    Command::Reset(seeds) => Ok(block
                        .iter_mut()
                        .zip(seeds)
                        .map(|(slot, seed)| {
                            slot.reset_next = false;
                            Outcome::Reset(slot.episodes.reset(seed))
                        })
                        .collect()),
                    Command::Step(actions) => {
                        block.iter_mut().zip(actions.chunks(2)).map(|(slot, a)| step(slot, a)).collect()
                    }
                };
                let result = outcomes.map(|o| Block::new(o, &layouts));
                if outbox.send(result).is_err() {
                    break;
                }
            }
        })
        .expect("the OS could not start a worker thread");
    Worker { commands: Some(commands), outcomes, thread: Some(thread), envs }
}

/// One sub-env's step under gymnasium's `NEXT_STEP` autoreset.
fn step(slot: &mut Slot, action: &[f32]) -> Result<Outcome, StepError> {
    if slot.reset_next {
        slot.reset_next = false;
        return Ok(Outcome::Reset(slot.episodes.reset(None)));
    }
    let t = slot.episodes.step(action)?;
    slot.reset_next = t.terminated || t.truncated;
    Ok(Outcome::Step(t))
}
