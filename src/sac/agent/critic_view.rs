//! What the critic makes of one state and action, for diagnostics (`mmrl eval --trace`): the
//! final value, each branch's value and each mixing weight, where training logs only batch means.

use super::Agent;
use crate::plugin::ValueInput;
use crate::replay::FrameStacker;
use burn::tensor::{Tensor, TensorData};
use std::collections::BTreeMap;

/// Read the first entry of a `[1, 1]` tensor.
fn first(t: Tensor<2>) -> f64 {
    f64::from(t.into_data().try_to_vec::<f32>().expect("f32")[0])
}

impl Agent {
    /// The online critic on the current stacks and `action` (in `[-1, 1]^|A|`, as [`Agent::act`]
    /// returns it), one sample: `q` (min over the twins of the final value), `q_<branch>` (each
    /// branch's first twin: `global`, the modality names, `lve`, ...) and `weight_<name>` (each
    /// mixing weight, e.g. `weight_rgb`). Sorted by name; no gradient, no state changes.
    pub fn critic_view(&self, stacker: &FrameStacker, action: &[f32]) -> BTreeMap<String, f64> {
        let raw: Vec<Vec<f32>> = (0..self.specs.len()).map(|i| stacker.stacked(i)).collect();
        let encoded = self.encode(&self.observations(raw, 1));
        let action = Tensor::from_data(TensorData::new(action.to_vec(), [1, action.len()]), &self.device);
        let out = self.value.estimate(&ValueInput { global: encoded.global, locals: encoded.latents, action });
        let mut view = BTreeMap::from([("q".to_string(), first(out.q1.min_pair(out.q2)))]);
        for b in out.branches {
            view.insert(format!("q_{}", b.name), first(b.q1));
        }
        for (name, w) in out.weights {
            view.insert(format!("weight_{name}"), first(w));
        }
        view
    }
}
