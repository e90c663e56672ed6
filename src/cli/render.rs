//! `mmrl render`: PNGs, a contact sheet and a GIF of what an env's cameras see.

use super::args::RenderArgs;
use super::study::memory_budget;
use crate::config::load_study;
use crate::experiment::render::{RenderPlan, contact_sheet, render};
use crate::plugin::{EnvConfig, ModalityConfig};
use anyhow::{Result, bail};

/// Run `mmrl render`.
pub(super) fn render_command(a: RenderArgs) -> Result<()> {
    let needed = crate::experiment::memory::render_bytes_at(a.size, a.size);
    let (budget, source) = memory_budget(a.max_memory)?;
    if a.env.is_some() && needed > budget {
        use crate::experiment::memory::gib;
        bail!(
            "--size {}: the render buffers need about {}, more than the {} available ({source})",
            a.size,
            gib(needed),
            gib(budget)
        );
    }
    let (config, env, condition) = (a.config.clone(), a.env.clone(), a.condition.clone());
    let (env_cfg, modalities): (Box<dyn EnvConfig>, Vec<crate::plugin::ModalitySpec>) = match (config, env) {
        (Some(file), _) => {
            let study = load_study(&file)?;
            let v = &study.variants[0];
            (crate::config::resolve::clone_config(&v.config.env), v.env.modalities.clone())
        }
        (None, Some(name)) => {
            let table: toml::Table = toml::from_str(&format!("[env]\nkind = \"{name}\"\n"))?;
            let env: Box<dyn EnvConfig> = table["env"].clone().try_into().map_err(|e| {
                let e = e.to_string().replace('\n', " ");
                anyhow::anyhow!("--env {name}: {}; `mmrl list` shows the env plugins", e.trim())
            })?;
            let cameras: toml::Table = toml::from_str(&env.preview_cameras(a.size))?;
            let mods: Vec<Box<dyn ModalityConfig>> = cameras["modality"].clone().try_into()?;
            let specs: Vec<_> = mods.iter().map(|m| m.spec()).collect();
            env.validate(&specs).map_err(|e| anyhow::anyhow!("--env {name}: {e}"))?;
            let specs = env.spec(&specs).modalities;
            (env, specs)
        }
        (None, None) => bail!("say what to render: --config STUDY.toml or --env NAME (e.g. --env highway)"),
    };
    let conditions: Vec<String> = match condition {
        Some(list) => list.split(',').map(|c| c.trim().to_string()).filter(|c| !c.is_empty()).collect(),
        None if a.sheet => env_cfg.conditions(),
        None => vec![env_cfg.default_condition()],
    };
    let plan = RenderPlan {
        conditions,
        steps: a.steps,
        seed: a.seed,
        out: a.out.clone(),
        every_step: a.every_step,
        gif: a.gif,
    };
    let rows = render(env_cfg.as_ref(), &modalities, &plan)?;
    for (c, _) in &rows {
        println!("{c}: {}", a.out.join(c).display());
    }
    if a.sheet {
        let columns: Vec<String> = modalities.iter().filter(|m| m.is_image()).map(|m| m.name.clone()).collect();
        let path = a.out.join("sheet.png");
        contact_sheet(&rows, &columns, 2, &path)?;
        println!("contact sheet: {}", path.display());
    }
    Ok(())
}
