//! Env plugins: `pendulum` (gymnasium's Pendulum-v1) and `synthetic` (random frames, a learnable
//! bandit reward; for smoke tests and update-step benchmarks).

pub mod dmc;
pub mod highway;
pub mod pendulum;
pub mod synthetic;
