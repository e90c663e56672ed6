//! `gated-concat`: a fusion plugin as a plugin crate would define it.
//!
//! A plugin is three things: a config struct implementing `FusionConfig` under a typetag name, a
//! burn module implementing `FusionModule`, and a `PluginInfo` submitted to the registry. Here
//! f^g = [sigmoid(g_1) f^{M_1}, ..., sigmoid(g_d) f^{M_d}] with one learnable gate per modality.

use burn::module::{Module, Param, ParamId};
use burn::tensor::{Tensor, activation::sigmoid};
use mmrl::engine::Net;
use mmrl::plugin::registry::{PluginInfo, PluginKind};
use mmrl::plugin::{BuildContext, EncodedSpec, Fusion, FusionConfig, FusionModule, InvalidConfig};
use serde::{Deserialize, Serialize};

/// Config of `gated-concat`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GatedConcatConfig {
    /// Initial gate logit of every modality.
    #[serde(default)]
    pub initial_logit: f32,
}

/// The module: one gate logit per modality.
#[derive(Module, Debug)]
pub struct GatedConcat {
    gates: Param<Tensor<1>>,
}

impl FusionModule for GatedConcat {
    /// latents `[B, L_i]` -> `[B, sum L_i]`.
    fn fuse(&self, _maps: &[Tensor<4>], latents: &[Tensor<2>]) -> Tensor<2> {
        let gates = sigmoid(self.gates.val());
        let parts = latents
            .iter()
            .enumerate()
            .map(|(i, z)| z.clone() * gates.clone().slice(i..i + 1).unsqueeze::<2>())
            .collect();
        Tensor::cat(parts, 1)
    }
}

#[typetag::serde(name = "gated-concat")]
impl FusionConfig for GatedConcatConfig {
    fn output_dim(&self, inputs: &[EncodedSpec]) -> Result<usize, InvalidConfig> {
        if !self.initial_logit.is_finite() {
            return Err(InvalidConfig::new("initial_logit", "must be finite"));
        }
        Ok(inputs.iter().map(|s| s.latent).sum())
    }

    fn build(&self, inputs: &[EncodedSpec], ctx: &BuildContext) -> Result<Box<dyn Fusion>, InvalidConfig> {
        self.output_dim(inputs)?;
        let gates = Tensor::<1>::full([inputs.len()], self.initial_logit, &ctx.device).require_grad();
        Ok(Box::new(Net::new(GatedConcat { gates: Param::initialized(ParamId::new(), gates) }, ctx.adam)))
    }

    /// One gate per modality (optional: without it the memory estimate says it left this
    /// fusion out; `mmrl::plugin::parameters` counts the standard layers).
    fn parameter_count(&self, inputs: &[EncodedSpec]) -> Option<u64> {
        Some(inputs.len() as u64)
    }
}

inventory::submit! {
    PluginInfo {
        kind: PluginKind::Fusion,
        name: "gated-concat",
        summary: "concatenation of per-modality latents, each scaled by a learnable sigmoid gate",
        example: "kind = \"gated-concat\"\ninitial_logit = 0.0\n",
    }
}
