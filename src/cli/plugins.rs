//! `mmrl list` and `mmrl example`: the registered plugins.

use crate::plugin::registry::{self, PluginInfo, PluginKind};
use anyhow::{Result, bail};

/// Print every registered plugin, grouped by kind.
pub(super) fn list() -> Result<()> {
    for kind in PluginKind::ALL {
        let plugins = registry::plugins_of(kind);
        println!("{kind}");
        let width = plugins.iter().map(|p| p.name.len()).max().unwrap_or(0);
        for p in plugins {
            println!("  {:width$}  {}", p.name, p.summary);
        }
    }
    Ok(())
}

/// Print a plugin's example TOML table.
pub(super) fn example(name: &str, kind: Option<&str>) -> Result<()> {
    let p = find_one(name, kind)?;
    println!("# [{}] {} — {}", p.kind, p.name, p.summary);
    print!("{}", p.example);
    Ok(())
}

/// Run the compliance suite on one plugin.
pub(super) fn check(name: &str, kind: Option<&str>) -> Result<()> {
    let p = find_one(name, kind)?;
    crate::plugin::compliance::check(p)
        .map_err(|e| anyhow::anyhow!("{} `{}` fails the compliance suite: {e}", p.kind, p.name))?;
    println!("{} `{}` passes the compliance suite", p.kind, p.name);
    Ok(())
}

/// The one registered plugin named `name` (of `kind`, where given).
fn find_one(name: &str, kind: Option<&str>) -> Result<&'static PluginInfo> {
    let mut found = registry::find(name);
    if let Some(kind) = kind {
        let Some(k) = PluginKind::ALL.into_iter().find(|k| k.section() == kind) else {
            let kinds: Vec<&str> = PluginKind::ALL.iter().map(|k| k.section()).collect();
            bail!("unknown plugin kind `{kind}`; expected one of {}", kinds.join(", "));
        };
        found.retain(|p| p.kind == k);
    }
    match found.as_slice() {
        [p] => Ok(p),
        [] => {
            let names: Vec<String> = registry::plugins().iter().map(|p| format!("{} ({})", p.name, p.kind)).collect();
            bail!("no plugin named `{name}`; registered plugins: {}", names.join(", "))
        }
        many => {
            let kinds: Vec<String> = many.iter().map(|p| p.kind.to_string()).collect();
            bail!("`{name}` names plugins of several kinds ({}); pick one with --kind", kinds.join(", "))
        }
    }
}
