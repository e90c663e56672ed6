//! Feature-level fusion plugins: `concat`, `fc-concat`, `transfuser`, `efnet`, and the token /
//! attention pieces the attention fusions share.
//!
//! - [`concat`](mod@concat): `concat`, the features side by side.
//! - [`fc_concat`]: `fc-concat`, each modality's map through its own FC head, then concatenated.
//! - [`transfuser`]: `transfuser`, Transfuser-like attention between the modalities' maps.
//! - [`efnet`]: `efnet`, EFNet-like event / frame cross attention.
//! - [`tokens`]: feature maps <-> token sequences, attention blocks (a helper).
//! - [`spatial`]: the one-spatial-size check of the fusions that read maps (a helper).

pub mod concat;
pub mod efnet;
pub mod fc_concat;
pub mod spatial;
pub mod tokens;
pub mod transfuser;
