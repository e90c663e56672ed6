//! A twin pair of Q heads, each `Linear(feat + |A| -> 256) -> ReLU -> Linear(256 -> 256) -> ReLU
//! -> Linear(256 -> 1)` (the paper's head), used by every value plugin.

use crate::engine::{InitRng, Mlp, MlpConfig};
use burn::module::Module;
use burn::tensor::{Device, Tensor};

/// Two independent Q heads on the same input.
#[derive(Module, Debug)]
pub struct TwinQ {
    q1: Mlp,
    q2: Mlp,
}

impl TwinQ {
    /// Heads reading `features + action` values through `hidden` layers.
    pub fn new(features: usize, action: usize, hidden: &[usize], rng: &mut InitRng, device: &Device) -> Self {
        let cfg = MlpConfig::new(features + action, hidden, 1);
        Self { q1: cfg.init(&mut rng.fork("q1"), device), q2: cfg.init(&mut rng.fork("q2"), device) }
    }

    /// `features [B, F]`, `action [B, |A|]` -> `(q1 [B, 1], q2 [B, 1])`.
    pub fn forward(&self, features: Tensor<2>, action: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
        let x = Tensor::cat(vec![features, action], 1);
        (self.q1.forward(x.clone()), self.q2.forward(x))
    }
}
