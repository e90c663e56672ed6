//! Running experiments, in four parts: `run` (one training run into its run directory),
//! `study` (a study's matrix of runs), `report` (judging a study's runs) and `pictures` (plots,
//! camera pictures, recordings).
//!
//! A run directory (`<output>/<study>/<variant>/<condition>/seed-<n>/`) holds `config.toml` (the
//! fully resolved variant), `metrics.csv` (training metrics, long format `step,metric,value`),
//! `eval.csv`, a TensorBoard event file, `summary.json` and `checkpoint/`; every file is written
//! atomically (temporary file + rename). While a trainer works in it, `lock` names its process
//! ([`run_lock`]).

pub mod pictures;
pub mod report;
pub mod run;
pub mod study;

// Every module keeps its path from before the split (`experiment::train`, `experiment::plot`,
// ...): plugin crates, tests and benches name them.
pub use pictures::{caption, plot, recording, render};
pub use run::{checkpoint, evaluate, memory, metrics, provenance, run_lock, step_trace, tensorboard, train};
pub use study::{parallel, reuse, slurm, slurm_jobs, status, study_runner};

pub use evaluate::{EvalEvent, EvalResult, evaluate, evaluate_observed};
pub use metrics::MetricsLog;
pub use train::{RunSummary, TrainOptions, resolved_config, run_dir, train};
