//! `[sac] preset = "..."`: named bundles of `[sac]` values, each written in
//! `presets/<name>.toml` and laid *under* the study's own `[sac]` table when the study is read
//! ([`crate::config::parse_study`]), so every key the study (or a variant) sets wins over the
//! preset's. A run's `config.toml` records the preset's name beside the values it resolved to;
//! reading it again changes nothing.

use serde::{Deserialize, Serialize};

/// A named bundle of `[sac]` settings.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SacPreset {
    /// The authors' released update (every behaviour that is not a crash; docs/guides/fidelity.md,
    /// "The released algorithm").
    Released,
}

impl SacPreset {
    /// Every preset, in the order the errors name them.
    pub const ALL: [SacPreset; 1] = [SacPreset::Released];

    /// The preset's name in configs.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Released => "released",
        }
    }

    /// The preset's `[sac]` values as written (TOML, with the comments that say where each
    /// comes from).
    pub fn source(self) -> &'static str {
        match self {
            Self::Released => include_str!("presets/released.toml"),
        }
    }

    /// The preset's `[sac]` values.
    pub fn table(self) -> toml::Table {
        toml::from_str(self.source()).expect("a built-in preset parses (tested)")
    }

    /// What the preset sets outside `[sac]`, said by `mmrl validate`: the released code's f^g is
    /// the concatenation of the per-modality latents.
    pub fn outside_sac(self) -> &'static str {
        match self {
            Self::Released => {
                "f^g: the released code concatenates the latents ([fusion] kind = \"concat\", the default when a \
                 study omits [fusion])"
            }
        }
    }
}

/// Lay the preset that a study's `[sac]` table names (its `preset` key) under that table, in
/// place; `Ok(false)` when it names none. An unknown name is an error `(place, message)` that
/// lists the presets.
pub fn expand_in_study(study: &mut toml::Table) -> Result<bool, (String, String)> {
    let Some(toml::Value::Table(sac)) = study.get("sac") else { return Ok(false) };
    let Some(name) = sac.get("preset") else { return Ok(false) };
    let preset = mmrl_env::presets::find(&SacPreset::ALL, name, SacPreset::as_str, "[sac]")
        .map_err(|message| ("sac.preset".to_string(), message))?;
    let Some(toml::Value::Table(sac)) = study.remove("sac") else { unreachable!("checked above") };
    study.insert("sac".into(), toml::Value::Table(mmrl_env::presets::lay_under(preset.table(), sac)));
    Ok(true)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::SacConfig;

    fn with_preset(sac: &str) -> SacConfig {
        expanded(toml::from_str(sac).unwrap())
    }

    fn expanded(sac: toml::Table) -> SacConfig {
        let mut study = toml::Table::new();
        study.insert("sac".into(), toml::Value::Table(sac));
        assert!(expand_in_study(&mut study).unwrap());
        study["sac"].clone().try_into().unwrap()
    }

    #[test]
    fn every_preset_parses_validates_and_names_only_known_keys() {
        for preset in SacPreset::ALL {
            let cfg: SacConfig = preset.table().try_into().expect("the preset is a valid [sac]");
            cfg.validate().unwrap();
            let expanded = with_preset(&format!("preset = \"{}\"", preset.as_str()));
            assert_eq!(expanded.preset, Some(preset));
        }
    }

    #[test]
    fn the_study_wins_over_the_preset_key_by_key() {
        let cfg = with_preset("preset = \"released\"\nreplay_capacity = 5000\naux = { hidden = 64 }");
        assert_eq!(cfg.replay_capacity, 5000);
        assert_eq!(cfg.aux.hidden, 64);
        // The rest of the preset's aux table stays.
        assert_eq!(cfg.aux.init, crate::engine::LinearInit::Pytorch);
        assert_eq!(cfg.actor_update_every, 2);
    }

    #[test]
    fn a_resolved_config_reads_back_to_itself() {
        let cfg = with_preset("preset = \"released\"");
        let text = toml::to_string(&cfg).unwrap();
        let again = expanded(toml::Table::try_from(&cfg).unwrap());
        assert_eq!(toml::to_string(&again).unwrap(), text);
    }

    #[test]
    fn an_unknown_preset_is_refused_with_the_names() {
        let mut study: toml::Table = toml::from_str("[sac]\npreset = \"faithful\"").unwrap();
        let (place, message) = expand_in_study(&mut study).unwrap_err();
        assert_eq!(place, "sac.preset");
        assert!(message.contains("faithful") && message.contains("`released`"), "{message}");
    }

    #[test]
    fn without_a_preset_nothing_changes() {
        let mut study: toml::Table = toml::from_str("[sac]\nbatch_size = 4").unwrap();
        let before = study.clone();
        assert!(!expand_in_study(&mut study).unwrap());
        assert_eq!(study, before);
    }
}
