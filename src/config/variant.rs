//! `[[variant]]` overrides: each names itself and replaces or merges whole sections.

use super::grid::MAX_GRID_VARIANTS;
use super::names::check_safe_name;
use super::schema::OVERRIDABLE;
use toml::{Table, Value};

/// A variant's override table, checked: its name and the sections it touches.
#[derive(Clone, Debug, PartialEq)]
pub struct VariantOverride {
    /// The variant's name (a safe directory name).
    pub name: String,
    /// Section name -> override value.
    pub sections: Table,
    /// Where it came from, for messages: `variant[1] "LVE"` or `grid variant "concat_gve"`.
    pub place: String,
}

/// Check the `[[variant]]` tables: each has a unique, safe `name` and overrides only sections
/// that exist. Errors are `(place, message)`.
pub fn check_variants(raw: &[Table]) -> Result<Vec<VariantOverride>, (String, String)> {
    if raw.len() > MAX_GRID_VARIANTS {
        return Err((
            "variant".into(),
            format!("{} [[variant]]s, more than {MAX_GRID_VARIANTS} (the bound grids have)", raw.len()),
        ));
    }
    let mut out: Vec<VariantOverride> = Vec::new();
    let mut seen: std::collections::HashMap<String, usize> = std::collections::HashMap::new();
    for (i, table) in raw.iter().enumerate() {
        let place = format!("variant[{i}]");
        let name = match table.get("name") {
            Some(Value::String(s)) => s.clone(),
            Some(other) => {
                return Err((format!("{place}.name"), format!("must be a string, got {}", other.type_str())));
            }
            None => return Err((place, "has no `name`".into())),
        };
        check_safe_name(&name).map_err(|m| (format!("{place}.name"), m))?;
        if let Some(j) = seen.insert(name.clone(), i) {
            return Err((format!("{place}.name"), format!("duplicate variant name `{name}` (also variant[{j}])")));
        }
        let mut sections = Table::new();
        for (key, value) in table {
            if key == "name" {
                continue;
            }
            if !OVERRIDABLE.contains(&key.as_str()) {
                let hint =
                    if key == "study" { " (a variant cannot change the study's seeds, steps or output)" } else { "" };
                return Err((
                    format!("{place} \"{name}\""),
                    format!(
                        "overrides section `{key}`, which does not exist or cannot be overridden{hint}; \
                         expected one of {}",
                        OVERRIDABLE.map(|s| format!("`{s}`")).join(", ")
                    ),
                ));
            }
            sections.insert(key.clone(), value.clone());
        }
        out.push(VariantOverride { place: format!("{place} \"{name}\""), name, sections });
    }
    Ok(out)
}

/// `base` with `over` applied: tables merge key by key, recursively, except that a table whose
/// `kind` differs from the base's replaces it whole (fields of another plugin do not carry
/// over); every other value (arrays included) replaces.
pub fn merge(base: &Value, over: &Value) -> Value {
    match (base, over) {
        (Value::Table(b), Value::Table(o)) => {
            let kind_changes = matches!((b.get("kind"), o.get("kind")), (Some(x), Some(y)) if x != y);
            if kind_changes {
                return over.clone();
            }
            let mut merged = b.clone();
            for (k, v) in o {
                let new = match b.get(k) {
                    Some(old) => merge(old, v),
                    None => v.clone(),
                };
                merged.insert(k.clone(), new);
            }
            Value::Table(merged)
        }
        _ => over.clone(),
    }
}

/// The base document (without `variant` and `grid`) with one variant's sections applied. The
/// `variant` and `grid` entries are skipped, not copied and dropped, so applying each of n
/// variants stays linear in n.
pub fn apply(base: &Table, variant: &VariantOverride) -> Table {
    let mut doc: Table = base
        .iter()
        .filter(|(k, _)| !matches!(k.as_str(), "variant" | "grid"))
        .map(|(k, v)| (k.clone(), v.clone()))
        .collect();
    for (key, value) in &variant.sections {
        let new = match doc.get(key) {
            Some(old) => merge(old, value),
            None => value.clone(),
        };
        doc.insert(key.clone(), new);
    }
    doc
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(s: &str) -> Table {
        s.parse::<Table>().unwrap()
    }

    #[test]
    fn same_kind_merges_other_kind_replaces() {
        let base = table("[sac]\nbatch_size = 128\ndiscount = 0.99\n[value]\nkind = \"gve\"\nhidden = [64]\n");
        let v =
            check_variants(&[table("name = \"a\"\nsac = { batch_size = 32 }\nvalue = { kind = \"lve\" }\n")]).unwrap();
        let doc = apply(&base, &v[0]);
        assert_eq!(doc["sac"]["batch_size"].as_integer(), Some(32));
        assert_eq!(doc["sac"]["discount"].as_float(), Some(0.99));
        assert_eq!(doc["value"].as_table().unwrap().len(), 1, "gve's `hidden` must not leak into lve");
    }

    #[test]
    fn names_are_checked() {
        let err = |s: &str| check_variants(&s.split("---").map(table).collect::<Vec<_>>()).unwrap_err();
        assert!(err("x = 1").1.contains("no `name`"));
        assert!(err("name = \"..\"").1.contains("safe directory name"));
        assert!(err("name = \"a/b\"").1.contains("safe directory name"));
        assert!(err("name = \"a\"---name = \"a\"").1.contains("duplicate variant name `a`"));
        let (place, msg) = err("name = \"a\"\n[fusoin]\nkind = \"concat\"");
        assert_eq!(place, "variant[0] \"a\"");
        assert!(msg.contains("`fusoin`") && msg.contains("`fusion`"), "{msg}");
        assert!(err("name = \"a\"\n[study]\nseeds = 1").1.contains("cannot change the study"));
    }
}
