//! The `mmrl` command line: a thin layer over the library.

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use mmrl::config::{Study, load_study};
use mmrl::engine::DeviceChoice;
use mmrl::experiment::{TrainOptions, train};
use mmrl::plugin::registry::{self, PluginKind};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "mmrl", version, about = "Multi-modal visual RL: HAVE and its baselines as plugins")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// Where and how long runs go: shared by `train` and `run`.
#[derive(clap::Args)]
struct Placement {
    /// Environment steps per run (default: the study's `steps`).
    #[arg(long)]
    steps: Option<usize>,
    /// Root of run directories (default: the study's `output`).
    #[arg(long)]
    out: Option<PathBuf>,
    /// `cpu`, or `cuda` in a CUDA build.
    #[arg(long, default_value = "cpu")]
    device: String,
    /// Memory budget in GiB for the run's estimate (default: the machine's memory).
    #[arg(long)]
    max_memory: Option<f64>,
}

#[derive(Subcommand)]
enum Command {
    /// List every registered plugin, grouped by kind.
    List,
    /// Print a plugin's example TOML table.
    Example {
        /// The plugin's name (`have`, `conv4`, ...).
        name: String,
        /// Its kind, when the name exists in several kinds.
        #[arg(long)]
        kind: Option<String>,
    },
    /// Validate a study file and print its resolved matrix (variant x condition x seed).
    Validate {
        /// The study file.
        file: PathBuf,
        /// The device the study would run on (`cpu`, or `cuda` in a CUDA build).
        #[arg(long, default_value = "cpu")]
        device: String,
        /// Memory budget in GiB for the runs' estimate (default: the machine's memory).
        #[arg(long)]
        max_memory: Option<f64>,
    },
    /// Train one run of a study into its run directory.
    Train {
        /// The study file.
        file: PathBuf,
        /// Variant name (needed when the study has several).
        #[arg(long)]
        variant: Option<String>,
        /// Condition (default: the study's first).
        #[arg(long)]
        condition: Option<String>,
        /// Seed (default: the study's first seed).
        #[arg(long)]
        seed: Option<u64>,
        #[command(flatten)]
        placement: Placement,
        /// Continue from the run directory's checkpoint (a finished run is not rerun); without a
        /// checkpoint this is an error.
        #[arg(long)]
        resume: bool,
        /// Resume when there is a checkpoint, else start (what `mmrl run` asks of its runs).
        #[arg(long, hide = true)]
        resume_if_any: bool,
        /// Allow a seed outside the study's `first_seed .. first_seed + seeds` in the study's own
        /// output (with an explicit --out it is always allowed).
        #[arg(long)]
        any_seed: bool,
        /// Keep <run dir>/progress.txt current (what `mmrl run --jobs` reads for its display).
        #[arg(long, hide = true)]
        progress_file: bool,
    },
    /// Run every (variant, condition, seed) of a study: finished runs are skipped, partial ones
    /// resumed.
    Run {
        /// The study file.
        file: PathBuf,
        /// Parallel runs (processes), the cores split between them.
        #[arg(long, default_value_t = 1)]
        jobs: usize,
        /// Only runs matching every key=value (`variant=HAVE,condition=ClearNight`).
        #[arg(long)]
        only: Option<String>,
        /// Do not write the study's report at the end (array tasks: run `mmrl report` once after).
        #[arg(long)]
        no_report: bool,
        /// Only the I-th run of the matrix (for array jobs).
        #[arg(long)]
        index: Option<usize>,
        #[command(flatten)]
        placement: Placement,
    },
    /// Aggregate a study directory's runs into report.md, report.csv and plots.
    Report {
        /// The study directory (`<output>/<study>`).
        dir: PathBuf,
    },
    /// Evaluate a finished run's checkpoint with the deterministic mean action.
    Eval {
        /// The run directory (holding config.toml and checkpoint/).
        run_dir: PathBuf,
        /// Episodes to run.
        #[arg(long, default_value_t = 10)]
        episodes: usize,
        /// Condition (default: the run's own).
        #[arg(long)]
        condition: Option<String>,
        /// `cpu`, or `cuda` in a CUDA build.
        #[arg(long, default_value = "cpu")]
        device: String,
    },
    /// Write an sbatch array script: one task per run of the study (`mmrl run --index`).
    Slurm {
        /// The study file.
        file: PathBuf,
        /// Slurm partition.
        #[arg(long)]
        partition: Option<String>,
        /// Time limit per task (e.g. 12:00:00).
        #[arg(long)]
        time: Option<String>,
        /// GPUs per task (runs then use --device cuda).
        #[arg(long)]
        gpus_per_task: Option<usize>,
        /// CPU cores per task (also each run's thread count).
        #[arg(long, default_value_t = 2)]
        cpus_per_task: usize,
        /// Shared output root of the runs (default: the study's `output`).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Where to write the script (default: <out>/<study>/slurm/array.sbatch).
        #[arg(long)]
        script: Option<PathBuf>,
    },
    /// Write PNGs of what an env's cameras see (and, with --sheet, one contact sheet).
    Render {
        /// A study file: its env and modalities (first variant).
        #[arg(long, conflicts_with = "env")]
        config: Option<PathBuf>,
        /// A built-in env with default settings and rgb + events + depth cameras.
        #[arg(long)]
        env: Option<String>,
        /// Condition(s), comma-separated (default: every condition with --sheet, else the env's default).
        #[arg(long)]
        condition: Option<String>,
        /// Env steps after reset.
        #[arg(long, default_value_t = 40)]
        steps: usize,
        /// Episode seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Image side for --env (pixels).
        #[arg(long, default_value_t = 128)]
        size: usize,
        /// Output directory.
        #[arg(long, default_value = "renders")]
        out: PathBuf,
        /// Also write `sheet.png`: a row per condition, a column per sensor.
        #[arg(long)]
        sheet: bool,
        /// Write every step's PNGs, not only the last step's.
        #[arg(long)]
        every_step: bool,
        /// Also write <out>/<condition>/episode.gif: the cameras side by side, every step, 20 Hz.
        #[arg(long)]
        gif: bool,
        /// Memory budget in GiB for the render buffers (default: the machine's memory).
        #[arg(long)]
        max_memory: Option<f64>,
    },
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::List => list(),
        Command::Example { name, kind } => example(&name, kind.as_deref()),
        Command::Validate { file, device, max_memory } => {
            let device: DeviceChoice = device.parse()?;
            device.autodiff_device()?;
            let study = load_runnable(&file)?;
            print!("{}", describe(&study));
            check_memory(&study, max_memory)
        }
        Command::Train {
            file,
            variant,
            condition,
            seed,
            placement: Placement { steps, out, device, max_memory },
            resume,
            resume_if_any,
            any_seed,
            progress_file,
        } => {
            let device = device.parse::<DeviceChoice>()?.autodiff_device()?;
            check_steps(steps)?;
            let study = load_runnable(&file)?;
            check_memory(&study, max_memory)?;
            let v = pick_variant(&study, variant.as_deref())?;
            let condition = match condition {
                Some(c) if v.conditions.contains(&c) => c,
                Some(c) => {
                    bail!("variant `{}` has no condition `{c}`; its conditions are {}", v.name, v.conditions.join(", "))
                }
                None => v.conditions[0].clone(),
            };
            let (first, count) = (study.settings.first_seed, study.settings.seeds as u64);
            let seed = seed.unwrap_or(first);
            // Into the study's own output a foreign seed would join the study's runs (and its
            // report); elsewhere (an explicit --out) it stands alone.
            if !any_seed && out.is_none() && !(first..first + count).contains(&seed) {
                bail!(
                    "--seed {seed} is outside the study's seeds {first}..={} (study.seeds = {count}, first_seed = {first}); \
                     pass --any-seed to train it into the study's output anyway, or --out for a separate directory",
                    first + count - 1
                );
            }
            let out_root = out.unwrap_or_else(|| PathBuf::from(&study.settings.output));
            let dir = mmrl::experiment::run_dir(&out_root, &study.settings.name, &v.name, &condition, seed);
            let checkpointed = mmrl::experiment::checkpoint::has_checkpoint(&dir);
            if !resume && !resume_if_any {
                if dir.join("summary.json").is_file() {
                    bail!(
                        "{} holds a finished run (summary.json); pass --resume to keep it (a finished run is not \
                         rerun), or choose another --out",
                        dir.display()
                    );
                }
                if checkpointed {
                    bail!(
                        "{} holds a partial run with a checkpoint; pass --resume to continue it, or choose another --out",
                        dir.display()
                    );
                }
            }
            if resume && !checkpointed {
                let stale = if dir.join("checkpoint.new").exists() {
                    " (checkpoint.new/ is an unfinished write, not a checkpoint)"
                } else {
                    ""
                };
                bail!(
                    "--resume: {} has no checkpoint to resume{stale}; run without --resume to start it",
                    dir.display()
                );
            }
            let resume = resume || resume_if_any;
            let opts = TrainOptions { steps, out_root, device, progress: true, resume, progress_file };
            let summary = train(&study, v, &condition, seed, &opts)?;
            println!(
                "{}: final eval return {:.2} +- {:.2} over {} episodes ({} steps, {:.0} s)",
                summary.dir.display(),
                summary.final_eval.mean_return,
                summary.final_eval.std_return,
                summary.final_eval.returns.len(),
                summary.steps,
                summary.seconds
            );
            Ok(())
        }
        Command::Run { file, jobs, only, index, placement, no_report } => {
            run_study(&file, jobs, only.as_deref(), index, placement, !no_report)
        }
        Command::Slurm { file, partition, time, gpus_per_task, cpus_per_task, out, script } => {
            use mmrl::experiment::slurm::{SlurmOptions, sbatch_script};
            let study = load_runnable(&file)?;
            let root = out.unwrap_or_else(|| PathBuf::from(&study.settings.output));
            let opts = SlurmOptions { partition, time, gpus_per_task, cpus_per_task };
            let exe = std::env::current_exe()?;
            let text = sbatch_script(&study, &file, &root, &exe, &opts)?;
            let path = script.unwrap_or_else(|| root.join(&study.settings.name).join("slurm").join("array.sbatch"));
            if let Some(dir) = path.parent() {
                std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
            }
            mmrl::engine::checkpoint::write_atomically(&path, text.as_bytes())
                .with_context(|| format!("cannot write {}", path.display()))?;
            let q = mmrl::experiment::slurm::shell_quote;
            let study_dir = std::path::absolute(root.join(&study.settings.name))?;
            println!("wrote {} ({} array tasks)", path.display(), study.matrix().len());
            println!("submit it:        sbatch {}", q(&std::path::absolute(&path)?.display().to_string()));
            println!("when it finishes: mmrl report {}", q(&study_dir.display().to_string()));
            Ok(())
        }
        Command::Render { config, env, condition, steps, seed, size, out, sheet, every_step, gif, max_memory } => {
            let needed = mmrl::experiment::memory::render_bytes_at(size, size);
            let budget = memory_budget(max_memory)?;
            if env.is_some() && needed > budget {
                use mmrl::experiment::memory::gib;
                bail!(
                    "--size {size}: the render buffers need about {}, more than the {} available (--max-memory)",
                    gib(needed),
                    gib(budget)
                );
            }
            render(config, env, condition, RenderArgs { steps, seed, size, out, sheet, every_step, gif })
        }
        Command::Report { dir } => {
            let files = mmrl::experiment::report::write_report(&dir).map_err(anyhow::Error::msg)?;
            for f in files {
                println!("{}", f.display());
            }
            Ok(())
        }
        Command::Eval { run_dir, episodes, condition, device } => {
            let device = device.parse::<DeviceChoice>()?.autodiff_device()?;
            if episodes == 0 {
                bail!("--episodes must be at least 1");
            }
            let r = evaluate_run(&run_dir, episodes, condition.as_deref(), &device)?;
            println!(
                "{}: eval return {:.2} +- {:.2} over {} episodes",
                run_dir.display(),
                r.mean_return,
                r.std_return,
                r.returns.len()
            );
            Ok(())
        }
    }
}

fn run_study(
    file: &std::path::Path,
    jobs: usize,
    only: Option<&str>,
    index: Option<usize>,
    Placement { steps, out, device, max_memory }: Placement,
    report: bool,
) -> Result<()> {
    let device = device.as_str();
    if jobs == 0 {
        bail!("--jobs must be at least 1");
    }
    check_steps(steps)?;
    use mmrl::experiment::study_runner::{RunState, at_index, filter, plan};
    let device_choice: DeviceChoice = device.parse()?;
    let torch_device = device_choice.autodiff_device()?;
    let study = load_runnable(file)?;
    check_memory(&study, max_memory)?;
    let root = out.unwrap_or_else(|| PathBuf::from(&study.settings.output));
    let mut runs = study.matrix();
    if let Some(i) = index {
        runs = at_index(runs, i)?;
    }
    if let Some(o) = only {
        runs = filter(runs, o)?;
    }
    let planned = plan(&study, runs, &root, steps)?;
    let total = planned.len();
    let todo: Vec<_> = planned.into_iter().filter(|p| p.state != RunState::Done).collect();
    eprintln!(
        "study `{}`: {total} run(s), {} already done, {} to run",
        study.settings.name,
        total - todo.len(),
        todo.len()
    );
    let mut failures = Vec::new();
    if jobs <= 1 {
        for (k, p) in todo.iter().enumerate() {
            let v = study.variant(&p.spec.variant).expect("matrix variants exist");
            eprintln!(
                "[run {}/{}] {} / {} / seed {}",
                k + 1,
                todo.len(),
                p.spec.variant,
                p.spec.condition,
                p.spec.seed
            );
            let opts = TrainOptions {
                steps,
                out_root: root.clone(),
                device: torch_device.clone(),
                progress: true,
                resume: true,
                progress_file: false,
            };
            if let Err(e) = train(&study, v, &p.spec.condition, p.spec.seed, &opts) {
                eprintln!("error: {}/{}/seed-{}: {e}", p.spec.variant, p.spec.condition, p.spec.seed);
                failures.push(p.dir.display().to_string());
            }
        }
    } else {
        let exe = std::env::current_exe()?;
        let settings = mmrl::experiment::parallel::ChildSettings {
            exe: &exe,
            study_file: file,
            root: &root,
            steps,
            device,
            steps_per_run: steps.unwrap_or(study.settings.steps),
        };
        failures = mmrl::experiment::parallel::run_parallel(&todo, jobs, &settings)?;
    }
    if !failures.is_empty() {
        bail!("{} run(s) failed:\n  {}", failures.len(), failures.join("\n  "));
    }
    if !report {
        return Ok(());
    }
    let study_dir = root.join(&study.settings.name);
    match mmrl::experiment::report::write_report(&study_dir) {
        Ok(_) => eprintln!("report: {}", study_dir.join("report.md").display()),
        Err(e) => eprintln!("no report written: {e}"),
    }
    Ok(())
}

struct RenderArgs {
    steps: usize,
    seed: u64,
    size: usize,
    out: PathBuf,
    sheet: bool,
    every_step: bool,
    gif: bool,
}

fn render(config: Option<PathBuf>, env: Option<String>, condition: Option<String>, a: RenderArgs) -> Result<()> {
    use mmrl::experiment::render::{RenderPlan, contact_sheet, render};
    use mmrl::plugin::{EnvConfig, ModalityConfig};
    let (env_cfg, modalities): (Box<dyn EnvConfig>, Vec<mmrl::plugin::ModalitySpec>) = match (config, env) {
        (Some(file), _) => {
            let study = load_study(&file)?;
            let v = &study.variants[0];
            (mmrl::config::resolve::clone_config(&v.config.env), v.env.modalities.clone())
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

/// A study file that this build can run: every variant's env is available (a `dmc` study in a
/// build without the `mujoco` feature is refused here, not when training starts).
fn load_runnable(file: &std::path::Path) -> Result<Study> {
    let study = load_study(file)?;
    for v in &study.variants {
        if let Some(why) = v.config.env.unavailable() {
            bail!("{}: variant `{}`: {why}", file.display(), v.name);
        }
    }
    Ok(study)
}

/// The memory budget: `--max-memory` GiB, else the machine's memory.
fn memory_budget(max_memory: Option<f64>) -> Result<u64> {
    match max_memory {
        Some(g) if g.is_finite() && g > 0.0 => Ok((g * f64::from(1u32 << 30)) as u64),
        Some(g) => bail!("--max-memory must be a positive number of GiB, got {g}"),
        None => Ok(mmrl::experiment::memory::machine_memory().unwrap_or(u64::MAX)),
    }
}

/// Refuse a study whose memory estimate (any variant) exceeds the budget.
fn check_memory(study: &Study, max_memory: Option<f64>) -> Result<()> {
    let budget = memory_budget(max_memory)?;
    for v in &study.variants {
        mmrl::experiment::memory::check(&v.name, &mmrl::experiment::memory::estimate(v), budget)
            .map_err(|e| anyhow::anyhow!("{}: {e}", study.path.display()))?;
    }
    Ok(())
}

/// A `--steps` override must pass the same check as the file's `steps`.
fn check_steps(steps: Option<usize>) -> Result<()> {
    if steps == Some(0) {
        bail!("--steps must be at least 1 (as study.steps)");
    }
    Ok(())
}

fn pick_variant<'a>(study: &'a Study, name: Option<&str>) -> Result<&'a mmrl::config::ResolvedVariant> {
    let names: Vec<&str> = study.variants.iter().map(|v| v.name.as_str()).collect();
    match name {
        Some(n) => {
            study.variant(n).ok_or_else(|| anyhow::anyhow!("no variant `{n}`; variants are {}", names.join(", ")))
        }
        None if study.variants.len() == 1 => Ok(&study.variants[0]),
        None => bail!("the study has several variants; pick one with --variant ({})", names.join(", ")),
    }
}

fn evaluate_run(
    dir: &std::path::Path,
    episodes: usize,
    condition: Option<&str>,
    device: &burn::tensor::Device,
) -> Result<mmrl::experiment::EvalResult> {
    let config = dir.join("config.toml");
    let study = load_study(&config).context("the run directory's config.toml")?;
    let v = &study.variants[0];
    let seed: u64 = dir
        .file_name()
        .and_then(|n| n.to_str())
        .and_then(|n| n.strip_prefix("seed-"))
        .and_then(|n| n.parse().ok())
        .unwrap_or(study.settings.first_seed);
    let condition = match condition {
        Some(c) => c.to_string(),
        None => dir.parent().and_then(|p| p.file_name()).and_then(|n| n.to_str()).unwrap_or("default").to_string(),
    };
    let valid = v.config.env.conditions();
    if !valid.contains(&condition) {
        bail!("condition `{condition}` is not one of {}", valid.join(", "));
    }
    let mut agent = mmrl::sac::Agent::new(v, seed, device)?;
    let (state, params) = mmrl::experiment::checkpoint::load_verified_params(dir)?;
    if let Some(bad) = params.iter().find(|t| t.values.iter().any(|x| !x.is_finite())) {
        bail!(
            "{}: parameter `{}` holds NaN or infinite values; the network cannot be evaluated",
            dir.display(),
            bad.name
        );
    }
    if !state.finished {
        eprintln!(
            "note: {} is a partial run (checkpoint at step {} of {}); evaluating that checkpoint",
            dir.display(),
            state.step,
            study.settings.steps
        );
    }
    agent.load_params(params)?;
    let specs: Vec<_> = v.config.modality.iter().map(|m| m.spec()).collect();
    let mut env = v.config.env.build(&specs, &condition)?;
    Ok(mmrl::experiment::evaluate(&mut agent, env.as_mut(), episodes, seed, 0))
}

fn list() -> Result<()> {
    for kind in PluginKind::ALL {
        let plugins = registry::plugins_of(kind);
        println!("{kind}");
        let width = plugins.iter().map(|p| p.name.len()).max().unwrap_or(0);
        for p in plugins {
            println!("  {:width$}  {}", p.name, p.summary);
        }
    }
    Ok(())
}

fn example(name: &str, kind: Option<&str>) -> Result<()> {
    let mut found = registry::find(name);
    if let Some(kind) = kind {
        let Some(k) = PluginKind::ALL.into_iter().find(|k| k.section() == kind) else {
            let kinds: Vec<&str> = PluginKind::ALL.iter().map(|k| k.section()).collect();
            bail!("unknown plugin kind `{kind}`; expected one of {}", kinds.join(", "));
        };
        found.retain(|p| p.kind == k);
    }
    match found.as_slice() {
        [p] => {
            println!("# [{}] {} — {}", p.kind, p.name, p.summary);
            print!("{}", p.example);
            Ok(())
        }
        [] => {
            let names: Vec<String> = registry::plugins().iter().map(|p| format!("{} ({})", p.name, p.kind)).collect();
            bail!("no plugin named `{name}`; registered plugins: {}", names.join(", "))
        }
        many => {
            let kinds: Vec<String> = many.iter().map(|p| p.kind.to_string()).collect();
            bail!("`{name}` names plugins of several kinds ({}); pick one with --kind", kinds.join(", "))
        }
    }
}

fn describe(study: &Study) -> String {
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
        let items = mmrl::experiment::memory::estimate(v);
        let total = items.iter().map(|i| i.bytes).fold(0u64, u64::saturating_add);
        let parts: Vec<String> =
            items.iter().map(|i| format!("{} {}", i.name, mmrl::experiment::memory::gib(i.bytes))).collect();
        let _ = writeln!(out, "  memory: about {} ({})", mmrl::experiment::memory::gib(total), parts.join(", "));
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
