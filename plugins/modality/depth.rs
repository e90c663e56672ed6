//! `depth`: metric depth maps (1 channel per frame, metres, as the env's depth camera measures
//! them), encoded for the network either as CARLA's logarithmic grey (default) or linearly.
//!
//! - `encoding = "log"`: `clamp(1 + ln(metres / 1000) / 5.70378, 0, 1)`, which maps 3.33 m .. 1000 m
//!   to 0 .. 1 (CARLA's `LogarithmicDepth` converter).
//! - `encoding = "linear"`: `clamp(metres / max_range, 0, 1)`.
//!
//! Replay keeps metres at 1/64 m resolution up to 1024 m (`FrameStorage::U16`).
//!
//! Shapes: `[B, stack, H, W]` in metres -> `[B, stack, H, W]` in [0, 1].

pub use crate::plugin::sensor_config::{DepthConfig, DepthEncoding};
use crate::plugin::sensors::LOG_DEPTH_SCALE;
use crate::plugin::{InvalidConfig, Modality, ModalityConfig, ModalitySpec, PluginInfo, PluginKind};
use burn::tensor::Tensor;

/// The runtime `depth` modality.
pub struct Depth {
    spec: ModalitySpec,
    encoding: DepthEncoding,
    max_range: f32,
}

impl Modality for Depth {
    fn spec(&self) -> &ModalitySpec {
        &self.spec
    }
    fn preprocess(&self, batch: Tensor<4>) -> Tensor<4> {
        match self.encoding {
            DepthEncoding::Linear => batch.div_scalar(self.max_range).clamp(0.0, 1.0),
            DepthEncoding::Log => {
                (batch.clamp_min(1e-6).div_scalar(1000.0).log().div_scalar(LOG_DEPTH_SCALE) + 1.0).clamp(0.0, 1.0)
            }
        }
    }
}

#[typetag::serde(name = "depth")]
impl ModalityConfig for DepthConfig {
    fn validate(&self) -> Result<(), InvalidConfig> {
        DepthConfig::validate(self)
    }
    fn spec(&self) -> ModalitySpec {
        DepthConfig::spec(self)
    }
    fn build(&self, spec: &ModalitySpec) -> Box<dyn Modality> {
        Box::new(Depth { spec: spec.clone(), encoding: self.encoding, max_range: self.max_range })
    }
}

inventory::submit! {
    PluginInfo {
        kind: PluginKind::Modality,
        name: "depth",
        summary: "metric depth camera (1 channel per frame), CARLA's log encoding or linear to max_range",
        example: "kind = \"depth\"\nname = \"depth\"\nheight = 128\nwidth = 128\nstack = 3\nencoding = \"log\"\nmax_range = 100.0\n",
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plugin::sensors::log_depth;
    use burn::tensor::TensorData;

    #[test]
    fn log_encoding_matches_carla_on_both_ends() {
        assert!(log_depth(1000.0).abs() - 1.0 < 1e-6);
        assert!(log_depth(1000.0 / LOG_DEPTH_SCALE.exp()) < 1e-5);
        let device = crate::engine::device::cpu();
        let m = DepthConfig {
            name: "depth".into(),
            height: 8,
            width: 8,
            stack: 1,
            encoding: DepthEncoding::Log,
            max_range: 100.0,
        };
        let d = m.build(&m.spec());
        let x = Tensor::<4>::from_data(TensorData::new(vec![1.0f32, 10.0, 100.0, 1000.0], [1, 1, 2, 2]), &device);
        let y = d.preprocess(x).into_data().try_to_vec::<f32>().unwrap();
        for (v, m) in y.iter().zip([1.0f32, 10.0, 100.0, 1000.0]) {
            assert!((v - log_depth(m)).abs() < 1e-5, "{v} vs {}", log_depth(m));
        }
    }
}
