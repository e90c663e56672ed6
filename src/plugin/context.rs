//! What every `build` receives besides the specs.

use crate::engine::{AdamSettings, InitRng};
use burn::tensor::Device;

/// The device, the seeded initialiser and the optimiser settings for the networks being built.
#[derive(Clone, Debug)]
pub struct BuildContext {
    /// Where tensors live (with autodiff).
    pub device: Device,
    /// Seeded parameter initialiser; fork it per part.
    pub rng: InitRng,
    /// Adam hyper-parameters for each network's own optimiser.
    pub adam: AdamSettings,
}

impl BuildContext {
    /// A context on the CPU with default Adam, seeded by `seed`.
    pub fn cpu(seed: u64) -> Self {
        Self { device: crate::engine::device::cpu(), rng: InitRng::new(seed), adam: AdamSettings::default() }
    }

    /// The same device and settings with an initialiser forked for `label`.
    pub fn fork(&self, label: &str) -> Self {
        Self { device: self.device.clone(), rng: self.rng.fork(label), adam: self.adam }
    }
}
