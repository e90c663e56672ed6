//! The plugins a study file may leave out, picked by their registered names: the config layer
//! names no plugin type, so a default is whatever plugin is registered under that name.

use serde::de::DeserializeOwned;

/// `[fusion]` when a study has none: concatenation of the latents (the released code's GVE input).
pub const FUSION: &str = "concat";
/// `[value]` when a study has none: global value estimation.
pub const VALUE: &str = "gve";
/// The encoder of an image modality when a study names none: the paper's 4-conv encoder.
pub const IMAGE_ENCODER: &str = "conv4";
/// The encoder of a vector modality when a study names none.
pub const VECTOR_ENCODER: &str = "mlp";

/// The registered plugin `name` with its defaults, as `Box<dyn KindConfig>`.
///
/// # Panics
/// If no plugin of that kind is registered under `name` (a build without the built-in plugins;
/// `tests/compliance.rs` registers them all).
pub fn plugin<T: ?Sized>(name: &str) -> Box<T>
where
    Box<T>: DeserializeOwned,
{
    toml::from_str(&format!("kind = \"{name}\""))
        .unwrap_or_else(|e| panic!("the default plugin `{name}` is not registered: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plugin::{EncoderConfig, FusionConfig, ValueConfig};

    #[test]
    fn every_default_is_registered_under_its_name() {
        assert_eq!(plugin::<dyn FusionConfig>(FUSION).typetag_name(), FUSION);
        assert_eq!(plugin::<dyn ValueConfig>(VALUE).typetag_name(), VALUE);
        assert_eq!(plugin::<dyn EncoderConfig>(IMAGE_ENCODER).typetag_name(), IMAGE_ENCODER);
        assert_eq!(plugin::<dyn EncoderConfig>(VECTOR_ENCODER).typetag_name(), VECTOR_ENCODER);
    }
}
