//! One training run: the loop (`train`), its phases and state (`phases`), evaluation, the run
//! directory's files (metrics CSV, TensorBoard events, checkpoints, the lock, provenance), the
//! memory estimate made before a run starts, and step traces for tests.
//!
//! Files: [`train`] (the loop, about 30 lines: act, collect, update, evaluate, checkpoint,
//! progress), [`phases`] (`Run`: the run's state, each phase a method), [`evaluate`]
//! (deterministic evaluation, late collisions, the random policy), [`metrics`] (long CSV),
//! [`tensorboard`] (event files), [`checkpoint`] (save / load / exact resume, SHA-256 of every
//! file), [`run_lock`] (one trainer per run directory), [`provenance`] (what every summary.json
//! records), [`memory`] (the memory estimate checked before a run), [`step_trace`] (`eval
//! --trace`).

pub mod checkpoint;
pub mod evaluate;
pub mod memory;
pub mod metrics;
pub mod phases;
pub mod provenance;
pub mod run_lock;
pub mod step_trace;
pub mod tensorboard;
pub mod train;

pub use phases::{Run, Started};
