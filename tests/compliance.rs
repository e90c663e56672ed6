//! Every registered plugin passes the compliance suite: its example TOML parses into its kind's
//! config (with the typetag name it is registered under), validates, builds and runs forward and
//! backward with the documented shapes and finite values. New plugins join automatically.

use mmrl::plugin::compliance::check;
use mmrl::plugin::registry::{PluginKind, plugins, plugins_of};
use std::collections::BTreeSet;

#[test]
fn every_registered_plugin_is_compliant() {
    let all = plugins();
    assert!(all.len() >= 11, "the built-in plugins are registered: {}", all.len());
    let failures: Vec<String> =
        all.iter().filter_map(|p| check(p).err().map(|e| format!("{} `{}`: {e}", p.kind, p.name))).collect();
    assert!(failures.is_empty(), "non-compliant plugins:\n{}", failures.join("\n"));
}

#[test]
fn names_are_unique_within_each_kind_and_summaries_are_present() {
    for kind in PluginKind::ALL {
        let list = plugins_of(kind);
        let names: BTreeSet<&str> = list.iter().map(|p| p.name).collect();
        assert_eq!(
            names.len(),
            list.len(),
            "duplicate {kind} plugin names: {:?}",
            list.iter().map(|p| p.name).collect::<Vec<_>>()
        );
        for p in list {
            assert!(!p.summary.trim().is_empty() && !p.summary.contains('\n'), "{}: one-line summary", p.name);
            assert!(p.example.contains(&format!("kind = \"{}\"", p.name)), "{}: example names its kind", p.name);
        }
    }
}

#[test]
fn the_foundation_plugins_are_registered() {
    let have = |kind, name| plugins_of(kind).iter().any(|p| p.name == name);
    for (kind, name) in [
        (PluginKind::Encoder, "conv4"),
        (PluginKind::Encoder, "sac-ae"),
        (PluginKind::Encoder, "mlp"),
        (PluginKind::Fusion, "concat"),
        (PluginKind::Value, "gve"),
        (PluginKind::Env, "pendulum"),
    ] {
        assert!(have(kind, name), "{kind} `{name}` is registered");
    }
}
