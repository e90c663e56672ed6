//! Feature-level fusion plugins.

pub mod concat;
