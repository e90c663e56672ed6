//! Feature-level fusion plugins: `concat`, `fc-concat`, `transfuser`, `efnet`, and the token /
//! attention pieces the attention fusions share.

pub mod concat;
pub mod efnet;
pub mod fc_concat;
pub mod spatial;
pub mod tokens;
pub mod transfuser;
