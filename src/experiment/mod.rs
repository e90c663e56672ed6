//! Running experiments: one training run into its run directory, evaluation, metrics files.
//!
//! A run directory (`<output>/<study>/<variant>/<condition>/seed-<n>/`) holds `config.toml` (the
//! fully resolved variant), `metrics.csv` (training metrics, long format `step,metric,value`),
//! `eval.csv`, a TensorBoard event file, `summary.json` and `checkpoint/`; every file is written
//! atomically (temporary file + rename). While a trainer works in it, `lock` names its process
//! ([`run_lock`]).

pub mod caption;
pub mod checkpoint;
pub mod evaluate;
pub mod memory;
pub mod metrics;
pub mod parallel;
pub mod plot;
pub mod provenance;
pub mod recording;
pub mod render;
pub mod report;
pub mod reuse;
pub mod run;
pub mod run_lock;
pub mod slurm;
pub mod status;
pub mod step_trace;
pub mod study_runner;
pub mod tensorboard;
pub mod train;

pub use evaluate::{EvalEvent, EvalResult, evaluate, evaluate_observed};
pub use metrics::MetricsLog;
pub use train::{RunSummary, TrainOptions, resolved_config, run_dir, train};
