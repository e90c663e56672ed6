//! The layers the imports must respect (ARCHITECTURE.md, "Layers"): the core (`src/`) names no
//! built-in plugin; a plugin's code (its tests aside) reaches other code only through the plugin
//! API (`crate::plugin`, `crate::engine`) or a helper file of its own kind's folder, never another
//! plugin's file; the
//! env API and the simulator crates depend on neither the core nor burn. The compiler enforces
//! the crate boundaries; this test the rest, by reading the sources.

use std::path::{Path, PathBuf};

mod common;
use common::sources;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The code of `text` without comments (so docs may name anything).
fn code(text: &str) -> String {
    text.lines().map(|l| l.split("//").next().unwrap_or("")).collect::<Vec<_>>().join("\n")
}

/// A file registers a plugin when it submits a `PluginInfo`.
fn registers_a_plugin(path: &Path) -> bool {
    std::fs::read_to_string(path).is_ok_and(|t| t.contains("inventory::submit!"))
}

/// The sibling module names `super::<name>` that `text` uses.
fn super_imports(text: &str) -> Vec<String> {
    let mut names = Vec::new();
    for (i, _) in text.match_indices("super::") {
        let rest = &text[i + "super::".len()..];
        let name: String = rest.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
        if !name.is_empty() && name != "super" {
            names.push(name);
        }
    }
    names
}

#[test]
fn the_core_names_no_built_in_plugin() {
    let mut found = Vec::new();
    for file in sources(&root().join("src")) {
        if file.ends_with("src/lib.rs") {
            continue; // declares the `plugins` module
        }
        let text = code(&std::fs::read_to_string(&file).unwrap());
        for needle in ["crate::plugins", "mmrl_highway", "mmrl_dmc", "mmrl::plugins"] {
            if text.contains(needle) {
                found.push(format!("{} uses `{needle}`", file.display()));
            }
        }
    }
    assert!(found.is_empty(), "the core picks plugins by registered name only:\n{}", found.join("\n"));
}

#[test]
fn no_plugin_reaches_into_another_plugin() {
    let mut found = Vec::new();
    let plugins = root().join("plugins");
    for file in sources(&plugins) {
        // Tests may assemble plugins; the code they test may not.
        let text = code(&std::fs::read_to_string(&file).unwrap());
        let outside_tests = text.split("#[cfg(test)]").next().unwrap_or("");
        if outside_tests.contains("crate::plugins") {
            found.push(format!("{} uses `crate::plugins` (use the plugin API)", file.display()));
        }
        // A file may use `super::x` only for a helper of its own folder.
        let dir = file.parent().unwrap();
        for name in super_imports(outside_tests) {
            let sibling = dir.join(format!("{name}.rs"));
            if sibling != file && registers_a_plugin(&sibling) {
                found.push(format!("{} uses `super::{name}`, another plugin's file", file.display()));
            }
        }
    }
    assert!(found.is_empty(), "plugins share code through the API or helper files:\n{}", found.join("\n"));
}

#[test]
fn the_env_api_and_the_simulators_build_without_the_learning_stack() {
    for manifest in ["plugins/env/api/Cargo.toml", "plugins/env/highway/Cargo.toml", "plugins/env/dmc/Cargo.toml"] {
        let text = std::fs::read_to_string(root().join(manifest)).unwrap();
        let table: toml::Table = text.parse().unwrap();
        for section in ["dependencies", "dev-dependencies"] {
            let Some(deps) = table.get(section).and_then(toml::Value::as_table) else { continue };
            for name in deps.keys() {
                assert!(
                    name != "mmrl" && !name.starts_with("burn") && name != "gemm",
                    "{manifest} [{section}] names `{name}`: the env API and the simulators stay off the learning stack"
                );
                // A simulator builds on the env API, never on the other simulator.
                assert!(
                    !name.starts_with("mmrl-") || name == "mmrl-env",
                    "{manifest} [{section}] names `{name}`: a simulator depends on the env API alone"
                );
            }
        }
    }
}

#[test]
fn the_checks_see_a_violation() {
    // The readers above on texts that break the rules (so the tests cannot pass vacuously).
    assert_eq!(super_imports("use super::gve::TwinQ; use super::*;"), vec!["gve".to_string()]);
    assert!(code("use crate::plugins::x; // fine").contains("crate::plugins"));
    assert!(!code("/// uses crate::plugins in a doc").contains("crate::plugins"));
    assert!(registers_a_plugin(&root().join("plugins/value/gve.rs")));
    assert!(!registers_a_plugin(&root().join("plugins/value/twin_q.rs")));
    assert!(sources(&root().join("plugins")).len() > 40);
}
