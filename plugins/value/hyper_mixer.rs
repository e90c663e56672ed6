//! The re-fusion hypernetwork H (QMIX-style), conditioned on s = f^g.
//!
//! x = [Q_g, Q_LVE] `[B, 1, 2]`; W1 = reshape(MLP(s): G -> 64 -> ReLU -> 2 * 32, to 2 x 32);
//! b1 = Linear(G -> 32)(s); h = ELU(x W1 + b1); w2 = MLP(s): G -> 64 -> ReLU -> 32;
//! V(s): G -> 32 -> ReLU -> 1; Q_HAVE = h . w2 + V(s). With `monotonic`, W1 and w2 are taken in
//! absolute value, so Q_HAVE is non-decreasing in each input (ELU is increasing).

use super::mixer_config::MixerConfig;
use crate::engine::{InitRng, Mlp, MlpConfig, linear_with};
use crate::plugin::parameters;
use burn::module::Module;
use burn::nn::Linear;
use burn::tensor::{Device, Tensor, activation::elu};

/// The hypernetwork's parameters.
#[derive(Module, Debug)]
pub struct HyperMixer {
    w1: Mlp,
    b1: Linear,
    w2: Mlp,
    value: Mlp,
    #[module(skip)]
    inputs: usize,
    #[module(skip)]
    embed: usize,
    #[module(skip)]
    monotonic: bool,
}

impl HyperMixer {
    /// Mixes `inputs` values (2 for HAVE) conditioned on f^g of width `global`, with the widths
    /// and layer initialisation of `sizes`.
    pub fn new(
        global: usize,
        inputs: usize,
        sizes: &MixerConfig,
        monotonic: bool,
        rng: &InitRng,
        device: &Device,
    ) -> Self {
        let (embed, hidden, init) = (sizes.embed, sizes.hidden, sizes.init);
        let mlp = |output: usize, hidden: usize, label: &str| {
            MlpConfig::new(global, &[hidden], output).with_init(init).init(&mut rng.fork(label), device)
        };
        Self {
            w1: mlp(inputs * embed, hidden, "w1"),
            b1: linear_with(init, global, embed, &mut rng.fork("b1"), device),
            w2: mlp(embed, hidden, "w2"),
            value: mlp(1, embed, "v"),
            inputs,
            embed,
            monotonic,
        }
    }

    /// The parameters of one [`HyperMixer::new`]`(global, inputs, sizes, _)`.
    pub fn parameter_count(global: usize, inputs: usize, sizes: &MixerConfig) -> u64 {
        let (embed, hidden) = (sizes.embed, sizes.hidden);
        parameters::total([
            parameters::mlp(global, &[hidden], inputs.saturating_mul(embed)),
            parameters::linear(global, embed),
            parameters::mlp(global, &[hidden], embed),
            parameters::mlp(global, &[embed], 1),
        ])
    }

    /// `global [B, G]`, `values [B, inputs]` -> `[B, 1]`.
    pub fn mix(&self, global: Tensor<2>, values: Tensor<2>) -> Tensor<2> {
        let b = values.dims()[0];
        let mut w1 = self.w1.forward(global.clone()).reshape([b, self.inputs, self.embed]);
        let mut w2 = self.w2.forward(global.clone()).reshape([b, self.embed, 1]);
        if self.monotonic {
            w1 = w1.abs();
            w2 = w2.abs();
        }
        let b1 = self.b1.forward(global.clone()).reshape([b, 1, self.embed]);
        let h = elu(values.reshape([b, 1, self.inputs]).matmul(w1) + b1, 1.0);
        h.matmul(w2).reshape([b, 1]) + self.value.forward(global)
    }
}
