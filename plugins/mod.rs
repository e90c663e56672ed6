//! The built-in plugins. They use exactly the public plugin API that an out-of-tree crate uses;
//! each lives in one file under its kind's folder and registers itself with `inventory`.
//!
//! - [`encoder`]: `conv4`, `sac-ae`, `mlp`.
//! - [`fusion`]: `concat`, `fc-concat`, `transfuser`, `efnet`.
//! - [`value`]: `gve`, `lve`, `have`, `direct-mean`, `uni-level`.
//! - [`modality`]: `rgb`, `events`, `depth`, `state`.
//! - [`env`](mod@env): `pendulum`, `synthetic`, and the simulator crates `highway` and `dmc`.

pub mod encoder;
pub mod env;
pub mod fusion;
pub mod modality;
pub mod value;
