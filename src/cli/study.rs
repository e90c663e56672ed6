//! Checks shared by the subcommands that load a study: runnable in this build, memory, steps,
//! the variant asked for.

use crate::config::{BudgetError, MAX_STEPS, ResolvedVariant, Study, load_study};
use anyhow::{Result, bail};

/// A study file that this build can run: every variant's env is available (a `dmc` study in a
/// build without the `mujoco` feature is refused here, not when training starts).
pub(super) fn load_runnable(file: &std::path::Path) -> Result<Study> {
    let study = load_study(file)?;
    for v in &study.variants {
        if let Some(why) = v.config.env.unavailable() {
            bail!("{}: variant `{}`: {why}", file.display(), v.name);
        }
    }
    Ok(study)
}

/// The memory budget and where it comes from: `--max-memory` GiB, else the smallest of the
/// machine's memory, `ulimit -v` and the cgroup's limit.
pub(super) fn memory_budget(max_memory: Option<f64>) -> Result<(u64, &'static str)> {
    match max_memory {
        Some(g) if g.is_finite() && g > 0.0 => Ok(((g * f64::from(1u32 << 30)) as u64, "--max-memory")),
        Some(g) => bail!("--max-memory must be a positive number of GiB, got {g}"),
        None => Ok(crate::experiment::memory::memory_limit().unwrap_or((u64::MAX, "no known limit"))),
    }
}

/// Refuse a study whose memory estimate (any variant) exceeds the budget.
pub(super) fn check_memory(study: &Study, max_memory: Option<f64>) -> Result<()> {
    let (budget, source) = memory_budget(max_memory)?;
    for v in &study.variants {
        crate::experiment::memory::check_against(&v.name, &crate::experiment::memory::estimate(v), budget, source)
            .map_err(|e| anyhow::anyhow!("{}: {e}", study.path.display()))?;
    }
    Ok(())
}

/// A `--steps` override passes the check the file's `steps` passed (`SacConfig::check_budget`),
/// for every variant, before any run starts.
pub(super) fn check_steps(study: &Study, steps: Option<usize>) -> Result<()> {
    let Some(steps) = steps else { return Ok(()) };
    for v in &study.variants {
        match v.config.sac.check_budget(steps) {
            Ok(()) => {}
            Err(BudgetError::Zero) => bail!("--steps must be at least 1 (as study.steps)"),
            Err(BudgetError::TooLarge(n)) => bail!("--steps must be at most {MAX_STEPS} (as study.steps), got {n}"),
            Err(BudgetError::InsideWarmUp { init_steps, .. }) => bail!(
                "--steps {steps}: variant `{}` takes {init_steps} random steps first (sac.init_steps), so its \
                 runs would end before their first update; give more steps",
                v.name
            ),
        }
    }
    Ok(())
}

/// The variant named `name`, or the only one.
pub(super) fn pick_variant<'a>(study: &'a Study, name: Option<&str>) -> Result<&'a ResolvedVariant> {
    let names: Vec<&str> = study.variants.iter().map(|v| v.name.as_str()).collect();
    match name {
        Some(n) => {
            study.variant(n).ok_or_else(|| anyhow::anyhow!("no variant `{n}`; variants are {}", names.join(", ")))
        }
        None if study.variants.len() == 1 => Ok(&study.variants[0]),
        None => bail!("the study has several variants; pick one with --variant ({})", names.join(", ")),
    }
}
