//! Env plugins: `pendulum` (gymnasium's Pendulum-v1) and `synthetic` (random frames, a learnable
//! bandit reward; for smoke tests and update-step benchmarks), with the two simulators that are
//! crates of their own re-exported under their old paths.

/// DeepMind Control on MuJoCo (the `mmrl-dmc` crate, which builds on the env API alone; its
/// physics behind the `mujoco` feature).
pub use mmrl_dmc as dmc;
/// The driving simulator (the `mmrl-highway` crate, which builds on the env API alone).
pub use mmrl_highway as highway;
pub mod pendulum;
pub mod synthetic;
