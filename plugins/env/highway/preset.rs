//! `[env] preset = "..."`: named tasks of the highway, each a table of `[env]` values written in
//! `presets/<name>.toml` and laid *under* the study's own `[env]` table when it is read, so that
//! every key the study (or a variant) sets wins over the preset's.
//!
//! The expansion happens in [`HighwayConfig`](crate::HighwayConfig)'s `Deserialize`, so every
//! way of reading a config (a study file, a run's `config.toml`, a library caller's
//! `toml::from_str`) gets it; a run's `config.toml` records the preset's name beside the values
//! it resolved to, and reading it again changes nothing (every key the preset names is set).

use serde::{Deserialize, Serialize};

/// A named highway task.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TaskPreset {
    /// A task on which seeing pays within a CPU budget (docs/guides/simulator.md, "The
    /// `perception` task"): three lanes, dense slow traffic, a raised camera tilted down onto
    /// the road, and action repeat 8.
    Perception,
}

impl TaskPreset {
    /// Every preset, in the order `mmrl list` and the errors name them.
    pub const ALL: [TaskPreset; 1] = [TaskPreset::Perception];

    /// The preset's name in configs.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Perception => "perception",
        }
    }

    /// The preset's `[env]` values as written (TOML, with the comments that say why).
    pub fn source(self) -> &'static str {
        match self {
            Self::Perception => include_str!("presets/perception.toml"),
        }
    }

    /// The preset's `[env]` values.
    pub fn table(self) -> toml::Table {
        toml::from_str(self.source()).expect("a built-in preset parses (tested)")
    }

    /// `env` (a study's `[env]` table) laid over this preset: tables merge key by key, every
    /// other value set in `env` replaces the preset's.
    pub fn under(self, env: toml::Table) -> toml::Table {
        mmrl_env::presets::lay_under(self.table(), env)
    }
}

/// Lay the preset named in `env` (its `preset` key, if any) under `env`; an unknown name is an
/// error (the message for the key `preset`) that lists the presets.
pub fn expand(env: toml::Table) -> Result<toml::Table, String> {
    let Some(name) = env.get("preset") else { return Ok(env) };
    let preset = mmrl_env::presets::find(&TaskPreset::ALL, name, TaskPreset::as_str, "highway")?;
    Ok(preset.under(env))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::HighwayConfig;

    #[test]
    fn every_preset_parses_validates_and_names_only_known_keys() {
        for preset in TaskPreset::ALL {
            let text = format!("preset = \"{}\"", preset.as_str());
            let cfg: HighwayConfig = toml::from_str(&text).expect("the preset is a valid [env]");
            assert_eq!(cfg.preset, Some(preset));
            // Every key the preset names lands in the config: serialising it back holds the
            // preset's values.
            let back = toml::Table::try_from(&cfg).unwrap();
            fn contained(path: &str, p: &toml::Table, t: &toml::Table) {
                for (k, v) in p {
                    let here = format!("{path}.{k}");
                    match (v, t.get(k)) {
                        (toml::Value::Table(pv), Some(toml::Value::Table(tv))) => contained(&here, pv, tv),
                        (toml::Value::Float(a), Some(toml::Value::Float(b))) => {
                            assert!((*a as f32 - *b as f32).abs() == 0.0, "{here}: {a} vs {b}")
                        }
                        (pv, tv) => assert_eq!(Some(pv), tv, "{here}"),
                    }
                }
            }
            contained("env", &preset.table(), &back);
        }
    }

    #[test]
    fn the_study_wins_over_the_preset_key_by_key() {
        let cfg: HighwayConfig =
            toml::from_str("preset = \"perception\"\naction_repeat = 2\n[camera]\nfov = 70.0\n").unwrap();
        let preset: HighwayConfig = toml::from_str("preset = \"perception\"").unwrap();
        assert_eq!(cfg.action_repeat, 2);
        assert_eq!(cfg.camera.fov, 70.0);
        // The rest of the preset's camera stays.
        assert_eq!(cfg.camera.pitch, preset.camera.pitch);
        assert_eq!(cfg.camera.mount_height, preset.camera.mount_height);
        assert_eq!(cfg.road.lanes, preset.road.lanes);
    }

    #[test]
    fn a_resolved_config_reads_back_to_itself() {
        let cfg: HighwayConfig = toml::from_str("preset = \"perception\"\nepisode_length = 600").unwrap();
        let text = toml::to_string(&cfg).unwrap();
        let again: HighwayConfig = toml::from_str(&text).unwrap();
        assert_eq!(toml::to_string(&again).unwrap(), text);
    }

    #[test]
    fn an_unknown_preset_is_refused_with_the_names() {
        let err = toml::from_str::<HighwayConfig>("preset = \"sunny\"").unwrap_err().to_string();
        assert!(err.contains("preset") && err.contains("`perception`") && err.contains("sunny"), "{err}");
    }

    #[test]
    fn errors_name_the_key_inside_the_table() {
        let err = toml::from_str::<HighwayConfig>("[traffic]\npreset = \"rush\"").unwrap_err().to_string();
        assert!(err.contains("traffic.preset: unknown variant `rush`"), "{err}");
        let (path, message) = HighwayConfig::from_table(toml::from_str("episode_lenght = 3").unwrap()).unwrap_err();
        assert_eq!(path, "episode_lenght");
        assert!(
            message.contains("unknown field `episode_lenght`") && message.contains("`episode_length`"),
            "{message}"
        );
        let (path, _) =
            HighwayConfig::from_table(toml::from_str("preset = \"perception\"\n[camera]\nfov = \"wide\"").unwrap())
                .unwrap_err();
        assert_eq!(path, "camera.fov");
    }

    #[test]
    fn without_a_preset_nothing_changes() {
        let plain: HighwayConfig = toml::from_str("").unwrap();
        assert_eq!(plain.preset, None);
        assert!(!toml::Table::try_from(&plain).unwrap().contains_key("preset"));
    }
}
