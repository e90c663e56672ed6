//! From the Python keywords (and an optional TOML text) to a checked highway config, the
//! modality specs and the condition: the same tables, names and checks as a study file's `[env]`
//! and `[[modality]]`, every error naming its TOML path and what is allowed.

use mmrl_env::sensor_config::{DepthConfig, EventsConfig, RgbConfig, StateConfig};
use mmrl_env::{EnvConfig, EnvSpec, ModalitySpec};
use mmrl_highway::HighwayConfig;
use serde::de::DeserializeOwned;

/// What the Python side sends (as JSON): the `[env]` keywords, the modalities, the condition and
/// the image side for modalities that give none.
#[derive(Debug, Default, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Request {
    /// Keys of `[env]` (they replace the TOML text's keys of the same name).
    #[serde(default)]
    pub env: serde_json::Map<String, serde_json::Value>,
    /// `[[modality]]` tables or bare kinds; `None`: the TOML text's, else one `rgb` camera.
    #[serde(default)]
    pub modalities: Option<Vec<serde_json::Value>>,
    /// A condition name; `None`: the TOML text's `condition`, else the env's default.
    #[serde(default)]
    pub condition: Option<String>,
    /// Height and width of every image modality that sets neither.
    #[serde(default)]
    pub size: Option<usize>,
}

/// A checked request: everything needed to build the env.
#[derive(Clone, Debug)]
pub struct Settings {
    /// The `[env]` table.
    pub config: HighwayConfig,
    /// The modalities, in observation order, vector lengths filled in.
    pub modalities: Vec<ModalitySpec>,
    /// The weather condition.
    pub condition: String,
    /// The env's spec.
    pub spec: EnvSpec,
}

/// Top-level tables of a study file that concern training, not the env: allowed in the TOML
/// text (so a study file can be passed as it is) and ignored.
const TRAINING_TABLES: [&str; 9] =
    ["study", "encoder", "encoders", "fusion", "value", "sac", "variant", "grid", "report"];

/// The modality kinds the highway renders.
const KINDS: [&str; 4] = ["rgb", "events", "depth", "state"];

/// Resolve `request` (JSON) over `toml_text` (a study file or just its `[env]` / `[[modality]]`).
pub fn resolve(request: &str, toml_text: Option<&str>) -> Result<Settings, String> {
    let request: Request = serde_json::from_str(request).map_err(|e| format!("keywords: {e}"))?;
    let mut file = match toml_text {
        Some(text) => text.parse::<toml::Table>().map_err(|e| format!("config: {}", e.to_string().trim_end()))?,
        None => toml::Table::new(),
    };
    for key in file.keys() {
        if !(["env", "modality", "condition"].contains(&key.as_str()) || TRAINING_TABLES.contains(&key.as_str())) {
            return Err(format!(
                "config: unknown table `{key}`; the env reads `[env]`, `[[modality]]` and `condition` (a study \
                 file's {} tables are allowed and ignored)",
                quoted(&TRAINING_TABLES)
            ));
        }
    }
    let mut env = match file.remove("env") {
        None => toml::Table::new(),
        Some(toml::Value::Table(t)) => t,
        Some(other) => return Err(format!("env: must be a table, got {}", other.type_str())),
    };
    for (key, value) in &request.env {
        env.insert(key.clone(), to_toml(value, &format!("env.{key}"))?);
    }
    match env.remove("kind") {
        None => {}
        Some(toml::Value::String(k)) if k == "highway" => {}
        Some(other) => return Err(format!("env.kind: this package provides `highway`, got {other}")),
    }
    let config = HighwayConfig::from_table(env).map_err(|(path, message)| {
        if path == "." { format!("env: {message}") } else { format!("env.{path}: {message}") }
    })?;

    let tables: Vec<toml::Value> = match (&request.modalities, file.remove("modality")) {
        (Some(list), _) => {
            list.iter().enumerate().map(|(i, v)| to_toml(v, &format!("modality[{i}]"))).collect::<Result<_, _>>()?
        }
        (None, Some(toml::Value::Array(list))) => list,
        (None, Some(other)) => return Err(format!("modality: must be an array of tables, got {}", other.type_str())),
        (None, None) => vec![toml::Value::String("rgb".into())],
    };
    if tables.is_empty() {
        return Err("modalities: needs at least one of `rgb`, `events`, `depth`, `state`".into());
    }
    let mut modalities = Vec::new();
    for (i, table) in tables.into_iter().enumerate() {
        let spec = modality(table, request.size, &format!("modality[{i}]"))?;
        if let Some(j) = modalities.iter().position(|m: &ModalitySpec| m.name == spec.name) {
            return Err(format!(
                "modality[{i}]: the name `{}` is already modality[{j}]'s; give one a `name`",
                spec.name
            ));
        }
        modalities.push(spec);
    }
    config.validate(&modalities).map_err(place_build_error)?;
    let spec = config.spec(&modalities);
    let condition = match (request.condition, file.remove("condition")) {
        (Some(c), _) => c,
        (None, Some(toml::Value::String(c))) => c,
        (None, Some(other)) => return Err(format!("condition: must be a string, got {}", other.type_str())),
        (None, None) => config.default_condition(),
    };
    Ok(Settings { config, modalities: spec.modalities.clone(), condition, spec })
}

/// Refuse `envs` highways of `settings` whose cameras need more memory than the machine (or the
/// cgroup) has, before anything is allocated: the CLI's check (`mmrl_env::memory`), so that an
/// impossible `size` is a `ValueError`, not an aborted interpreter.
pub fn check_memory(settings: &Settings, envs: usize) -> Result<(), String> {
    match mmrl_env::memory::system_limit() {
        Some((bytes, source)) => {
            mmrl_env::memory::check_cameras(&settings.modalities, envs, bytes, source).map_err(|e| format!("size: {e}"))
        }
        None => Ok(()),
    }
}

/// A highway's own error (its `validate` or `build`) with the keyword's place: `condition` for
/// the weather, `modality ...` as the highway names it, `env.<field>` for the rest.
pub fn place_build_error(e: mmrl_env::InvalidConfig) -> String {
    if e.field == "conditions" {
        format!("condition: {}", e.message)
    } else if e.field.starts_with("modality") {
        format!("{e}")
    } else {
        format!("{}", e.within("env"))
    }
}

/// One `[[modality]]` table (or a bare kind) as its spec, checked.
fn modality(value: toml::Value, size: Option<usize>, place: &str) -> Result<ModalitySpec, String> {
    let mut table = match value {
        toml::Value::String(kind) => {
            let mut t = toml::Table::new();
            t.insert("kind".into(), toml::Value::String(kind));
            t
        }
        toml::Value::Table(t) => t,
        other => {
            return Err(format!("{place}: must be a kind ({}) or a table, got {}", quoted(&KINDS), other.type_str()));
        }
    };
    let kind = match table.remove("kind") {
        Some(toml::Value::String(k)) => k,
        Some(other) => return Err(format!("{place}.kind: must be a string, got {}", other.type_str())),
        None => return Err(format!("{place}: needs a `kind` ({})", quoted(&KINDS))),
    };
    if let Some(side) = size
        && kind != "state"
    {
        for key in ["height", "width"] {
            table.entry(key).or_insert(toml::Value::Integer(side as i64));
        }
    }
    // A gymnasium env returns one frame per step; stacking is a wrapper's job.
    match table.get("stack") {
        None => {
            table.insert("stack".into(), toml::Value::Integer(1));
        }
        Some(toml::Value::Integer(1)) => {}
        Some(other) => {
            return Err(format!(
                "{place}.stack: must be 1 here (one frame per step), got {other}; stack frames with \
                 gymnasium.wrappers.FrameStackObservation"
            ));
        }
    }
    let named = |e: mmrl_env::InvalidConfig| format!("{}", e.within(place));
    let spec = match kind.as_str() {
        "rgb" => checked(from_table::<RgbConfig>(table, place)?, RgbConfig::validate, RgbConfig::spec),
        "events" => checked(from_table::<EventsConfig>(table, place)?, EventsConfig::validate, EventsConfig::spec),
        "depth" => checked(from_table::<DepthConfig>(table, place)?, DepthConfig::validate, DepthConfig::spec),
        "state" => checked(from_table::<StateConfig>(table, place)?, StateConfig::validate, StateConfig::spec),
        other => {
            return Err(format!("{place}.kind: unknown modality `{other}`; the highway renders {}", quoted(&KINDS)));
        }
    };
    spec.map_err(named)
}

fn checked<C>(
    config: C,
    validate: fn(&C) -> Result<(), mmrl_env::InvalidConfig>,
    spec: fn(&C) -> ModalitySpec,
) -> Result<ModalitySpec, mmrl_env::InvalidConfig> {
    validate(&config)?;
    Ok(spec(&config))
}

/// Deserialise `table`, an error naming the key's full path (`env.traffic.preset`) and the
/// parser's message (which lists the allowed names of an unknown field or variant).
fn from_table<T: DeserializeOwned>(table: toml::Table, place: &str) -> Result<T, String> {
    serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner().to_string();
        // toml appends "in `path`", which the message already starts with.
        let inner = inner.lines().filter(|l| !l.starts_with("in `")).collect::<Vec<_>>().join(" ");
        let inner = inner.trim_end();
        if path == "." { format!("{place}: {inner}") } else { format!("{place}.{path}: {inner}") }
    })
}

/// A JSON value as TOML (`None` has no TOML form: leave the keyword out instead).
fn to_toml(value: &serde_json::Value, place: &str) -> Result<toml::Value, String> {
    use serde_json::Value as J;
    Ok(match value {
        J::Null => return Err(format!("{place}: None has no TOML value; leave the keyword out for the default")),
        J::Bool(b) => toml::Value::Boolean(*b),
        J::Number(n) => match (n.as_i64(), n.as_f64()) {
            (Some(i), _) => toml::Value::Integer(i),
            (None, Some(f)) => toml::Value::Float(f),
            _ => return Err(format!("{place}: {n} is out of range")),
        },
        J::String(s) => toml::Value::String(s.clone()),
        J::Array(items) => toml::Value::Array(
            items.iter().enumerate().map(|(i, v)| to_toml(v, &format!("{place}[{i}]"))).collect::<Result<_, _>>()?,
        ),
        J::Object(map) => toml::Value::Table(
            map.iter()
                .map(|(k, v)| Ok((k.clone(), to_toml(v, &format!("{place}.{k}"))?)))
                .collect::<Result<_, String>>()?,
        ),
    })
}

fn quoted(names: &[&str]) -> String {
    names.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(", ")
}
