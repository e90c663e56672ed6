//! `mmrl validate`'s description of a resolved study.

use crate::config::Study;

/// The resolved study: every variant's env, modalities, encoders, fusion, value estimator and
/// memory estimate, then the run matrix.
pub(super) fn describe(study: &Study) -> String {
    use std::fmt::Write;
    let s = &study.settings;
    let matrix = study.matrix();
    let mut out = String::new();
    let _ = writeln!(
        out,
        "study `{}` ({}): {} variant(s), {} seed(s) from {}, {} steps per run, {} run(s) -> {}/{}",
        s.name,
        study.path.display(),
        study.variants.len(),
        s.seeds,
        s.first_seed,
        s.steps,
        matrix.len(),
        s.output,
        s.name
    );
    for v in &study.variants {
        let env = &v.env;
        let _ = writeln!(out, "variant {}", v.name);
        let bounds: Vec<String> =
            env.action.low.iter().zip(&env.action.high).map(|(l, h)| format!("[{l}, {h}]")).collect();
        let _ = writeln!(
            out,
            "  env {}: |A| = {} {}, {} steps per episode, conditions {}",
            env.name,
            env.action.dim(),
            bounds.join(" x "),
            env.episode_length,
            v.conditions.join(", ")
        );
        for ((m, enc), e) in env.modalities.iter().zip(&v.encoders).zip(&v.encoded) {
            let [c, h, w] = m.observation_shape();
            let _ = writeln!(
                out,
                "  modality {} ({}): input [{c}, {h}, {w}] -> encoder {} -> map {:?} -> latent {}",
                m.name,
                m.kind,
                enc.typetag_name(),
                e.map,
                e.latent
            );
        }
        let _ = writeln!(out, "  fusion {} -> f^g width {}", v.config.fusion.typetag_name(), v.global_dim);
        let _ = writeln!(out, "  value {} on (f^g, {{f^M_i}}, a)", v.config.value.typetag_name());
        let sac = &v.config.sac;
        let schedule = match sac.schedule {
            crate::config::UpdateSchedule::Paper => {
                "paper (critic step, then a separate encoder step on the aux losses, then the actor on re-encoded features)"
            }
            crate::config::UpdateSchedule::Fused => "fused (one encoder pass and one backward for critic + aux losses)",
        };
        let _ = writeln!(out, "  update schedule {schedule}");
        if let Some(preset) = sac.preset {
            let _ = writeln!(out, "{}", preset_lines(preset, &v.config.sac, v.config.fusion.typetag_name()));
        }
        let mut aux = Vec::new();
        if sac.aux.transition_global {
            aux.push("global transition".to_string());
        }
        if v.runs_local_transitions() {
            aux.push("per-modality transitions".to_string());
        }
        if sac.aux.reward {
            aux.push("reward".to_string());
        }
        let aux = if aux.is_empty() { "none".to_string() } else { aux.join(", ") };
        let _ = writeln!(out, "  aux losses: {aux}");
        if sac.aux.transition_local && !v.runs_local_transitions() {
            let _ = writeln!(
                out,
                "    per-modality transitions skipped: fusion {} and value {} read no per-modality latent",
                v.config.fusion.typetag_name(),
                v.config.value.typetag_name()
            );
        }
        let items = crate::experiment::memory::estimate(v);
        let total = items.iter().map(|i| i.bytes).fold(0u64, u64::saturating_add);
        let parts: Vec<String> =
            items.iter().map(|i| format!("{} {}", i.name, crate::experiment::memory::gib(i.bytes))).collect();
        let _ = writeln!(out, "  memory: about {} ({})", crate::experiment::memory::gib(total), parts.join(", "));
        if v.config.sac.is_random() {
            let _ = writeln!(out, "  policy random: uniform actions in training and evaluation, no updates");
        }
    }
    let _ = writeln!(out, "runs (variant / condition / seed):");
    for r in &matrix {
        let _ = writeln!(out, "  #{:<3} {} / {} / {}", r.index, r.variant, r.condition, r.seed);
    }
    out
}

/// What `[sac] preset` set, each key with the value it resolved to (a key the study set beside
/// the preset says so), then what the preset means outside `[sac]` and whether this variant
/// follows it.
fn preset_lines(preset: crate::config::SacPreset, sac: &crate::config::SacConfig, fusion: &str) -> String {
    // Serialised configs leave out keys at the values that keep old runs' text: a key absent from
    // both the resolved config and the preset's own resolution has the preset's value.
    let resolved = toml::Table::try_from(sac).unwrap_or_default();
    let own: crate::config::SacConfig = preset.table().try_into().unwrap_or_default();
    let own = toml::Table::try_from(own).unwrap_or_default();
    let mut lines = vec![format!("  [sac] preset {} sets:", preset.as_str())];
    fn walk(path: &str, preset: &toml::Table, resolved: &toml::Table, own: &toml::Table, lines: &mut Vec<String>) {
        for (key, value) in preset {
            let here = if path.is_empty() { key.clone() } else { format!("{path}.{key}") };
            match (value, resolved.get(key), own.get(key)) {
                (toml::Value::Table(p), Some(toml::Value::Table(r)), o) => {
                    let o = o.and_then(toml::Value::as_table).cloned().unwrap_or_default();
                    walk(&here, p, r, &o, lines);
                }
                (_, now, own) => {
                    let same = now == own;
                    let shown = now.map_or_else(|| "its default".to_string(), ToString::to_string);
                    let note =
                        if same { String::new() } else { format!(" (set by the study; the preset's is {value})") };
                    lines.push(format!("    {here} = {}{note}", if same { value.to_string() } else { shown }));
                }
            }
        }
    }
    walk("", &preset.table(), &resolved, &own, &mut lines);
    let follows =
        if fusion == "concat" { "as this variant's".to_string() } else { format!("this variant's is `{fusion}`") };
    lines.push(format!("    {}; {follows}", preset.outside_sac()));
    lines.join("\n")
}
