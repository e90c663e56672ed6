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
//! file's header says it where it matters, e.g. calibration-swipe's density). The exception is
//! the `[sac]` keys whose defaults later changed to the released code's (`start_burst`,
//! `aux.init`, `periods_in`, `value_mixer_tau`): an absent one had its old default, which
//! today's resolution must keep or match in effect.

use mmrl::config::{PeriodsIn, SacConfig, Study, ValueMixerTau, load_study};
use mmrl::engine::LinearInit;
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
                // (An absent key may be one today's config leaves out at its default:
                // `absent_at_default` takes those back out.)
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

/// The `[sac]` keys whose default changed after runs were published: a published config that
/// lacks one trained with the old default (these keys are written only when they differ from
/// it), so today's resolution must keep that value, or one that trains the same numbers.
fn found_changed_defaults(published: &toml::Table, today: &SacConfig, out: &mut Vec<String>, rel: &str) {
    let sac = published.get("sac").and_then(toml::Value::as_table);
    let named = |key: &str| sac.is_some_and(|t| t.contains_key(key));
    let aux_init_named =
        sac.and_then(|t| t.get("aux")).and_then(toml::Value::as_table).is_some_and(|a| a.contains_key("init"));
    if !named("start_burst") && today.start_burst {
        out.push(format!("{rel}: trained without the start burst; its study file must pin `start_burst = false`"));
    }
    if !aux_init_named && today.aux.init != LinearInit::Orthogonal {
        out.push(format!(
            "{rel}: trained with orthogonal aux models; its study file must pin `aux.init = \"orthogonal\"`"
        ));
    }
    // Periods counted in env steps fall on the same updates as periods counted in updates when
    // there is one update per step, no burst, and each period divides init_steps.
    let same_periods = today.updates_per_step == 1
        && !today.start_burst
        && today.init_steps.is_multiple_of(today.actor_update_every)
        && today.init_steps.is_multiple_of(today.target_update_every);
    // No published run had a start burst before periods were counted in env steps (the commit
    // that made them so also added the `released` preset, the first published burst), so a
    // published burst without `periods_in` was trained in env steps.
    let published_burst = sac.and_then(|t| t.get("start_burst")).and_then(toml::Value::as_bool) == Some(true);
    if !named("periods_in") && today.periods_in != PeriodsIn::Updates && !same_periods && !published_burst {
        out.push(format!("{rel}: trained with periods counted in updates; pin `periods_in = \"updates\"`"));
    }
    if !named("value_mixer_tau")
        && today.value_mixer_tau != ValueMixerTau::Critic
        && today.critic_tau != today.encoder_tau
    {
        out.push(format!("{rel}: its mixers' targets followed critic_tau; pin `value_mixer_tau = \"critic\"`"));
    }
}

/// Whether difference `d` (from [`named_keys_agree`]) is a key today's resolved config leaves
/// out because the published value is today's default (a key written only when not at its
/// default): writing the published value into today's config resolves to today's config again.
fn absent_at_default(
    d: &str,
    published: &toml::Table,
    today: &toml::Value,
    condition: &str,
    seed: u64,
    steps: usize,
) -> bool {
    let Some((path, _)) = d.split_once(": published ") else { return false };
    if !d.ends_with(", today absent") || path.contains('[') {
        return false;
    }
    let keys: Vec<&str> = path.split('.').collect();
    let mut value = toml::Value::Table(published.clone());
    for k in &keys {
        let Some(v) = value.get(k) else { return false };
        value = v.clone();
    }
    let mut with = today.clone();
    let mut table = with.as_table_mut().expect("a table");
    for k in &keys[..keys.len() - 1] {
        let Some(next) = table.get_mut(*k).and_then(toml::Value::as_table_mut) else { return false };
        table = next;
    }
    table.insert(keys[keys.len() - 1].to_string(), value);
    let header = format!("# run: variant base / condition {condition} / seed {seed} / {steps} steps\n");
    let text = header + &toml::to_string(&with).expect("serialises");
    let Ok(study) = mmrl::config::parse_study(Path::new("today.toml"), &text) else { return false };
    let again = resolved_config(&study.variants[0], condition, seed, steps);
    let again: toml::Value = again.split_once('\n').unwrap().1.parse().unwrap();
    training_keys(again) == training_keys(today.clone())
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
        found_changed_defaults(&body, &v.config.sac, &mut differing, &rel);
        let today = resolved_config(v, &condition, seed, steps);
        let today: toml::Value = today.split_once('\n').unwrap().1.parse().unwrap();
        let mut found = Vec::new();
        named_keys_agree(
            "",
            &training_keys(toml::Value::Table(body.clone())),
            &training_keys(today.clone()),
            &mut found,
        );
        found.retain(|d| !absent_at_default(d, &body, &today, &condition, seed, steps));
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
