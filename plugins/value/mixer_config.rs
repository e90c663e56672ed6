//! Config pieces the mixing value plugins share.

use super::lve_mixer::MixerSizes;
use crate::engine::LinearInit;
use crate::plugin::error::width;
use crate::plugin::{InvalidConfig, ValueSpec};
use serde::{Deserialize, Serialize};

/// `mixer = { embed = 32, hidden = 64, init = "pytorch" }`: attention (or hypernetwork) widths and
/// how their layers start.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MixerConfig {
    /// Query / key width (attention) or mixing width (hypernetwork); also the state-bias hidden width.
    pub embed: usize,
    /// Hidden width of the query / hyper-weight MLPs.
    pub hidden: usize,
    /// Layer initialisation: `pytorch` (default; the released code leaves the mixers and H at
    /// `nn.Linear`'s default) or `orthogonal` (SAC-AE's `weight_init`, mmrl's earlier default).
    pub init: LinearInit,
}

impl Default for MixerConfig {
    fn default() -> Self {
        Self { embed: 32, hidden: 64, init: LinearInit::Pytorch }
    }
}

impl MixerConfig {
    /// Check both widths; `field` is the table's name (`mixer`, `hyper`).
    pub fn validate(&self, field: &str) -> Result<(), InvalidConfig> {
        width(&format!("{field}.embed"), self.embed)?;
        width(&format!("{field}.hidden"), self.hidden)
    }

    /// The attention mixer's sizes.
    pub fn attention(&self) -> MixerSizes {
        MixerSizes { embed: self.embed, query_hidden: self.hidden, bias_hidden: self.embed, init: self.init }
    }
}

/// Local critics share one key projection, so every latent must have the same width.
pub fn shared_latent_width(spec: &ValueSpec) -> Result<usize, InvalidConfig> {
    let Some((_, first)) = spec.locals.first() else {
        return Err(InvalidConfig::new("", "needs at least one modality"));
    };
    if let Some((name, w)) = spec.locals.iter().find(|(_, w)| w != first) {
        return Err(InvalidConfig::new(
            "",
            format!(
                "local critics share one key projection, so every latent needs the same width; \
                 `{}` has {first} and `{name}` has {w}",
                spec.locals[0].0
            ),
        ));
    }
    Ok(*first)
}
