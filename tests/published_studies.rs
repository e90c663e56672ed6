//! Every published run still reproduces from its study file: each `config.toml` under
//! `docs/results/*/per-run/` is compared with what today's code resolves from the study file of
//! the same `[study] name` (in `examples/`) for that variant, condition, seed and step budget:
//! every key the published config names must have the same value today. A default that changes
//! under a published study fails here until the study file pins the old value. The `[study]` keys
//! that only shape the matrix (`reuse::MATRIX_ONLY_STUDY_KEYS`: a run trained by `mmrl run
//! --until-decided` records its look's seed count, not the study file's) are not compared.
//!
//! Keys added after a run was published are absent from its config and are not checked: what
//! the run had there was the default of its day, which these files do not record (the study
//! file's header says it where it matters, e.g. calibration-swipe's density).

use mmrl::config::{Study, load_study};
use mmrl::experiment::resolved_config;
use mmrl::experiment::study::reuse::MATRIX_ONLY_STUDY_KEYS;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn files(dir: &Path, name: &str, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    let mut entries: Vec<PathBuf> = entries.flatten().map(|e| e.path()).collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            files(&p, name, out);
        } else if p.file_name().is_some_and(|n| n == name) {
            out.push(p);
        }
    }
}

/// `# run: variant V / condition C / seed S / N steps` -> (V, C, S, N).
fn header(text: &str) -> Option<(String, String, u64, usize)> {
    let rest = text.lines().next()?.strip_prefix("# run: variant ")?;
    let (variant, rest) = rest.rsplit_once(" / condition ")?;
    let (condition, rest) = rest.split_once(" / seed ")?;
    let (seed, rest) = rest.split_once(" / ")?;
    Some((variant.into(), condition.into(), seed.parse().ok()?, rest.strip_suffix(" steps")?.parse().ok()?))
}

/// Every key of `published` has the same value in `today` (tables key by key, arrays of tables
/// item by item); differences are pushed to `out` as `path: published X, today Y`.
fn named_keys_agree(path: &str, published: &toml::Value, today: &toml::Value, out: &mut Vec<String>) {
    use toml::Value;
    match (published, today) {
        (Value::Table(p), Value::Table(t)) => {
            for (k, pv) in p {
                let here = if path.is_empty() { k.clone() } else { format!("{path}.{k}") };
                match t.get(k) {
                    Some(tv) => named_keys_agree(&here, pv, tv, out),
                    None => out.push(format!("{here}: published {pv}, today absent")),
                }
            }
        }
        (Value::Array(p), Value::Array(t)) if p.len() == t.len() && p.iter().all(Value::is_table) => {
            for (i, (pv, tv)) in p.iter().zip(t).enumerate() {
                named_keys_agree(&format!("{path}[{i}]"), pv, tv, out);
            }
        }
        (p, t) if p == t => {}
        (p, t) => out.push(format!("{path}: published {p}, today {t}")),
    }
}

/// `config` without the `[study]` keys that do not reach training.
fn training_keys(mut config: toml::Value) -> toml::Value {
    if let Some(study) = config.get_mut("study").and_then(toml::Value::as_table_mut) {
        for key in MATRIX_ONLY_STUDY_KEYS {
            study.remove(key);
        }
    }
    config
}

#[test]
fn every_published_run_config_resolves_unchanged_from_its_study_file() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut examples = Vec::new();
    for ext_dir in [
        root.join("examples"),
        root.join("examples/mini"),
        root.join("examples/paper"),
        root.join("examples/perception"),
    ] {
        let mut entries: Vec<PathBuf> = std::fs::read_dir(&ext_dir).unwrap().flatten().map(|e| e.path()).collect();
        entries.sort();
        examples.extend(entries.into_iter().filter(|p| p.extension().is_some_and(|e| e == "toml")));
    }
    // Study files by `[study] name` (those this build cannot load, e.g. dmc without MuJoCo, skipped).
    let studies: BTreeMap<String, Study> =
        examples.iter().filter_map(|p| load_study(p).ok()).map(|s| (s.settings.name.clone(), s)).collect();
    let mut published = Vec::new();
    for entry in std::fs::read_dir(root.join("docs/results")).unwrap().flatten() {
        files(&entry.path().join("per-run"), "config.toml", &mut published);
    }
    published.sort();
    assert!(published.len() >= 200, "published run configs found: {}", published.len());
    let mut differing = Vec::new();
    for path in &published {
        let text = std::fs::read_to_string(path).unwrap();
        let (variant, condition, seed, steps) =
            header(&text).unwrap_or_else(|| panic!("{}: no run header", path.display()));
        let body: toml::Table = text.split_once('\n').unwrap().1.parse().unwrap();
        let name = body["study"]["name"].as_str().unwrap();
        let rel = path.strip_prefix(root).unwrap().display().to_string();
        let Some(study) = studies.get(name) else {
            differing.push(format!("{rel}: no study file in examples/ is named `{name}`"));
            continue;
        };
        let Some(v) = study.variant(&variant) else {
            differing.push(format!("{rel}: {} has no variant `{variant}`", study.path.display()));
            continue;
        };
        let today = resolved_config(v, &condition, seed, steps);
        let today: toml::Value = today.split_once('\n').unwrap().1.parse().unwrap();
        let mut found = Vec::new();
        named_keys_agree("", &training_keys(toml::Value::Table(body.clone())), &training_keys(today), &mut found);
        if !found.is_empty() {
            differing.push(format!("{rel}: differs from {} today: {}", study.path.display(), found.join("; ")));
        }
    }
    assert!(
        differing.is_empty(),
        "{} of {} published runs no longer reproduce:\n{}",
        differing.len(),
        published.len(),
        differing.join("\n")
    );
}
