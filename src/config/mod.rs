//! The study file: one TOML document that assembles any comparison or ablation.
//!
//! Pipeline (parse raw first, then validate into runtime objects):
//! 1. [`schema`]: the text is parsed into [`StudyFile`] (syntax and type errors carry line and
//!    column; unknown fields and plugin kinds list the allowed names).
//! 2. [`variant`]: each `[[variant]]` overrides whole sections by name (tables merge key by key
//!    unless the override names another `kind`, which replaces the table); [`grid`] expands
//!    `[grid]`'s axes into more variants (their Cartesian product), after the written ones.
//! 3. [`resolve`]: every variant is validated against the env's specs into a [`ResolvedVariant`],
//!    and the matrix variant x condition x seed is expanded into [`RunSpec`]s.
//!
//! Errors name the file and the TOML path (`variant[1] "LVE": value.hidden[0]: ...`).
//!
//! Beside them: [`sac`] (`[sac]`, Table A4's defaults and range checks), [`sac_preset`] (`[sac]
//! preset = "released"`, laid under the study's `[sac]` when it is read), [`report`] (`[report]`),
//! [`defaults`] (the plugins a study may leave out, by registered name), [`names`] (safe
//! directory names), [`error`] (errors with the file and TOML path).

pub mod defaults;
pub mod error;
pub mod grid;
pub mod names;
pub mod report;
pub mod resolve;
pub mod sac;
pub mod sac_preset;
pub mod schema;
pub mod variant;

pub use error::ConfigError;
pub use report::{ClaimMetric, ReportSettings};
pub use resolve::{ResolvedVariant, RunSpec, Study, load_study, parse_study};
pub use sac::{
    AuxConfig, BudgetError, CriticTarget, MAX_STEPS, PeriodsIn, Policy, SacConfig, SacPreset, UpdateSchedule,
    ValueMixerTau,
};
pub use schema::{StudyFile, StudySettings};

/// The most seeds per (variant, condition) a study may have (`[study] seeds`, and the seeds per
/// arm of a sequential plan's looks).
pub const MAX_SEEDS: usize = 10_000;
