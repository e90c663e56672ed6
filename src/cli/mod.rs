//! The `mmrl` command line as a library entry point.
//!
//! `src/main.rs` is one call to [`main`]; a plugin crate gets the whole CLI (every subcommand,
//! with its own plugins registered) from a binary of two lines:
//!
//! ```ignore
//! use my_plugins as _; // links the crate, so its `inventory` registrations are kept
//! fn main() -> std::process::ExitCode { mmrl::cli::main() }
//! ```
//!
//! `mmrl run --jobs N` and the Slurm scripts re-invoke the current executable, so their runs see
//! the same plugins.
//!
//! Files: [`args`] (clap), `request` (a study command's overrides checked once, before any run),
//! `train`, `run`, `eval` (+ `--gif`), `status`, `render`, `plan` (seeds planned from a pilot), `plugins`
//! (list / example / check), `describe` (`validate`'s text), `sequential` (`run
//! --until-decided`: seeds in stages, looks, report), `slurm` (the array script, and
//! `--until-decided` as Slurm jobs), `study` (the checks every study command
//! shares: runnable here, memory budget, `--steps`, variant choice), `duration` (`45s` / `90m` /
//! `2h` arguments).

pub mod args;
mod describe;
mod duration;
mod eval;
mod plan;
mod plugins;
mod render;
mod request;
mod run;
mod sequential;
mod slurm;
mod status;
mod study;
mod train;

use anyhow::Result;
use args::{Cli, Command};
use clap::Parser;
use std::ffi::OsString;
use std::process::ExitCode;

/// Parse the process's arguments and run the subcommand; errors are printed as `error: ...`
/// and give exit code 1 (clap's own usage errors exit with 2).
pub fn main() -> ExitCode {
    keep_freed_memory();
    cap_worker_threads();
    exit_code(run_args(std::env::args_os()))
}

/// [`crate::engine::heap::keep_freed_memory`] before any thread allocates; a refusal is a
/// warning (the run is the same, only slower).
fn keep_freed_memory() {
    if let crate::engine::heap::HeapSetting::Refused(name) = crate::engine::heap::keep_freed_memory() {
        eprintln!("warning: glibc refused {name}; freed memory goes back to the kernel as by default");
    }
}

/// The most worker threads per core that `RAYON_NUM_THREADS` may ask for.
const MAX_THREADS_PER_CORE: usize = 4;

/// Cap `RAYON_NUM_THREADS` at [`MAX_THREADS_PER_CORE`] x the cores (at least 8), with a warning:
/// a typo like 100000 would otherwise spawn threads for a minute and then panic in the pool.
fn cap_worker_threads() {
    let Some(value) = std::env::var_os("RAYON_NUM_THREADS") else { return };
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let cap = (cores * MAX_THREADS_PER_CORE).max(8);
    if let Some(n) = value.to_str().and_then(|s| s.trim().parse::<usize>().ok())
        && n > cap
    {
        eprintln!(
            "warning: RAYON_NUM_THREADS={n} is more than {cap} ({MAX_THREADS_PER_CORE} x the {cores} core(s)); using {cap}"
        );
        let _ = rayon::ThreadPoolBuilder::new().num_threads(cap).build_global();
    }
}

/// Run the CLI on `args` (the first one is the program name, as in `std::env::args_os`);
/// `--help` / `--version` print and return `Ok`, usage errors exit the process as clap does.
pub fn run_args<I, T>(args: I) -> Result<()>
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    dispatch(Cli::parse_from(args))
}

fn exit_code(result: Result<()>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// What `--until-decided` was asked for, from its flags.
fn asked(seq: &args::SequentialArgs) -> sequential::UntilDecided<'_> {
    sequential::UntilDecided {
        max_seeds: seq.max_seeds,
        stages: seq.stages.as_deref(),
        spending: spending_of(seq.spending.as_deref()),
        new_plan: seq.new_plan,
    }
}

/// `--spending` as clap checked it (`pocock` when not given).
fn spending_of(name: Option<&str>) -> crate::stats::Spending {
    match name {
        Some("obrien-fleming") => crate::stats::Spending::OBrienFleming,
        _ => crate::stats::Spending::Pocock,
    }
}

fn dispatch(cli: Cli) -> Result<()> {
    use crate::engine::DeviceChoice;
    match cli.command {
        Command::List => plugins::list(),
        Command::Example { name, kind } => plugins::example(&name, kind.as_deref()),
        Command::Check { name, kind } => plugins::check(&name, kind.as_deref()),
        Command::Validate { file, device, max_memory } => {
            let device: DeviceChoice = device.parse()?;
            device.autodiff_device()?;
            let study = study::load_runnable(&file)?;
            print!("{}", describe::describe(&study));
            study::check_memory(&study, max_memory)
        }
        Command::Train(args) => train::train_command(args),
        Command::Run { file, jobs, only, index, reuse, no_start_after, sequential: seq, placement, no_report } => {
            let selection = run::RunSelection { jobs, only: only.as_deref(), index, reuse: &reuse, no_start_after };
            if seq.until_decided {
                if only.is_some() || index.is_some() || no_report {
                    anyhow::bail!(
                        "--until-decided runs the whole study and its report; drop --only, --index and --no-report"
                    );
                }
                sequential::run_until_decided(&file, &selection, &placement, &asked(&seq))
            } else {
                run::run_study(&file, &selection, &placement, !no_report)
            }
        }
        Command::Status { file, out, steps } => status::status_command(&file, out, steps),
        Command::Slurm {
            file,
            partition,
            time,
            gpus_per_task,
            cpus_per_task,
            constraint,
            nodelist,
            steps,
            max_memory,
            out,
            script,
            sequential: seq,
            look_job,
        } => {
            let opts = crate::experiment::slurm::SlurmOptions {
                partition,
                time,
                gpus_per_task,
                cpus_per_task,
                constraint,
                nodelist,
                steps,
            };
            let request = slurm::SlurmRequest { file: &file, out, script, opts, max_memory };
            if seq.until_decided {
                slurm::decide_on_cluster(&request, &asked(&seq), look_job)
            } else {
                slurm::write_array_script(&request)
            }
        }
        Command::Render(args) => render::render_command(args),
        Command::Plan { file, pilot, effect, seeds, max_seeds, stages, spending } => {
            let until = sequential::UntilDecided {
                max_seeds,
                stages: stages.as_deref(),
                spending: spending_of(spending.as_deref()),
                new_plan: false,
            };
            plan::plan_command(&plan::PlanRequest { file: &file, pilot, effect, seeds, until })
        }
        Command::Report { dir, metric, focus, study, allow_mixed } => {
            let mut settings = match study {
                Some(file) => crate::config::load_study(&file)?.report,
                None => crate::config::ReportSettings::default(),
            };
            match metric.as_deref() {
                Some("auc") => settings.metric = crate::config::ClaimMetric::Auc,
                Some(_) => settings.metric = crate::config::ClaimMetric::Final,
                None => {}
            }
            if focus.is_some() {
                settings.focus = focus;
            }
            let options = crate::experiment::report::ReportOptions { settings, allow_mixed, ..Default::default() };
            let files = crate::experiment::report::write_report_with(&dir, &options).map_err(anyhow::Error::msg)?;
            for f in files {
                println!("{}", f.display());
            }
            Ok(())
        }
        Command::Eval { run_dir, episodes, condition, device, gif, gif_steps, trace, batch } => {
            eval::eval_command(&eval::EvalRequest {
                run_dir: &run_dir,
                episodes,
                condition: condition.as_deref(),
                device: &device,
                gif: gif.as_deref(),
                gif_steps,
                trace: trace.as_deref(),
                batch,
            })
        }
    }
}
