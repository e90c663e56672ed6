//! A study's matrix of runs: running it (`study_runner`, in parallel with one live display:
//! `parallel`), adopting identical runs of another study (`reuse`), Slurm scripts (`slurm`) and
//! what is left to run (`status`).

pub mod parallel;
pub mod reuse;
pub mod slurm;
pub mod status;
pub mod study_runner;
