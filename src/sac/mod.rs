//! The shared Soft Actor-Critic loop's agent: one update function for every fusion method.
//!
//! - [`actor`]: the tanh-Gaussian policy head.
//! - [`aux`]: DeepMDP-style transition and reward models.
//! - [`agent`]: networks, acting, [`Agent::update`] in the order of the algorithm.

pub mod actor;
pub mod agent;
pub mod aux;

pub use agent::{Agent, AgentState, ENCODER_OPTIMIZER_SUFFIX, RngState, TdTerms, UpdateMetrics};
