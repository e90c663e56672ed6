//! Twin Q heads: each `Linear(feat + |A| -> 256) -> ReLU -> Linear(256 -> 256) -> ReLU ->
//! Linear(256 -> 1)` (the paper's head), a pair per critic; and one pair per modality.

use crate::engine::{InitRng, Mlp, MlpConfig};
use crate::plugin::error::width;
use crate::plugin::{InvalidConfig, parameters};
use burn::module::Module;
use burn::tensor::{Device, Tensor};

/// The paper's Q-head hidden widths.
pub fn default_hidden() -> Vec<usize> {
    vec![256, 256]
}

/// Check a list of hidden widths named `field`.
pub fn check_hidden(field: &str, hidden: &[usize]) -> Result<(), InvalidConfig> {
    for (i, &h) in hidden.iter().enumerate() {
        width(&format!("{field}[{i}]"), h)?;
    }
    Ok(())
}

/// One twin pair's values: `(q1 [B, 1], q2 [B, 1])`.
pub type Twin = (Tensor<2>, Tensor<2>);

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

    /// The parameters of one [`TwinQ::new`]`(features, action, hidden)`: two MLPs.
    pub fn parameter_count(features: usize, action: usize, hidden: &[usize]) -> u64 {
        parameters::mlp(features.saturating_add(action), hidden, 1).saturating_mul(2)
    }

    /// `features [B, F]`, `action [B, |A|]` -> `(q1 [B, 1], q2 [B, 1])`.
    pub fn forward(&self, features: Tensor<2>, action: Tensor<2>) -> Twin {
        let x = Tensor::cat(vec![features, action], 1);
        (self.q1.forward(x.clone()), self.q2.forward(x))
    }
}

/// One twin pair per modality, on (f^{M_i}, a).
#[derive(Module, Debug)]
pub struct LocalHeads {
    heads: Vec<TwinQ>,
}

impl LocalHeads {
    /// Heads for latents of the given widths.
    pub fn new(latents: &[usize], action: usize, hidden: &[usize], rng: &InitRng, device: &Device) -> Self {
        let heads = latents
            .iter()
            .enumerate()
            .map(|(i, &l)| TwinQ::new(l, action, hidden, &mut rng.fork(&format!("local{i}")), device))
            .collect();
        Self { heads }
    }

    /// The parameters of one [`LocalHeads::new`]`(latents, action, hidden)`.
    pub fn parameter_count(latents: &[usize], action: usize, hidden: &[usize]) -> u64 {
        parameters::total(latents.iter().map(|&l| TwinQ::parameter_count(l, action, hidden)))
    }

    /// `latents[i] [B, L_i]`, `action [B, |A|]` -> one twin per modality.
    pub fn forward(&self, latents: &[Tensor<2>], action: &Tensor<2>) -> Vec<Twin> {
        assert_eq!(latents.len(), self.heads.len(), "one latent per modality");
        self.heads.iter().zip(latents).map(|(h, z)| h.forward(z.clone(), action.clone())).collect()
    }
}
