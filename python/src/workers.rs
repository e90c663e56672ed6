//! The vector env's threads: each worker owns a contiguous block of sub-envs for the env's whole
//! life (so an env's buffers stay in one core's cache), takes one command per call, and writes
//! its block's frames straight into the call's batched arrays (the RGB conversion and the copies
//! run on the workers, in parallel; the calling thread only waits). Dropping the pool ends and
//! joins every worker.

use crate::arrays::{Batch, Layout, Sink};
use crate::episode::{Episodes, StepError};
use mmrl_env::Observation;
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

/// Every sub-env's result of a call: per modality the batched frames, per sub-env the reward,
/// the end flags and the info (`None` where it was reset).
pub struct Results {
    /// One batch per modality, `[N, ...]`.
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

/// A worker's part of a call's results (its frames are already in the batches).
#[derive(Default)]
struct Part {
    rewards: Vec<f64>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    infos: Vec<Option<BTreeMap<String, f64>>>,
}

/// A call for one worker, on its own sub-envs only, with its windows onto the batches.
enum Command {
    /// Reset with these seeds (`None`: the env's generator's next).
    Reset(Vec<Option<u64>>, Vec<Sink>),
    /// Step with these actions (2 per sub-env, already checked).
    Step(Vec<f32>, Vec<Sink>),
}

struct Worker {
    commands: Option<Sender<Command>>,
    parts: Receiver<Result<Part, StepError>>,
    thread: Option<JoinHandle<()>>,
    envs: usize,
}

/// Sub-envs spread over worker threads.
pub struct Pool {
    workers: Vec<Worker>,
    layouts: Vec<Layout>,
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
        Self { workers, layouts }
    }

    /// How many sub-envs.
    fn len(&self) -> usize {
        self.workers.iter().map(|w| w.envs).sum()
    }

    /// Reset sub-env `i` with `seeds[i]`.
    pub fn reset(&self, seeds: &[Option<u64>]) -> Result<Results, PoolError> {
        self.call(|start, n, sinks| Command::Reset(seeds[start..start + n].to_vec(), sinks))
    }

    /// Step sub-env `i` with `actions[2 i..2 i + 2]`.
    pub fn step(&self, actions: &[f32]) -> Result<Results, PoolError> {
        self.call(|start, n, sinks| Command::Step(actions[2 * start..2 * (start + n)].to_vec(), sinks))
    }

    fn call(&self, command: impl Fn(usize, usize, Vec<Sink>) -> Command) -> Result<Results, PoolError> {
        let n = self.len();
        let mut frames: Vec<Batch> = self.layouts.iter().map(|l| Batch::zeroed(*l, n)).collect();
        let mut sent = 0;
        let mut start = 0;
        for w in &self.workers {
            let sinks = frames
                .iter_mut()
                .zip(&self.layouts)
                // SAFETY: the windows of different workers are disjoint (consecutive blocks); the
                // batches are not touched until every worker that got a command has answered below.
                .map(|(b, l)| unsafe { b.sink(*l, start, w.envs) })
                .collect();
            if w.commands.as_ref().is_none_or(|c| c.send(command(start, w.envs, sinks)).is_err()) {
                break;
            }
            sent += 1;
            start += w.envs;
        }
        let mut all = Part::default();
        let mut refused = (sent < self.workers.len()).then_some(PoolError::Died);
        for w in &self.workers[..sent] {
            // A worker's answer (or its death: the channel closes) means it no longer writes.
            match w.parts.recv() {
                Ok(Ok(part)) => {
                    all.rewards.extend(part.rewards);
                    all.terminated.extend(part.terminated);
                    all.truncated.extend(part.truncated);
                    all.infos.extend(part.infos);
                }
                Ok(Err(e)) => refused = refused.or(Some(PoolError::Step(e))),
                Err(_) => refused = Some(PoolError::Died),
            }
        }
        match refused {
            Some(e) => Err(e),
            None => Ok(Results {
                frames,
                rewards: all.rewards,
                terminated: all.terminated,
                truncated: all.truncated,
                infos: all.infos,
            }),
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
    let (outbox, parts) = channel();
    let envs = block.len();
    let thread = std::thread::Builder::new()
        .name("mmrl-highway-worker".into())
        .spawn(move || {
            for command in inbox {
                let result = match command {
                    Command::Reset(seeds, mut sinks) => {
                        let mut part = Part::default();
                        for (j, (slot, seed)) in block.iter_mut().zip(seeds).enumerate() {
                            slot.reset_next = false;
                            let obs = slot.episodes.reset(seed);
                            record_reset(&mut part, &mut sinks, &layouts, j, &obs);
                        }
                        Ok(part)
                    }
                    Command::Step(actions, mut sinks) => step_block(&mut block, &actions, &mut sinks, &layouts),
                };
                if outbox.send(result).is_err() {
                    break;
                }
            }
        })
        .expect("the OS could not start a worker thread");
    Worker { commands: Some(commands), parts, thread: Some(thread), envs }
}

/// Step a worker's sub-envs under gymnasium's `NEXT_STEP` autoreset, writing their frames.
fn step_block(block: &mut [Slot], actions: &[f32], sinks: &mut [Sink], layouts: &[Layout]) -> Result<Part, StepError> {
    let mut part = Part::default();
    for (j, (slot, action)) in block.iter_mut().zip(actions.chunks(2)).enumerate() {
        if slot.reset_next {
            slot.reset_next = false;
            let obs = slot.episodes.reset(None);
            record_reset(&mut part, sinks, layouts, j, &obs);
            continue;
        }
        let t = slot.episodes.step(action)?;
        slot.reset_next = t.terminated || t.truncated;
        write_frames(sinks, layouts, j, &t.observation);
        part.rewards.push(t.reward as f64);
        part.terminated.push(t.terminated);
        part.truncated.push(t.truncated);
        part.infos.push(Some(t.info));
    }
    Ok(part)
}

fn record_reset(part: &mut Part, sinks: &mut [Sink], layouts: &[Layout], j: usize, obs: &Observation) {
    write_frames(sinks, layouts, j, obs);
    part.rewards.push(0.0);
    part.terminated.push(false);
    part.truncated.push(false);
    part.infos.push(None);
}

fn write_frames(sinks: &mut [Sink], layouts: &[Layout], j: usize, obs: &Observation) {
    for ((sink, layout), frame) in sinks.iter_mut().zip(layouts).zip(&obs.frames) {
        sink.write(j, *layout, frame);
    }
}
