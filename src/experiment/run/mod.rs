//! One training run: the loop (`train`), its phases and state (`phases`), evaluation, the run
//! directory's files (metrics CSV, TensorBoard events, checkpoints, the lock, provenance), the
//! memory estimate made before a run starts, and step traces for tests.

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
