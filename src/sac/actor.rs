//! The policy head: f^g -> trunk 256-256 -> (mean, log_std) -> tanh-squashed Gaussian.

use crate::engine::{InitRng, Mlp, MlpConfig};
use burn::module::{Module, Param, ParamId};
use burn::tensor::{Device, Tensor};

/// The policy trunk and its log-std range.
#[derive(Module, Debug)]
pub struct PolicyHead {
    trunk: Mlp,
    #[module(skip)]
    action_dim: usize,
    #[module(skip)]
    log_std_range: (f64, f64),
}

/// A squashed sample and its log-probability.
#[derive(Clone, Debug)]
pub struct PolicySample {
    /// tanh(mu + std * noise), `[B, |A|]` in (-1, 1).
    pub action: Tensor<2>,
    /// log pi(action | s), `[B, 1]`, with the tanh correction.
    pub log_prob: Tensor<2>,
    /// tanh(mu), the deterministic action, `[B, |A|]`.
    pub mean_action: Tensor<2>,
}

impl PolicyHead {
    /// A head reading f^g of width `global` through `hidden` layers.
    pub fn new(
        global: usize,
        hidden: &[usize],
        action_dim: usize,
        range: (f64, f64),
        rng: &mut InitRng,
        device: &Device,
    ) -> Self {
        Self {
            trunk: MlpConfig::new(global, hidden, 2 * action_dim).init(rng, device),
            action_dim,
            log_std_range: range,
        }
    }

    /// `f^g [B, G]` and standard-normal `noise [B, |A|]` -> a sample. log_std is squashed by tanh
    /// into `[min, max]`.
    pub fn sample(&self, global: Tensor<2>, noise: Tensor<2>) -> PolicySample {
        let out = self.trunk.forward(global);
        let [b, _] = out.dims();
        let a = self.action_dim;
        let mu = out.clone().slice([0..b, 0..a]);
        let (lo, hi) = self.log_std_range;
        let log_std = out.slice([0..b, a..2 * a]).tanh().add_scalar(1.0).mul_scalar(0.5 * (hi - lo)).add_scalar(lo);
        let pre = mu.clone() + log_std.clone().exp() * noise.clone();
        let gauss = (noise.powi_scalar(2).mul_scalar(-0.5) - log_std)
            .sum_dim(1)
            .sub_scalar(0.5 * (2.0 * std::f64::consts::PI).ln() * a as f64);
        let action = pre.tanh();
        let correction =
            (action.clone().powi_scalar(2).neg().add_scalar(1.0).clamp_min(0.0).add_scalar(1e-6)).log().sum_dim(1);
        PolicySample { action, log_prob: gauss - correction, mean_action: mu.tanh() }
    }
}

/// log alpha, the temperature's logarithm.
#[derive(Module, Debug)]
pub struct LogAlpha {
    value: Param<Tensor<1>>,
}

impl LogAlpha {
    /// log alpha = ln(`initial`).
    pub fn new(initial: f64, device: &Device) -> Self {
        Self { value: Param::initialized(ParamId::new(), Tensor::full([1], initial.ln(), device).require_grad()) }
    }

    /// log alpha, `[1]`.
    pub fn value(&self) -> Tensor<1> {
        self.value.val()
    }
}
