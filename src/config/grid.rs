//! `[grid]`: axes of partial overrides whose Cartesian product becomes variants.
//!
//! Every array found under `[grid]` is an axis at its key path; its entries replace (or, for
//! tables of the same `kind`, merge into) that place of the study, as a `[[variant]]`'s section
//! would:
//!
//! ```toml
//! [grid]
//! fusion = [{ kind = "concat" }, { kind = "transfuser" }]
//! value = [{ name = "GVE", kind = "gve" }, { kind = "have" }]
//! sac.batch_size = [32, 128]        # a leaf: the key path is `sac.batch_size`
//! ```
//!
//! expands to 2 x 2 x 2 variants named from each entry: a table's `name` if it has one (taken
//! out of the override), else its values (`concat`, `have`, `transfuser-hidden-64`), a scalar's
//! key and value (`batch-size-32`); joined with `_` in axis order (`concat_GVE_batch-size-32`).
//! In derived names every character outside `A-Z a-z 0-9 . -` becomes `-` (`_` joins axes).
//! Axes are ordered by key path (TOML tables are unordered), the first varying slowest.

use super::names::check_safe_name;
use super::schema::OVERRIDABLE;
use super::variant::VariantOverride;
use toml::{Table, Value};

/// Most variants one grid may expand to.
pub const MAX_GRID_VARIANTS: usize = 10_000;

/// One axis: where its entries go and, per entry, its name and value.
#[derive(Clone, Debug, PartialEq)]
struct Axis {
    path: Vec<String>,
    entries: Vec<(String, Value)>,
}

/// Expand `[grid]` into variant overrides, in product order. Errors are `(place, message)`.
pub fn expand_grid(grid: &Table) -> Result<Vec<VariantOverride>, (String, String)> {
    let mut axes = Vec::new();
    collect_axes(grid, &mut Vec::new(), &mut axes)?;
    if axes.is_empty() {
        return Err((
            "grid".into(),
            "has no axis; give at least one list, e.g. `fusion = [{ kind = \"concat\" }]`".into(),
        ));
    }
    let total = axes.iter().try_fold(1usize, |n, a| n.checked_mul(a.entries.len())).unwrap_or(usize::MAX);
    if total > MAX_GRID_VARIANTS {
        return Err(("grid".into(), format!("expands to {total} variants, more than {MAX_GRID_VARIANTS}")));
    }
    let mut out: Vec<VariantOverride> = Vec::with_capacity(total);
    for k in 0..total {
        // Mixed radix, the first axis slowest.
        let mut rest = k;
        let mut picks = vec![0; axes.len()];
        for (i, a) in axes.iter().enumerate().rev() {
            picks[i] = rest % a.entries.len();
            rest /= a.entries.len();
        }
        let mut sections = Table::new();
        let mut names = Vec::new();
        for (a, &p) in axes.iter().zip(&picks) {
            let (name, value) = &a.entries[p];
            insert_at(&mut sections, &a.path, value.clone());
            names.push(name.as_str());
        }
        let name = names.join("_");
        let place = format!("grid variant `{name}` ({})", describe_picks(&axes, &picks));
        check_safe_name(&name).map_err(|m| (place.clone(), format!("{m}; give the axis entries short `name`s")))?;
        if let Some(other) = out.iter().find(|v| v.name == name) {
            return Err((
                place,
                format!("has the same name as grid variant `{}`; give the axis entries distinct `name`s", other.name),
            ));
        }
        out.push(VariantOverride { place: format!("grid variant \"{name}\""), name, sections });
    }
    Ok(out)
}

/// `fusion = concat, value = GVE`: which entry of each axis a grid variant took.
fn describe_picks(axes: &[Axis], picks: &[usize]) -> String {
    axes.iter()
        .zip(picks)
        .map(|(a, &p)| format!("{} = {}", a.path.join("."), a.entries[p].0))
        .collect::<Vec<_>>()
        .join(", ")
}

fn collect_axes(table: &Table, path: &mut Vec<String>, axes: &mut Vec<Axis>) -> Result<(), (String, String)> {
    for (key, value) in table {
        path.push(key.clone());
        let place = format!("grid.{}", path.join("."));
        if path.len() == 1 && !OVERRIDABLE.contains(&key.as_str()) {
            return Err((
                place,
                format!(
                    "is not a section a variant may override; expected one of {}",
                    OVERRIDABLE.map(|s| format!("`{s}`")).join(", ")
                ),
            ));
        }
        match value {
            Value::Array(entries) => {
                if entries.is_empty() {
                    return Err((place, "is an empty axis; give at least one entry".into()));
                }
                let mut named = Vec::new();
                for (i, e) in entries.iter().enumerate() {
                    let (name, value) = entry_name(key, e).map_err(|m| (format!("{place}[{i}]"), m))?;
                    if let Some(j) = named.iter().position(|(n, _): &(String, Value)| *n == name) {
                        return Err((
                            format!("{place}[{i}]"),
                            format!("has the same name `{name}` as entry [{j}]; give the entries distinct `name`s"),
                        ));
                    }
                    named.push((name, value));
                }
                axes.push(Axis { path: path.clone(), entries: named });
            }
            Value::Table(inner) => collect_axes(inner, path, axes)?,
            other => {
                return Err((
                    place,
                    format!("must be a list of entries (an axis) or a table of axes, got a {}", other.type_str()),
                ));
            }
        }
        path.pop();
    }
    Ok(())
}

/// An entry's name and the override it stands for (a table's `name` key is taken out).
fn entry_name(key: &str, entry: &Value) -> Result<(String, Value), String> {
    match entry {
        Value::Table(t) => {
            let mut t = t.clone();
            let name = t.remove("name");
            let value = Value::Table(t);
            match name {
                Some(Value::String(n)) => Ok((n, value)),
                Some(other) => Err(format!("`name` must be a string, got a {}", other.type_str())),
                None => Ok((sanitise(&value_words(&value).join("-")), value)),
            }
        }
        Value::Array(_) => Ok((sanitise(&value_words(entry).join("-")), entry.clone())),
        scalar => Ok((sanitise(&format!("{key}-{}", value_words(scalar).join("-"))), scalar.clone())),
    }
}

/// The words naming a value: a table's `kind` first, then each other leaf as `key-value`; an
/// array's elements in order; a scalar as written.
fn value_words(v: &Value) -> Vec<String> {
    match v {
        Value::String(s) => vec![s.clone()],
        Value::Integer(i) => vec![i.to_string()],
        Value::Float(f) => vec![f.to_string()],
        Value::Boolean(b) => vec![b.to_string()],
        Value::Datetime(d) => vec![d.to_string()],
        Value::Array(a) => a.iter().flat_map(value_words).collect(),
        Value::Table(t) => {
            let mut words: Vec<String> = t.get("kind").map(value_words).unwrap_or_default();
            for (k, v) in t.iter().filter(|(k, _)| k.as_str() != "kind") {
                let inner = value_words(v);
                if matches!(v, Value::Table(_)) {
                    words.extend(inner);
                } else {
                    words.push(format!("{k}-{}", inner.join("-")));
                }
            }
            words
        }
    }
}

/// Characters outside `A-Z a-z 0-9 . _ -` become `-` (an underscore too: it joins axes).
fn sanitise(s: &str) -> String {
    let out: String =
        s.chars().map(|c| if c.is_ascii_alphanumeric() || matches!(c, '.' | '-') { c } else { '-' }).collect();
    if out.is_empty() { "empty".into() } else { out }
}

/// Put `value` at `path` in `table`, creating the tables on the way.
fn insert_at(table: &mut Table, path: &[String], value: Value) {
    let (last, parents) = path.split_last().expect("axis paths are not empty");
    let mut here = table;
    for p in parents {
        here = here
            .entry(p.clone())
            .or_insert_with(|| Value::Table(Table::new()))
            .as_table_mut()
            .expect("axis paths are disjoint, so a parent is always a table");
    }
    here.insert(last.clone(), value);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(s: &str) -> Table {
        s.parse::<Table>().unwrap()["grid"].as_table().unwrap().clone()
    }

    fn names(s: &str) -> Vec<String> {
        expand_grid(&grid(s)).unwrap().into_iter().map(|v| v.name).collect()
    }

    #[test]
    fn two_by_three_in_product_order() {
        let v = expand_grid(&grid(
            "[grid]\nfusion = [{ kind = \"concat\" }, { kind = \"transfuser\", name = \"TF\" }]\n\
             value = [{ kind = \"gve\" }, { kind = \"lve\" }, { kind = \"have\", monotonic = true }]\n",
        ))
        .unwrap();
        let n: Vec<&str> = v.iter().map(|v| v.name.as_str()).collect();
        assert_eq!(
            n,
            ["concat_gve", "concat_lve", "concat_have-monotonic-true", "TF_gve", "TF_lve", "TF_have-monotonic-true"]
        );
        // `name` is taken out of the override; the rest is the section's override.
        assert_eq!(v[3].sections["fusion"].as_table().unwrap().len(), 1);
        assert_eq!(v[5].sections["value"]["monotonic"].as_bool(), Some(true));
    }

    #[test]
    fn leaf_axes_name_key_and_value_and_nest() {
        let v = expand_grid(&grid("[grid]\nsac.batch_size = [32, 128]\nsac.aux.reward = [true, false]\n")).unwrap();
        let n: Vec<&str> = v.iter().map(|v| v.name.as_str()).collect();
        // Axes in key-path order: sac.aux.reward before sac.batch_size.
        assert_eq!(
            n,
            [
                "reward-true_batch-size-32",
                "reward-true_batch-size-128",
                "reward-false_batch-size-32",
                "reward-false_batch-size-128"
            ]
        );
        assert_eq!(v[2].sections["sac"]["aux"]["reward"].as_bool(), Some(false));
        assert_eq!(v[2].sections["sac"]["batch_size"].as_integer(), Some(32));
    }

    #[test]
    fn arrays_and_odd_characters_make_safe_names() {
        assert_eq!(names("[grid]\nvalue.hidden = [[64], [256, 256]]\n"), ["64", "256-256"]);
        assert_eq!(names("[grid]\nsac.lr = [1e-3, 0.0003]\n"), ["lr-0.001", "lr-0.0003"]);
        assert_eq!(names("[grid]\nenv = [{ kind = \"highway\", cars = 30 }]\n"), ["highway-cars-30"]);
    }

    #[test]
    fn bad_grids_are_refused_with_their_place() {
        let err = |s: &str| expand_grid(&grid(s)).unwrap_err();
        assert_eq!(err("[grid]\n").0, "grid");
        let (place, msg) = err("[grid]\nstudy = [{ seeds = 1 }]\n");
        assert_eq!(place, "grid.study");
        assert!(msg.contains("`fusion`"), "{msg}");
        assert!(err("[grid]\nfusion = []\n").1.contains("empty axis"));
        assert!(err("[grid]\nsac.batch_size = 32\n").1.contains("must be a list"));
        let (place, msg) = err("[grid]\nfusion = [{ kind = \"concat\" }, { kind = \"concat\" }]\n");
        assert_eq!(place, "grid.fusion[1]");
        assert!(msg.contains("same name `concat`"), "{msg}");
        assert!(err("[grid]\nfusion = [{ kind = \"concat\", name = 3 }]\n").1.contains("`name` must be a string"));
        let (place, msg) = err("[grid]\nfusion = [{ kind = \"concat\", name = \"a/b\" }]\n");
        assert!(place.starts_with("grid variant `a/b`"), "{place}");
        assert!(msg.contains("safe directory name"), "{msg}");
        let long = format!("[grid]\nfusion = [{{ kind = \"concat\", name = \"{}\" }}]\n", "x".repeat(65));
        assert!(err(&long).1.contains("safe directory name"));
    }

    #[test]
    fn joined_names_that_collide_are_refused() {
        // `a_b` + `c` and `a` + `b_c` cannot both exist: underscores in values are sanitised, but
        // explicit names keep them.
        let (place, msg) = expand_grid(&grid(
            "[grid]\nfusion = [{ kind = \"concat\", name = \"a_b\" }, { kind = \"fc-concat\", name = \"a\" }]\n\
             value = [{ kind = \"gve\", name = \"c\" }, { kind = \"lve\", name = \"b_c\" }]\n",
        ))
        .unwrap_err();
        assert!(place.starts_with("grid variant `a_b_c`"), "{place}");
        assert!(msg.contains("same name as grid variant `a_b_c`"), "{msg}");
    }
}
