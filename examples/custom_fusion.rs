//! Writing a fusion plugin outside the mmrl crate.
//!
//! A plugin is three things: a config struct implementing `FusionConfig` under a typetag name, a
//! burn module implementing `FusionModule`, and a `PluginInfo` submitted to the registry. This
//! example defines `gated-concat` (f^g = [sigmoid(g_1) f^{M_1}, ..., sigmoid(g_d) f^{M_d}] with one
//! learnable gate per modality), runs mmrl's compliance suite on it and validates a study that
//! uses it from TOML.
//!
//! A plugin crate used by another binary must be linked: that binary needs `use my_plugins as _;`
//! or its registrations silently vanish.
//!
//! Run: `cargo run --release --example custom_fusion`

use burn::module::{Module, Param, ParamId};
use burn::tensor::{Tensor, activation::sigmoid};
use mmrl::engine::Net;
use mmrl::plugin::registry::{PluginInfo, PluginKind, find};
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
}

inventory::submit! {
    PluginInfo {
        kind: PluginKind::Fusion,
        name: "gated-concat",
        summary: "concatenation of per-modality latents, each scaled by a learnable sigmoid gate",
        example: "kind = \"gated-concat\"\ninitial_logit = 0.0\n",
    }
}

const STUDY: &str = r#"
[study]
name = "gated"
seeds = 1

[env]
kind = "synthetic"

[[modality]]
kind = "rgb"
height = 64
width = 64

[[modality]]
kind = "depth"
height = 64
width = 64

[fusion]
kind = "gated-concat"
initial_logit = 1.0
"#;

fn main() {
    let info = find("gated-concat").into_iter().next().expect("registered through inventory");
    match mmrl::plugin::compliance::check(info) {
        Ok(()) => println!("compliance: `gated-concat` passes"),
        Err(e) => {
            eprintln!("compliance: `gated-concat` fails: {e}");
            std::process::exit(1);
        }
    }
    let study = mmrl::config::parse_study(std::path::Path::new("gated.toml"), STUDY).unwrap_or_else(|e| {
        eprintln!("{e}");
        std::process::exit(1);
    });
    let v = &study.variants[0];
    println!(
        "study `{}`: fusion {} gives f^g of width {}",
        study.settings.name,
        v.config.fusion.typetag_name(),
        v.global_dim
    );
}
