//! The plugin registry: every plugin submits a [`PluginInfo`] with `inventory::submit!`.
//!
//! inventory's iteration order is not stable, so every listing here is sorted. A plugin that
//! lives in another crate is only registered if that crate is linked: the binary needs
//! `use that_crate as _;`.

use serde::Serialize;
use std::fmt;

/// The kinds of plugin, in the order a study file uses them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum PluginKind {
    /// `[env]`: an environment.
    Env,
    /// `[[modality]]`: a sensor representation.
    Modality,
    /// `[encoder]`: per-modality observation encoder.
    Encoder,
    /// `[fusion]`: feature-level fusion.
    Fusion,
    /// `[value]`: value-level estimation.
    Value,
}

impl PluginKind {
    /// All kinds, in listing order.
    pub const ALL: [PluginKind; 5] = [Self::Env, Self::Modality, Self::Encoder, Self::Fusion, Self::Value];

    /// The TOML section that holds this kind.
    pub fn section(self) -> &'static str {
        match self {
            Self::Env => "env",
            Self::Modality => "modality",
            Self::Encoder => "encoder",
            Self::Fusion => "fusion",
            Self::Value => "value",
        }
    }
}

impl fmt::Display for PluginKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.section())
    }
}

/// What the registry knows about one plugin.
#[derive(Debug)]
pub struct PluginInfo {
    /// Its kind.
    pub kind: PluginKind,
    /// Its name: the `kind = "..."` value in TOML, equal to its typetag name.
    pub name: &'static str,
    /// One line for `mmrl list`.
    pub summary: &'static str,
    /// A complete TOML table for it (what `mmrl example NAME` prints); the compliance suite
    /// parses, validates, builds and runs it.
    pub example: &'static str,
}

inventory::collect!(PluginInfo);

/// Every registered plugin, sorted by kind then name.
pub fn plugins() -> Vec<&'static PluginInfo> {
    let mut all: Vec<&'static PluginInfo> = inventory::iter::<PluginInfo>.into_iter().collect();
    all.sort_by(|a, b| (a.kind, a.name).cmp(&(b.kind, b.name)));
    all
}

/// The registered plugins of one kind, sorted by name.
pub fn plugins_of(kind: PluginKind) -> Vec<&'static PluginInfo> {
    plugins().into_iter().filter(|p| p.kind == kind).collect()
}

/// The registered names of one kind, for error messages.
pub fn names_of(kind: PluginKind) -> Vec<&'static str> {
    plugins_of(kind).into_iter().map(|p| p.name).collect()
}

/// Plugins whose name is `name` (one per kind at most).
pub fn find(name: &str) -> Vec<&'static PluginInfo> {
    plugins().into_iter().filter(|p| p.name == name).collect()
}
