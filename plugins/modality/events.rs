//! `events`: an event camera (DVS). `representation = "voxel"` (default): a voxel grid of `bins`
//! temporal bins per frame (5 in the paper, so 15 channels for a 3-stack); `"polarity"`: a
//! 2-channel frame counting positive (channel 0) and negative (channel 1) events. The env does
//! the binning (it reads the representation from the spec's options). Preprocessing standardises with the mean and standard
//! deviation of the batch's non-zero entries; zeros (no event) stay zero (the paper's code).
//!
//! Shapes: `[B, bins * stack, H, W] -> [B, bins * stack, H, W]`.

pub use crate::plugin::sensor_config::{EventRepresentation, EventsConfig};
use crate::plugin::{InvalidConfig, Modality, ModalityConfig, ModalitySpec, PluginInfo, PluginKind};
use burn::tensor::Tensor;

/// Masked standardisation: `(x - mean) / std` over the non-zero entries, zeros kept.
/// Any shape; a batch without events comes back all zero.
pub fn standardise_nonzero(x: Tensor<4>) -> Tensor<4> {
    let mask = x.clone().abs().greater_elem(0.0).float();
    let count = mask.clone().sum().clamp_min(1.0);
    let mean = x.clone().sum().div(count.clone());
    let centred = (x - mean.unsqueeze()) * mask.clone();
    let var = centred.clone().powi_scalar(2).sum().div(count);
    let std = var.sqrt().clamp_min(1e-6);
    centred.div(std.unsqueeze()) * mask
}

/// The runtime `events` modality.
pub struct Events(ModalitySpec);

impl Modality for Events {
    fn spec(&self) -> &ModalitySpec {
        &self.0
    }
    fn preprocess(&self, batch: Tensor<4>) -> Tensor<4> {
        standardise_nonzero(batch)
    }
}

#[typetag::serde(name = "events")]
impl ModalityConfig for EventsConfig {
    fn validate(&self) -> Result<(), InvalidConfig> {
        EventsConfig::validate(self)
    }
    fn spec(&self) -> ModalitySpec {
        EventsConfig::spec(self)
    }
    fn build(&self, spec: &ModalitySpec) -> Box<dyn Modality> {
        Box::new(Events(spec.clone()))
    }
}

inventory::submit! {
    PluginInfo {
        kind: PluginKind::Modality,
        name: "events",
        summary: "event camera: voxel grid (bins per frame) or polarity frame, standardised over non-zero entries",
        example: "kind = \"events\"\nname = \"events\"\nheight = 128\nwidth = 128\nstack = 3\nbins = 5\nrepresentation = \"voxel\"\ntime_normalisation = \"span\"\n",
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::TensorData;

    #[test]
    fn standardises_nonzero_entries_and_keeps_zeros() {
        let device = crate::engine::device::cpu();
        let x = Tensor::<4>::from_data(TensorData::new(vec![0.0f32, 1.0, 0.0, 3.0], [1, 1, 2, 2]), &device);
        let y = standardise_nonzero(x).into_data().try_to_vec::<f32>().unwrap();
        // Non-zero entries 1 and 3: mean 2, population std 1.
        assert_eq!(y[0], 0.0);
        assert_eq!(y[2], 0.0);
        assert!((y[1] + 1.0).abs() < 1e-5 && (y[3] - 1.0).abs() < 1e-5, "{y:?}");
        let empty = standardise_nonzero(Tensor::<4>::zeros([1, 2, 2, 2], &device));
        assert!(empty.into_data().try_to_vec::<f32>().unwrap().iter().all(|&v| v == 0.0));
    }
}
