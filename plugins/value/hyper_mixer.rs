//! The re-fusion hypernetwork H (QMIX-style), conditioned on s = f^g.
//!
//! x = [Q_g, Q_LVE] `[B, 1, 2]`; W1 = reshape(MLP(s): G -> 64 -> ReLU -> 2 * 32, to 2 x 32);
//! b1 = Linear(G -> 32)(s); h = ELU(x W1 + b1); w2 = MLP(s): G -> 64 -> ReLU -> 32;
//! V(s): G -> 32 -> ReLU -> 1; Q_HAVE = h . w2 + V(s). With `monotonic`, W1 and w2 are taken in
//! absolute value, so Q_HAVE is non-decreasing in each input (ELU is increasing).

use crate::engine::{InitRng, Mlp, MlpConfig, linear};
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
    /// Mixes `inputs` values (2 for HAVE) conditioned on f^g of width `global`.
    pub fn new(
        global: usize,
        inputs: usize,
        (embed, hidden): (usize, usize),
        monotonic: bool,
        rng: &InitRng,
        device: &Device,
    ) -> Self {
        Self {
            w1: MlpConfig::new(global, &[hidden], inputs * embed).init(&mut rng.fork("w1"), device),
            b1: linear(global, embed, &mut rng.fork("b1"), device),
            w2: MlpConfig::new(global, &[hidden], embed).init(&mut rng.fork("w2"), device),
            value: MlpConfig::new(global, &[embed], 1).init(&mut rng.fork("v"), device),
            inputs,
            embed,
            monotonic,
        }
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
