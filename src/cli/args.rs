//! The command line's arguments (clap): every subcommand and its flags.

use clap::{Parser, Subcommand};
use std::path::PathBuf;

/// `mmrl`'s arguments: one subcommand.
#[derive(Parser)]
#[command(name = "mmrl", version, about = "Multi-modal visual RL: HAVE and its baselines as plugins")]
pub struct Cli {
    /// The subcommand.
    #[command(subcommand)]
    pub command: Command,
}

/// Where and how long runs go: shared by `train` and `run`.
#[derive(clap::Args, Clone)]
pub struct Placement {
    /// Environment steps per run (default: the study's `steps`).
    #[arg(long)]
    pub steps: Option<usize>,
    /// Root of run directories (default: the study's `output`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// `cpu`; `wgpu` in a build with `--features wgpu`, `cuda` with `--features cuda`.
    #[arg(long, default_value = "cpu")]
    pub device: String,
    /// Memory budget in GiB for the run's estimate (default: the machine's memory).
    #[arg(long)]
    pub max_memory: Option<f64>,
}

/// `--until-decided` and the flags of its plan: shared by `run` and `slurm`.
#[derive(clap::Args, Clone)]
pub struct SequentialArgs {
    /// Add seeds in stages until every compared pair (the study's `[report]` focus and metric) is
    /// told apart or `--max-seeds` is reached, deciding each pair with a group-sequential rule
    /// whose error rate survives the repeated looks (`stats::sequential`).
    #[arg(long)]
    pub until_decided: bool,
    /// With `--until-decided`: the most seeds per arm (default 10, at most 10000).
    #[arg(long, value_name = "N", requires = "until_decided")]
    pub max_seeds: Option<usize>,
    /// With `--until-decided`: seeds per arm at each look (`3,5,7,10`; default: the study's seeds,
    /// then 2 more at a time, `--max-seeds` last).
    #[arg(long, value_name = "N,N,...", requires = "until_decided")]
    pub stages: Option<String>,
    /// With `--until-decided`: how alpha (0.05) is spent across the looks (default `pocock`).
    #[arg(long, value_parser = ["pocock", "obrien-fleming"], requires = "until_decided")]
    pub spending: Option<String>,
    /// With `--until-decided`: replace the plan recorded in the study's `sequential.json`
    /// (refused otherwise); the old record is kept as `sequential.superseded-<k>.json` and named
    /// in the report.
    #[arg(long, requires = "until_decided")]
    pub new_plan: bool,
}

/// The subcommands.
#[derive(Subcommand)]
pub enum Command {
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
    /// Run the compliance suite on a registered plugin (what every plugin must do: build from
    /// its example TOML, produce the shapes it declares, carry gradients, ...).
    Check {
        /// The plugin's name (`gated-concat`, `have`, ...).
        name: String,
        /// Its kind, when the name exists in several kinds.
        #[arg(long)]
        kind: Option<String>,
    },
    /// Validate a study file and print its resolved matrix (variant x condition x seed).
    Validate {
        /// The study file.
        file: PathBuf,
        /// The device the study would run on (`cpu`; `wgpu` or `cuda` in builds with those features).
        #[arg(long, default_value = "cpu")]
        device: String,
        /// Memory budget in GiB for the runs' estimate (default: the machine's memory).
        #[arg(long)]
        max_memory: Option<f64>,
    },
    /// Train one run of a study into its run directory.
    Train(TrainArgs),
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
        /// Another study's directory (`runs/mini-main`; repeatable): a run not yet started adopts
        /// a finished run there that trains the same numbers (same config but for the variant's
        /// name and the study's name, conditions and seed count) instead of training again.
        #[arg(long, value_name = "DIR")]
        reuse: Vec<PathBuf>,
        /// Start no run later than this after launch (`45s`, `90m`, `2h`): the runs started
        /// before then finish; the others are listed and left for the next `mmrl run` (for a
        /// session or an allocation that must end with every started run finished).
        #[arg(long, value_name = "DURATION", value_parser = super::duration::parse_duration)]
        no_start_after: Option<std::time::Duration>,
        /// `--until-decided` and its plan.
        #[command(flatten)]
        sequential: SequentialArgs,
        /// Where the runs go and how they run.
        #[command(flatten)]
        placement: Placement,
    },
    /// Aggregate a study directory's runs into report.md, report.csv, comparisons.csv and plots.
    Report {
        /// The study directory (`<output>/<study>`).
        dir: PathBuf,
        /// The measure the comparisons decide on: `final` (the final evaluation) or `auc` (the
        /// mean of every evaluation over the run). Default: the study file's `[report] metric`
        /// with `--study`, else `final`.
        #[arg(long, value_parser = ["final", "auc"])]
        metric: Option<String>,
        /// Compare this variant with each other one (default: every pair; or the study file's
        /// `[report] focus` with `--study`).
        #[arg(long)]
        focus: Option<String>,
        /// Take `[report]` from this study file.
        #[arg(long, value_name = "FILE")]
        study: Option<PathBuf>,
        /// Average runs of different instruction-set levels in one cell (refused by default:
        /// their numerics differ).
        #[arg(long)]
        allow_mixed: bool,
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
        /// `cpu`; `wgpu` in a build with `--features wgpu`, `cuda` with `--features cuda`.
        #[arg(long, default_value = "cpu")]
        device: String,
        /// Also record the first evaluation episode as an animated GIF: every camera side by
        /// side, 20 Hz, with the step's reward and speed (where the env reports one) below.
        #[arg(long)]
        gif: Option<PathBuf>,
        /// Most steps the GIF holds (the episode is cut there; the evaluation is not).
        #[arg(long, default_value_t = 400, requires = "gif")]
        gif_steps: usize,
        /// Also write every evaluation step as a CSV row (episode, step, reward, termination,
        /// the env's info: speed, lane offset, collisions on the highway; and the critic's view
        /// of the state and action: `critic_q`, each branch's `critic_q_<b>`, each mixing weight
        /// `critic_weight_<m>`).
        #[arg(long)]
        trace: Option<PathBuf>,
        /// Run this many episodes side by side, one batched forward of the conv trunks per tick
        /// (the same episodes as one after another, bit for bit; not with --gif / --trace).
        #[arg(long, default_value_t = 1)]
        batch: usize,
    },
    /// One line per run of a study: done (final return), partial (step / budget, checkpoint
    /// age), missing, or from another config; totals and the core-hours left.
    Status {
        /// The study file.
        file: PathBuf,
        /// Root of run directories (default: the study's `output`).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Environment steps per run, when the study was run with `--steps`.
        #[arg(long)]
        steps: Option<usize>,
    },
    /// Write an sbatch array script: one task per run of the study (`mmrl run --index`); with
    /// `--until-decided`, submit the group-sequential rule's stages and looks as Slurm jobs.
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
        /// Node features every job needs (`--constraint` of sbatch, e.g. `avx512`): keeps a
        /// study on one CPU kind on a heterogeneous cluster.
        #[arg(long)]
        constraint: Option<String>,
        /// Nodes the jobs run on (`--nodelist` of sbatch, e.g. `node[01-04]`).
        #[arg(long)]
        nodelist: Option<String>,
        /// Environment steps per run (default: the study's `steps`).
        #[arg(long)]
        steps: Option<usize>,
        /// Memory budget in GiB for the runs' estimate (default: this machine's memory).
        #[arg(long)]
        max_memory: Option<f64>,
        /// Shared output root of the runs (default: the study's `output`).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Where to write the script (default: OUT/STUDY/slurm/array.sbatch).
        #[arg(long, conflicts_with = "until_decided")]
        script: Option<PathBuf>,
        /// `--until-decided` and its plan (on the cluster: the first stage's array and a look job
        /// after it are submitted; each look job submits the next stage for the pairs still open;
        /// running the same command again resubmits what was lost; `mmrl status` shows the looks
        /// and the jobs).
        #[command(flatten)]
        sequential: SequentialArgs,
        /// Set by the look jobs `--until-decided` submits (not for the command line).
        #[arg(long, hide = true, requires = "until_decided", conflicts_with = "new_plan")]
        look_job: bool,
    },
    /// Plan a study's seeds before running it, from a pilot's runs: per compared pair, the seeds
    /// and core-hours to tell apart an effect with 80 % power (fixed-sample and the sequential
    /// plan's), the smallest effect a seed budget decides, and the same for equivalence at the
    /// study's `[report] margin`.
    Plan {
        /// The study file (its variants, `[report]` focus, metric and margin).
        file: PathBuf,
        /// The pilot: a study directory with finished runs (default: the study's own).
        #[arg(long, value_name = "DIR")]
        pilot: Option<PathBuf>,
        /// The effect to plan for, in the claim measure's units (default: each pair's observed
        /// difference in the pilot).
        #[arg(long, allow_negative_numbers = true)]
        effect: Option<f64>,
        /// The seed budget per arm the smallest decidable effect and margin are given for
        /// (default: --max-seeds).
        #[arg(long)]
        seeds: Option<usize>,
        /// The sequential plan's most seeds per arm (default 10).
        #[arg(long, value_name = "N")]
        max_seeds: Option<usize>,
        /// The sequential plan's looks (`3,5,7,10`).
        #[arg(long, value_name = "N,N,...")]
        stages: Option<String>,
        /// The sequential plan's spending (default `pocock`).
        #[arg(long, value_parser = ["pocock", "obrien-fleming"])]
        spending: Option<String>,
    },
    /// Write PNGs of what an env's cameras see (and, with --sheet, one contact sheet).
    Render(RenderArgs),
}

/// `mmrl train`'s arguments.
#[derive(clap::Args)]
pub struct TrainArgs {
    /// The study file.
    pub file: PathBuf,
    /// Variant name (needed when the study has several).
    #[arg(long)]
    pub variant: Option<String>,
    /// Condition (default: the study's first).
    #[arg(long)]
    pub condition: Option<String>,
    /// Seed (default: the study's first seed).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Where the run goes and how it runs.
    #[command(flatten)]
    pub placement: Placement,
    /// Continue from the run directory's checkpoint (a finished run is not rerun); without a
    /// checkpoint this is an error.
    #[arg(long)]
    pub resume: bool,
    /// Resume when there is a checkpoint, else start (what `mmrl run` asks of its runs).
    #[arg(long, hide = true)]
    pub resume_if_any: bool,
    /// Allow a seed outside the study's `first_seed .. first_seed + seeds` in the study's own
    /// output (with an explicit --out it is always allowed).
    #[arg(long)]
    pub any_seed: bool,
    /// Keep RUN_DIR/progress.txt current (what `mmrl run --jobs` reads for its display).
    #[arg(long, hide = true)]
    pub progress_file: bool,
}

/// `mmrl render`'s arguments.
#[derive(clap::Args)]
pub struct RenderArgs {
    /// A study file: its env and modalities (first variant).
    #[arg(long, conflicts_with = "env")]
    pub config: Option<PathBuf>,
    /// A built-in env with default settings and rgb + events + depth cameras.
    #[arg(long)]
    pub env: Option<String>,
    /// Condition(s), comma-separated (default: every condition with --sheet, else the env's default).
    #[arg(long)]
    pub condition: Option<String>,
    /// Env steps after reset.
    #[arg(long, default_value_t = 40)]
    pub steps: usize,
    /// Episode seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Image side for --env (pixels).
    #[arg(long, default_value_t = 128)]
    pub size: usize,
    /// Output directory.
    #[arg(long, default_value = "renders")]
    pub out: PathBuf,
    /// Also write `sheet.png`: a row per condition, a column per sensor.
    #[arg(long)]
    pub sheet: bool,
    /// Write every step's PNGs, not only the last step's.
    #[arg(long)]
    pub every_step: bool,
    /// Also write OUT/CONDITION/episode.gif: the cameras side by side, every step, 20 Hz.
    #[arg(long)]
    pub gif: bool,
    /// Memory budget in GiB for the render buffers (default: the machine's memory).
    #[arg(long)]
    pub max_memory: Option<f64>,
}
