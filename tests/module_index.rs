//! The module docs are the per-file index (ARCHITECTURE.md, "Where things are"): every source
//! file opens with a `//!` doc saying what it holds, and every `mod.rs` / `lib.rs` names each
//! module it declares in that doc, so the index cannot drift from the files.

use std::path::PathBuf;

mod common;
use common::sources;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The library sources: the core, the plugins (the env API and simulator crates included) and
/// the Python extension.
fn library_sources() -> Vec<PathBuf> {
    ["src", "plugins", "python/src"].iter().flat_map(|d| sources(&root().join(d))).collect()
}

/// The file's opening `//!` lines, joined.
fn module_doc(text: &str) -> String {
    text.lines().take_while(|l| l.starts_with("//!")).collect::<Vec<_>>().join("\n")
}

/// The modules a file declares with `mod name;` (any visibility), in order.
fn declared_modules(text: &str) -> Vec<String> {
    text.lines()
        .filter_map(|line| {
            let line = line.trim();
            let rest = if let Some(r) = line.strip_prefix("pub ") {
                r
            } else if line.starts_with("pub(") {
                line.split_once(") ")?.1
            } else {
                line
            };
            let name = rest.strip_prefix("mod ")?.strip_suffix(';')?;
            name.chars().all(|c| c.is_alphanumeric() || c == '_').then(|| name.to_string())
        })
        .collect()
}

/// Whether `word` appears in `text` as a whole identifier (not inside a longer one).
fn names_word(text: &str, word: &str) -> bool {
    let ident = |c: char| c.is_alphanumeric() || c == '_';
    text.match_indices(word).any(|(i, _)| {
        let before = text[..i].chars().next_back();
        let after = text[i + word.len()..].chars().next();
        !before.is_some_and(ident) && !after.is_some_and(ident)
    })
}

#[test]
fn every_source_file_opens_with_a_module_doc() {
    let missing: Vec<String> = library_sources()
        .into_iter()
        .filter(|f| module_doc(&std::fs::read_to_string(f).unwrap()).is_empty())
        .map(|f| f.display().to_string())
        .collect();
    assert!(missing.is_empty(), "files without a `//!` doc (say what the file holds):\n{}", missing.join("\n"));
}

#[test]
fn every_module_map_names_each_module_it_declares() {
    let mut missing = Vec::new();
    for file in library_sources() {
        let name = file.file_name().unwrap();
        if name != "mod.rs" && name != "lib.rs" {
            continue;
        }
        let text = std::fs::read_to_string(&file).unwrap();
        let doc = module_doc(&text);
        for module in declared_modules(&text) {
            if !names_word(&doc, &module) {
                missing.push(format!("{}: `{module}`", file.display()));
            }
        }
    }
    assert!(
        missing.is_empty(),
        "modules the folder's doc does not name (add a line saying what each holds):\n{}",
        missing.join("\n")
    );
}

#[test]
fn the_readers_see_what_they_look_for() {
    // On texts that break the rules, so the tests above cannot pass vacuously.
    let text = "//! Holds `alpha`.\n\npub mod alpha;\nmod beta;\npub(crate) mod gamma;\nmod inline {}\n";
    assert_eq!(declared_modules(text), ["alpha", "beta", "gamma"]);
    let doc = module_doc(text);
    assert!(names_word(&doc, "alpha"));
    assert!(!names_word(&doc, "beta"));
    assert!(!names_word("//! alphabet", "alpha"));
    assert!(module_doc("use x;\n//! late").is_empty());
    assert!(library_sources().len() > 100);
}
