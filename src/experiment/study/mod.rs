//! A study's matrix of runs: running it (`study_runner`, in parallel with one live display:
//! `parallel`), adopting identical runs of another study (`reuse`), Slurm scripts (`slurm`), the
//! jobs `mmrl slurm --until-decided` submitted (`slurm_jobs`) and what is left to run (`status`).

pub mod parallel;
pub mod reuse;
pub mod slurm;
pub mod slurm_jobs;
pub mod status;
pub mod study_runner;
