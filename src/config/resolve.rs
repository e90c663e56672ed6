//! Validation: a parsed study file -> variants checked against the env's specs -> the matrix.

use super::defaults;
use super::error::ConfigError;
use super::grid::expand_grid;
use super::names::check_safe_name;
use super::schema::{StudyFile, StudySettings};
use super::variant::{VariantOverride, apply, check_variants};
use crate::plugin::{EncodedSpec, EncoderConfig, EnvSpec, FrameShape, InvalidConfig, ValueSpec};
use serde::Serialize;
use serde::de::DeserializeOwned;
use std::path::{Path, PathBuf};

/// One variant, validated: its config and every size derived from it.
#[derive(Debug)]
pub struct ResolvedVariant {
    /// The variant's name (`base` when the file has no `[[variant]]`).
    pub name: String,
    /// The merged config of this variant (its `variant` list is empty).
    pub config: StudyFile,
    /// The env's spec for the configured modalities.
    pub env: EnvSpec,
    /// The encoder of each modality, in modality order.
    pub encoders: Vec<Box<dyn EncoderConfig>>,
    /// What each encoder produces.
    pub encoded: Vec<EncodedSpec>,
    /// Width of f^g.
    pub global_dim: usize,
    /// What the value estimator reads.
    pub value: ValueSpec,
    /// The conditions this variant runs under.
    pub conditions: Vec<String>,
}

impl ResolvedVariant {
    /// The fully resolved config as TOML (what a run directory's `config.toml` holds).
    pub fn to_toml(&self) -> String {
        let mut doc = toml::Table::try_from(&self.config).expect("configs serialise");
        if let Some(toml::Value::Table(env)) = doc.get_mut("env") {
            self.config.env.fill_resolved(env);
        }
        doc.insert("encoders".into(), toml::Value::Table(self.encoder_table()));
        doc.remove("encoder");
        toml::to_string(&doc).expect("tables serialise")
    }

    /// Whether the critic reads the per-modality latents f^{M_i} (through the fusion or the value
    /// estimator). Without that the per-modality transition losses are skipped: they would only
    /// train projection heads that nothing else reads.
    pub fn critic_reads_local_latents(&self) -> bool {
        self.config.fusion.reads_latents() || self.config.value.reads_locals()
    }

    /// Whether the per-modality transition losses run (`[sac.aux] transition_local` and the critic
    /// reads the latents they train).
    pub fn runs_local_transitions(&self) -> bool {
        self.config.sac.aux.transition_local && self.critic_reads_local_latents()
    }

    fn encoder_table(&self) -> toml::Table {
        self.env
            .modalities
            .iter()
            .zip(&self.encoders)
            .map(|(m, e)| (m.name.clone(), toml::Value::try_from(e).expect("configs serialise")))
            .collect()
    }
}

/// One run of the matrix.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct RunSpec {
    /// Position in the matrix (for `--index`).
    pub index: usize,
    /// Variant name.
    pub variant: String,
    /// Condition name.
    pub condition: String,
    /// Seed.
    pub seed: u64,
}

/// A validated study.
#[derive(Debug)]
pub struct Study {
    /// The file it came from.
    pub path: PathBuf,
    /// `[study]`.
    pub settings: StudySettings,
    /// Every variant, in file order.
    pub variants: Vec<ResolvedVariant>,
    /// `[report]`.
    pub report: super::report::ReportSettings,
}

impl Study {
    /// The matrix variant x condition x seed, in that nesting order.
    pub fn matrix(&self) -> Vec<RunSpec> {
        let seeds = self.settings.first_seed..self.settings.first_seed + self.settings.seeds as u64;
        let mut out = Vec::new();
        for v in &self.variants {
            for c in &v.conditions {
                for seed in seeds.clone() {
                    out.push(RunSpec { index: out.len(), variant: v.name.clone(), condition: c.clone(), seed });
                }
            }
        }
        out
    }

    /// The variant named `name`.
    pub fn variant(&self, name: &str) -> Option<&ResolvedVariant> {
        self.variants.iter().find(|v| v.name == name)
    }
}

/// Read and validate a study file.
pub fn load_study(path: &Path) -> Result<Study, ConfigError> {
    let text = read_text_file(path, MAX_STUDY_FILE_BYTES)?;
    parse_study(path, &text)
}

/// The largest study file read (16 MiB): a study file is a few kilobytes.
pub const MAX_STUDY_FILE_BYTES: u64 = 16 << 20;

/// Read a regular UTF-8 text file of at most `max` bytes (devices, pipes and directories are
/// refused before anything is read, so `/dev/zero` cannot hang or fill memory).
pub fn read_text_file(path: &Path, max: u64) -> Result<String, ConfigError> {
    use std::io::Read;
    let invalid = |message: String| ConfigError::Parse { path: path.to_path_buf(), message };
    let io = |error| ConfigError::Io { path: path.to_path_buf(), error };
    let meta = std::fs::metadata(path).map_err(io)?;
    if !meta.is_file() {
        return Err(invalid("is not a regular file (a study file must be a plain TOML file)".into()));
    }
    if meta.len() > max {
        return Err(invalid(format!("is {} bytes; study files are limited to {max} bytes", meta.len())));
    }
    let mut bytes = Vec::new();
    std::fs::File::open(path).map_err(io)?.take(max + 1).read_to_end(&mut bytes).map_err(io)?;
    if bytes.len() as u64 > max {
        return Err(invalid(format!("grew beyond {max} bytes while being read")));
    }
    String::from_utf8(bytes).map_err(|e| invalid(format!("is not UTF-8 text: {e}")))
}

/// Validate study-file text; `path` is used in messages.
pub fn parse_study(path: &Path, text: &str) -> Result<Study, ConfigError> {
    let parse_err =
        |message: String| ConfigError::Parse { path: path.to_path_buf(), message: message.trim_end().to_string() };
    let invalid = |place: String, message: String| ConfigError::Invalid { path: path.to_path_buf(), place, message };
    let raw: toml::Table = text.parse().map_err(|e: toml::de::Error| parse_err(e.to_string()))?;
    let mut expanded = raw.clone();
    let file: StudyFile = if super::sac_preset::expand_in_study(&mut expanded).map_err(|(p, m)| invalid(p, m))? {
        // A `[sac] preset` lies under the file's own [sac] (errors then name the key, not the line).
        toml::Value::Table(expanded).try_into().map_err(|e: toml::de::Error| parse_err(e.to_string()))?
    } else {
        toml::from_str(text).map_err(|e| parse_err(e.to_string()))?
    };
    check_settings(&file.study).map_err(|(p, m)| invalid(format!("study.{p}"), m))?;
    let mut overrides = check_variants(&file.variant).map_err(|(p, m)| invalid(p, m))?;
    if let Some(grid) = &file.grid {
        let written: std::collections::HashMap<String, String> =
            overrides.iter().map(|v| (v.name.clone(), v.place.clone())).collect();
        for g in expand_grid(grid).map_err(|(p, m)| invalid(p, m))? {
            if let Some(place) = written.get(&g.name) {
                return Err(invalid(
                    g.place.clone(),
                    format!("has the same name as {place}; rename one (grid entries take a `name`)"),
                ));
            }
            overrides.push(g);
        }
        if overrides.len() > crate::config::grid::MAX_GRID_VARIANTS {
            return Err(invalid(
                "grid".into(),
                format!(
                    "{} variants with the written ones, more than {}",
                    overrides.len(),
                    crate::config::grid::MAX_GRID_VARIANTS
                ),
            ));
        }
    }

    let report = file.report.clone();
    let mut variants = Vec::new();
    if overrides.is_empty() {
        let v = resolve_variant("base", file).map_err(|e| invalid(e.field, e.message))?;
        variants.push(v);
    } else {
        for over in &overrides {
            let place = over.place.clone();
            let merged = merged_file(&raw, over).map_err(|m| invalid(place.clone(), m))?;
            let v =
                resolve_variant(&over.name, merged).map_err(|e| invalid(format!("{place}: {}", e.field), e.message))?;
            variants.push(v);
        }
    }
    let single = variants.len() == 1 && overrides.is_empty();
    for (i, v) in variants.iter().enumerate() {
        let sac = &v.config.sac;
        if let Err(super::BudgetError::InsideWarmUp { .. }) = sac.check_budget(v.config.study.steps) {
            let place =
                if single { "sac.init_steps".to_string() } else { format!("{}: sac.init_steps", overrides[i].place) };
            return Err(invalid(
                place,
                format!(
                    "{} random steps leave no update in a {}-step run; lower it below study.steps (or use \
                     policy = \"random\" for an agent that never learns)",
                    sac.init_steps, v.config.study.steps
                ),
            ));
        }
    }
    if let Some(focus) = &report.focus
        && !variants.iter().any(|v| &v.name == focus)
    {
        let names: Vec<&str> = variants.iter().map(|v| v.name.as_str()).collect();
        return Err(invalid(
            "report.focus".into(),
            format!("there is no variant named `{focus}`; variants are {}", quoted(&names)),
        ));
    }
    report.check_margin().map_err(|(place, message)| invalid(place, message))?;
    if let Some(of) = &report.margin_of
        && !variants.iter().any(|v| &v.name == of)
    {
        let names: Vec<&str> = variants.iter().map(|v| v.name.as_str()).collect();
        return Err(invalid(
            "report.margin_of".into(),
            format!("there is no variant named `{of}`; variants are {}", quoted(&names)),
        ));
    }
    Ok(Study { path: path.to_path_buf(), settings: variants[0].config.study.clone(), variants, report })
}

fn merged_file(raw: &toml::Table, over: &VariantOverride) -> Result<StudyFile, String> {
    let mut merged = apply(raw, over);
    super::sac_preset::expand_in_study(&mut merged).map_err(|(place, message)| format!("{place}: {message}"))?;
    toml::Value::Table(merged).try_into::<StudyFile>().map_err(|e| e.to_string().trim().to_string())
}

fn check_settings(s: &StudySettings) -> Result<(), (String, String)> {
    check_safe_name(&s.name).map_err(|m| ("name".to_string(), m))?;
    for (f, v) in [
        ("seeds", s.seeds),
        ("steps", s.steps),
        ("eval_every", s.eval_every),
        ("eval_episodes", s.eval_episodes),
        ("final_eval_episodes", s.final_eval_episodes),
        ("checkpoint_every", s.checkpoint_every),
        ("eval_batch", s.eval_batch),
    ] {
        if v == 0 {
            return Err((f.to_string(), "must be at least 1".into()));
        }
    }
    for (f, v, max) in [
        ("seeds", s.seeds, super::MAX_SEEDS),
        ("steps", s.steps, super::MAX_STEPS),
        ("eval_batch", s.eval_batch, super::schema::MAX_EVAL_BATCH),
    ] {
        if v > max {
            return Err((f.to_string(), format!("must be at most {max}, got {v}")));
        }
    }
    if s.output.trim().is_empty() {
        return Err(("output".into(), "must name a directory".into()));
    }
    for (i, c) in s.conditions.iter().enumerate() {
        check_safe_name(c).map_err(|m| (format!("conditions[{i}]"), m))?;
        if s.conditions[..i].contains(c) {
            return Err((format!("conditions[{i}]"), format!("duplicate condition `{c}`")));
        }
    }
    Ok(())
}

/// A deep copy of a boxed plugin config, through its TOML form.
#[allow(clippy::borrowed_box)] // the Box is what typetag serialises
pub fn clone_config<T: ?Sized>(config: &Box<T>) -> Box<T>
where
    Box<T>: Serialize + DeserializeOwned,
{
    let value = toml::Value::try_from(config).expect("configs serialise");
    value.try_into().expect("a config survives its own TOML form")
}

fn resolve_variant(name: &str, config: StudyFile) -> Result<ResolvedVariant, InvalidConfig> {
    if config.modality.is_empty() {
        return Err(InvalidConfig::new("modality", "at least one [[modality]] is needed"));
    }
    let mut specs = Vec::new();
    for (i, m) in config.modality.iter().enumerate() {
        let place = format!("modality[{i}]");
        m.validate().map_err(|e| e.within(&place))?;
        let spec = m.spec();
        check_safe_name(&spec.name).map_err(|msg| InvalidConfig::new(format!("{place}.name"), msg))?;
        if ["global", "lve"].contains(&spec.name.as_str()) {
            return Err(InvalidConfig::new(
                format!("{place}.name"),
                format!("`{}` names a value branch; give the modality another `name`", spec.name),
            ));
        }
        if specs.iter().any(|s: &crate::plugin::ModalitySpec| s.name == spec.name) {
            return Err(InvalidConfig::new(
                format!("{place}.name"),
                format!("duplicate modality name `{}`; give each modality its own `name`", spec.name),
            ));
        }
        specs.push(spec);
    }
    config.env.validate(&specs).map_err(|e| e.within("env"))?;
    let env = config.env.spec(&specs);

    let names: Vec<&str> = env.modalities.iter().map(|m| m.name.as_str()).collect();
    for key in config.encoders.keys() {
        if !names.contains(&key.as_str()) {
            return Err(InvalidConfig::new(
                format!("encoders.{key}"),
                format!("there is no modality named `{key}`; modalities are {}", quoted(&names)),
            ));
        }
    }
    let mut encoders = Vec::new();
    let mut encoded = Vec::new();
    for m in &env.modalities {
        let (enc, place): (Box<dyn EncoderConfig>, String) = match (config.encoders.get(&m.name), &config.encoder) {
            (Some(e), _) => (clone_config(e), format!("encoders.{}", m.name)),
            (None, Some(e)) => (clone_config(e), "encoder".into()),
            (None, None) => match m.frame {
                FrameShape::Image { .. } => (defaults::plugin(defaults::IMAGE_ENCODER), format!("encoders.{}", m.name)),
                FrameShape::Vector { .. } => {
                    (defaults::plugin(defaults::VECTOR_ENCODER), format!("encoders.{}", m.name))
                }
            },
        };
        encoded.push(enc.encoded(m).map_err(|e| e.within(&place))?);
        encoders.push(enc);
    }
    let global_dim = config.fusion.output_dim(&encoded).map_err(|e| e.within("fusion"))?;
    let value = ValueSpec {
        global: global_dim,
        locals: encoded.iter().map(|e| (e.name.clone(), e.latent)).collect(),
        action: env.action.dim(),
    };
    config.value.validate(&value).map_err(|e| e.within("value"))?;
    config.sac.validate().map_err(|(f, m)| InvalidConfig::new(format!("sac.{f}"), m))?;

    let valid = config.env.conditions();
    let conditions = if config.study.conditions.is_empty() {
        vec![config.env.default_condition()]
    } else {
        config.study.conditions.clone()
    };
    for (i, c) in conditions.iter().enumerate() {
        if !valid.contains(c) {
            return Err(InvalidConfig::new(
                format!("study.conditions[{i}]"),
                format!("unknown condition `{c}` for env `{}`; expected one of {}", env.name, quoted(&valid)),
            ));
        }
    }
    Ok(ResolvedVariant { name: name.to_string(), config, env, encoders, encoded, global_dim, value, conditions })
}

fn quoted<S: AsRef<str>>(names: &[S]) -> String {
    names.iter().map(|n| format!("`{}`", n.as_ref())).collect::<Vec<_>>().join(", ")
}
