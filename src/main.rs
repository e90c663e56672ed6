//! The `mmrl` command line: a thin layer over the library.

use anyhow::{Result, bail};
use clap::{Parser, Subcommand};
use mmrl::config::{Study, load_study};
use mmrl::engine::DeviceChoice;
use mmrl::plugin::registry::{self, PluginKind};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "mmrl", version, about = "Multi-modal visual RL: HAVE and its baselines as plugins")]
struct Cli {
    #[command(subcommand)]
    command: Command,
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
        Command::Validate { file, device } => {
            let device: DeviceChoice = device.parse()?;
            device.autodiff_device()?;
            let study = load_study(&file)?;
            print!("{}", describe(&study));
            Ok(())
        }
    }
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
    }
    let _ = writeln!(out, "runs (variant / condition / seed):");
    for r in &matrix {
        let _ = writeln!(out, "  #{:<3} {} / {} / {}", r.index, r.variant, r.condition, r.seed);
    }
    out
}
