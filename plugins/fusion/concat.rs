//! `concat`: f^g = [f^{M_1}, ..., f^{M_d}], the concatenation of the per-modality latents (the
//! released code's global state). No parameters.
//!
//! Shapes: latents `[B, L_i]` -> `[B, sum_i L_i]`; maps are not read.

use crate::engine::Net;
use crate::plugin::{
    BuildContext, EncodedSpec, Fusion, FusionConfig, FusionModule, InvalidConfig, PluginInfo, PluginKind,
};
use burn::module::Module;
use burn::tensor::Tensor;
use serde::{Deserialize, Serialize};

/// Config of the `concat` fusion (no settings).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConcatConfig {}

/// The `concat` fusion's (parameter-free) module.
#[derive(Module, Debug)]
pub struct Concat {
    #[module(skip)]
    modalities: usize,
}

impl FusionModule for Concat {
    fn fuse(&self, _maps: &[Tensor<4>], latents: &[Tensor<2>]) -> Tensor<2> {
        assert_eq!(latents.len(), self.modalities, "concat: one latent per modality");
        Tensor::cat(latents.to_vec(), 1)
    }
}

fn check(inputs: &[EncodedSpec]) -> Result<(), InvalidConfig> {
    if inputs.is_empty() {
        return Err(InvalidConfig::new("", "needs at least one modality"));
    }
    Ok(())
}

#[typetag::serde(name = "concat")]
impl FusionConfig for ConcatConfig {
    fn output_dim(&self, inputs: &[EncodedSpec]) -> Result<usize, InvalidConfig> {
        check(inputs)?;
        Ok(inputs.iter().map(|s| s.latent).sum())
    }

    fn build(&self, inputs: &[EncodedSpec], ctx: &BuildContext) -> Result<Box<dyn Fusion>, InvalidConfig> {
        check(inputs)?;
        Ok(Box::new(Net::new(Concat { modalities: inputs.len() }, ctx.adam)))
    }

    fn parameter_count(&self, _inputs: &[EncodedSpec]) -> Option<u64> {
        Some(0)
    }
}

inventory::submit! {
    PluginInfo {
        kind: PluginKind::Fusion,
        name: "concat",
        summary: "f^g = concatenation of the per-modality latents (the released code's GVE input)",
        example: "kind = \"concat\"\n",
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::TensorData;

    #[test]
    fn concatenates_in_modality_order() {
        let ctx = BuildContext::cpu(0);
        let specs = crate::plugin::compliance::test_encoded(2);
        let f = ConcatConfig {}.build(&specs, &ctx).unwrap();
        let a = Tensor::<2>::from_data(TensorData::new(vec![1.0f32, 2.0], [1, 2]), &ctx.device);
        let b = Tensor::<2>::from_data(TensorData::new(vec![3.0f32], [1, 1]), &ctx.device);
        let g = f.fuse(&[], &[a, b]).into_data().try_to_vec::<f32>().unwrap();
        assert_eq!(g, vec![1.0, 2.0, 3.0]);
    }
}
