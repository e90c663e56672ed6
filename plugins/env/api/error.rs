//! The error a plugin's `validate` or `build` returns.

/// A config value a plugin cannot accept: which field (relative to the plugin's table) and why.
/// The config layer prefixes the TOML path, e.g. `variant[1].value.hidden`.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{field}: {message}")]
pub struct InvalidConfig {
    /// Field path inside the plugin's table (`hidden`, `layers[0]`); empty for the whole table.
    pub field: String,
    /// What is wrong and what is allowed.
    pub message: String,
}

impl InvalidConfig {
    /// A problem with one field.
    pub fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self { field: field.into(), message: message.into() }
    }

    /// The same problem, seen from an enclosing table.
    pub fn within(self, prefix: &str) -> Self {
        let field = match (prefix.is_empty(), self.field.is_empty()) {
            (true, _) => self.field,
            (false, true) => prefix.to_string(),
            (false, false) => format!("{prefix}.{}", self.field),
        };
        Self { field, message: self.message }
    }
}

/// `Ok` if every `(name, value, lo, hi)` is finite and within `lo..=hi`, else an error naming
/// `prefix.name` and the range.
pub fn in_ranges(prefix: &str, checks: &[(&str, f32, f32, f32)]) -> Result<(), InvalidConfig> {
    for &(name, v, lo, hi) in checks {
        if !(v.is_finite() && (lo..=hi).contains(&v)) {
            return Err(InvalidConfig::new(format!("{prefix}.{name}"), format!("must be in {lo}..={hi}, got {v}")));
        }
    }
    Ok(())
}

/// The widest layer a config may ask for: wider is a typo (or a memory blow-up), not a network.
pub const MAX_WIDTH: usize = 16_384;
/// The most frames a modality may stack.
pub const MAX_STACK: usize = 16;
/// The most layers (blocks) a fusion may stack, and the largest expansion factor and token grid.
pub const MAX_LAYERS: usize = 64;
/// The largest MLP expansion factor of an attention block.
pub const MAX_EXPANSION: usize = 64;
/// The largest token grid side.
pub const MAX_GRID: usize = 64;

/// `Ok` if `value` is a usable layer width (1..=[`MAX_WIDTH`]), else an error naming `field`.
pub fn width(field: &str, value: usize) -> Result<(), InvalidConfig> {
    at_most(field, value, MAX_WIDTH)
}

/// `Ok` if `1 <= value <= max`, else an error naming `field` and the range.
pub fn at_most(field: &str, value: usize, max: usize) -> Result<(), InvalidConfig> {
    if (1..=max).contains(&value) {
        Ok(())
    } else {
        Err(InvalidConfig::new(field, format!("must be in 1..={max}, got {value}")))
    }
}

/// `Ok` if `value > 0`, else an error naming `field`.
pub fn positive(field: &str, value: usize) -> Result<(), InvalidConfig> {
    if value == 0 { Err(InvalidConfig::new(field, "must be at least 1")) } else { Ok(()) }
}
