//! What named presets share: a preset is a TOML table of values laid *under* a study's own
//! table, so that every key the study sets wins (`[env] preset` in the highway,
//! `[sac] preset` in mmrl).

/// `over` (a study's table) laid over `base` (a preset's): tables merge key by key, every other
/// value set in `over` replaces the preset's.
pub fn lay_under(mut base: toml::Table, over: toml::Table) -> toml::Table {
    for (key, value) in over {
        let merged = match (base.remove(&key), value) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => toml::Value::Table(lay_under(b, o)),
            (_, v) => v,
        };
        base.insert(key, merged);
    }
    base
}

/// The preset of `all` whose name (`name_of`) is the value `name`; else the message for the key
/// `preset` that lists the names (`kind` says what the presets are: "highway", "[sac]").
pub fn find<T: Copy>(all: &[T], name: &toml::Value, name_of: fn(T) -> &'static str, kind: &str) -> Result<T, String> {
    all.iter().copied().find(|p| name.as_str() == Some(name_of(*p))).ok_or_else(|| {
        let names: Vec<String> = all.iter().map(|p| format!("`{}`", name_of(*p))).collect();
        format!("unknown {kind} preset {name}; presets are {}", names.join(", "))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_study_wins_key_by_key_and_tables_merge() {
        let base: toml::Table = toml::from_str("a = 1\nb = 2\n[t]\nx = 1\ny = 2").unwrap();
        let over: toml::Table = toml::from_str("b = 3\n[t]\ny = 4\nz = 5").unwrap();
        let merged = lay_under(base, over);
        let want: toml::Table = toml::from_str("a = 1\nb = 3\n[t]\nx = 1\ny = 4\nz = 5").unwrap();
        assert_eq!(merged, want);
    }

    #[test]
    fn an_unknown_name_lists_the_presets() {
        let err = find(&[1u8, 2], &toml::Value::String("three".into()), |p| if p == 1 { "one" } else { "two" }, "test")
            .unwrap_err();
        assert_eq!(err, "unknown test preset \"three\"; presets are `one`, `two`");
    }
}
