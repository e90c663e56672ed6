//! The built-in plugins. They use exactly the public plugin API that an out-of-tree crate uses;
//! each lives in one file under its kind's folder and registers itself with `inventory`.

pub mod encoder;
pub mod env;
pub mod fusion;
pub mod modality;
pub mod value;
