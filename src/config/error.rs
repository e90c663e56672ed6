//! Config errors: always the file, the TOML path and what is allowed.

use std::path::PathBuf;

/// Why a study file was refused.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{path}: cannot read: {error}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        error: std::io::Error,
    },
    /// TOML syntax, a wrong type, an unknown field or plugin kind (the message carries the
    /// line and column where the parser knows them).
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The parser's message.
        message: String,
    },
    /// A value the parser accepted but validation did not.
    #[error("{path}: {place}: {message}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// Where: `variant[1] "LVE": value.hidden[0]`.
        place: String,
        /// What is wrong and what is allowed.
        message: String,
    },
}
