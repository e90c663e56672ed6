//! Env plugins: `pendulum` (gymnasium's Pendulum-v1) and `synthetic` (random frames, a learnable
//! bandit reward; for smoke tests and update-step benchmarks).

pub mod dmc;
/// The driving simulator (the `mmrl-highway` crate, which builds on the env API alone).
pub use mmrl_highway as highway;
pub mod pendulum;
pub mod synthetic;
