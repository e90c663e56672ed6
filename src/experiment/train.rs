//! One training run: env + agent + replay, the SAC schedule, periodic evaluation, metrics and
//! checkpoints (resumable), all in the run's directory.

use super::checkpoint::{self, TrainState, config_hash};
use super::evaluate::{EvalResult, evaluate};
use super::metrics::MetricsLog;
use crate::config::{ResolvedVariant, Study};
use crate::engine::CheckpointError;
use crate::engine::checkpoint::write_atomically;
use crate::replay::{FrameStacker, ReplayBuffer};
use crate::sac::Agent;
use crate::sac::RngState;
use burn::tensor::Device;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::fmt::Write as _;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// How to run.
#[derive(Clone, Debug)]
pub struct TrainOptions {
    /// Override of the study's step budget.
    pub steps: Option<usize>,
    /// Root of run directories (the study's `output` unless overridden).
    pub out_root: PathBuf,
    /// Device for the networks.
    pub device: Device,
    /// Print progress to stderr.
    pub progress: bool,
    /// Continue from the run directory's checkpoint if it has one.
    pub resume: bool,
    /// Keep `<run dir>/progress.txt` (`<step> <steps>`) current, about twice a second, for a
    /// parent process's live display (`mmrl run --jobs`).
    pub progress_file: bool,
}

impl TrainOptions {
    /// A run on the CPU into `out_root` with the study's budget, no terminal output, no resume and
    /// no progress file: what a library caller or a test wants.
    pub fn quiet(out_root: impl Into<PathBuf>) -> Self {
        Self {
            steps: None,
            out_root: out_root.into(),
            device: crate::engine::device::cpu(),
            progress: false,
            resume: false,
            progress_file: false,
        }
    }
}

/// Write `<step> <steps>` to `dir/progress.txt` (atomically; a reader never sees half a line).
pub fn write_progress(dir: &std::path::Path, step: usize, steps: usize) -> std::io::Result<()> {
    crate::engine::checkpoint::write_atomically(&dir.join("progress.txt"), format!("{step} {steps}\n").as_bytes())
}

/// Read a run's `progress.txt`: `(step, steps)`, or `None` if it has none yet.
pub fn read_progress(dir: &std::path::Path) -> Option<(usize, usize)> {
    let text = std::fs::read_to_string(dir.join("progress.txt")).ok()?;
    let mut it = text.split_whitespace().map(|t| t.parse::<usize>().ok());
    Some((it.next()??, it.next()??))
}

/// What a finished run reports (also written to `summary.json`).
#[derive(Clone, Debug, Serialize, serde::Deserialize)]
pub struct RunSummary {
    /// The run directory.
    pub dir: PathBuf,
    /// Variant, condition, seed.
    pub variant: String,
    /// Condition.
    pub condition: String,
    /// Seed.
    pub seed: u64,
    /// Environment steps taken.
    pub steps: usize,
    /// Gradient updates done.
    pub updates: u64,
    /// Wall-clock seconds.
    pub seconds: f64,
    /// The final evaluation.
    pub final_eval: EvalResult,
    /// Worker threads the run trained with (`RAYON_NUM_THREADS`; `seconds x threads` is its
    /// core time); absent in summaries written before it was recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub threads: Option<usize>,
    /// Where the numbers came from (build, machine, instruction sets, times) of the process that
    /// finished the run; absent in summaries written before it was recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub provenance: Option<super::provenance::Provenance>,
}

/// Why a run stopped.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// Building the env or the networks failed.
    #[error("cannot build the run: {0}")]
    Build(String),
    /// A loss became NaN or infinite.
    #[error("loss `{loss}` is {value} at step {step}; the run is stopped (the last checkpoint, if any, is intact)")]
    NonFinite {
        /// Metric name.
        loss: String,
        /// Its value.
        value: f64,
        /// Env step.
        step: usize,
    },
    /// A checkpoint could not be written or resumed from.
    #[error("checkpoint: {0}")]
    Checkpoint(String),
    /// Another process trains this run directory, or its lock could not be taken.
    #[error(transparent)]
    Locked(#[from] super::run_lock::LockError),
    /// Writing results failed.
    #[error("{path}: {error}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        error: std::io::Error,
    },
}

/// The fully resolved config of one run, as its `config.toml` holds it (its hash identifies the
/// run's config in checkpoints and studies).
pub fn resolved_config(variant: &ResolvedVariant, condition: &str, seed: u64, steps: usize) -> String {
    format!(
        "# run: variant {} / condition {condition} / seed {seed} / {steps} steps\n{}",
        variant.name,
        variant.to_toml()
    )
}

/// `<root>/<study>/<variant>/<condition>/seed-<n>`.
pub fn run_dir(root: &Path, study: &str, variant: &str, condition: &str, seed: u64) -> PathBuf {
    root.join(study).join(variant).join(condition).join(format!("seed-{seed}"))
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> TrainError + '_ {
    move |error| TrainError::Io { path: path.to_path_buf(), error }
}

/// Remove the temporary files (`.NAME.tmp-PID`, from `write_atomically`) that a killed trainer
/// left in `dir` and its checkpoint directories: this process holds the run's lock, so no other
/// trainer is writing them.
fn remove_stale_temporaries(dir: &Path) {
    for d in [dir.to_path_buf(), dir.join("checkpoint"), dir.join("checkpoint.old")] {
        let Ok(entries) = std::fs::read_dir(&d) else { continue };
        for e in entries.flatten() {
            let name = e.file_name();
            let name = name.to_string_lossy();
            if name.starts_with('.') && name.contains(".tmp-") && e.path().is_file() {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
}

/// Train `variant` under `condition` with `seed`; see the module docs for what it writes. With
/// `resume`, a run directory holding a checkpoint continues from it (a finished run returns its
/// summary), ending with the same results as an uninterrupted run.
pub fn train(
    study: &Study,
    variant: &ResolvedVariant,
    condition: &str,
    seed: u64,
    opts: &TrainOptions,
) -> Result<RunSummary, TrainError> {
    let settings = &study.settings;
    let steps = opts.steps.unwrap_or(settings.steps);
    let sac = &variant.config.sac;
    if steps == 0 {
        return Err(TrainError::Build("the step budget must be at least 1".into()));
    }
    if !sac.is_random() && steps <= sac.init_steps {
        return Err(TrainError::Build(format!(
            "{steps} steps with sac.init_steps = {}: the run would end before its first update",
            sac.init_steps
        )));
    }
    let dir = run_dir(&opts.out_root, &settings.name, &variant.name, condition, seed);
    std::fs::create_dir_all(&dir).map_err(io(&dir))?;
    // Held until the run returns: a second trainer of this directory is refused, not interleaved.
    let mut lock = super::run_lock::RunLock::acquire(&dir)?;
    remove_stale_temporaries(&dir);
    let resolved = resolved_config(variant, condition, seed, steps);
    let hash = config_hash(&resolved);
    let ckpt_err = |e: CheckpointError| TrainError::Checkpoint(e.to_string());

    let build = |e: crate::plugin::InvalidConfig| TrainError::Build(e.to_string());
    let specs = variant.config.modality.iter().map(|m| m.spec()).collect::<Vec<_>>();
    let mut env = variant.config.env.build(&specs, condition).map_err(build)?;
    let mut eval_env = variant.config.env.build(&specs, condition).map_err(build)?;
    let mut agent = Agent::new(variant, seed, &opts.device).map_err(build)?;
    let env_spec = env.spec().clone();
    let mut replay = ReplayBuffer::new(&env_spec.modalities, env_spec.action.dim(), sac.replay_capacity);
    let mut stacker = FrameStacker::new(&env_spec.modalities);
    let mut rng = ChaCha8Rng::seed_from_u64(seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ 0x7261_6e64);
    let mut metrics = MetricsLog::new(&dir.join("metrics.csv"));
    let mut eval_csv = String::from("step,mean_return,std_return,mean_distance,mean_collisions,episodes\n");
    let (mut first_step, mut episode) = (1usize, 0u64);
    let mut last_return: Option<f64> = None;
    let mut update_seconds = 0.0;
    let mut elapsed_before = 0.0;
    let mut last_eval: Option<EvalResult> = None;

    if opts.resume && checkpoint::has_checkpoint(&dir) {
        let (state, saved_replay) = checkpoint::load(&dir, &hash, &mut agent).map_err(ckpt_err)?;
        check_counters(&state, saved_replay.as_ref(), steps, sac).map_err(|m| {
            TrainError::Checkpoint(format!(
                "{}: {m}; refusing to resume",
                checkpoint::checkpoint_dir(&dir).join("state.json").display()
            ))
        })?;
        if state.finished {
            // A finished run is not rerun; its summary is rewritten from the final checkpoint if
            // it went missing.
            let summary = RunSummary {
                dir: dir.clone(),
                variant: variant.name.clone(),
                condition: condition.to_string(),
                seed,
                steps: state.step,
                updates: state.agent.updates,
                seconds: state.elapsed,
                final_eval: state
                    .last_eval
                    .clone()
                    .ok_or_else(|| TrainError::Checkpoint("no final evaluation".into()))?,
                threads: None,
                provenance: None,
            };
            let path = dir.join("summary.json");
            if !path.is_file() {
                let json = serde_json::to_string_pretty(&summary).expect("summary serialises");
                write_atomically(&path, json.as_bytes()).map_err(io(&path))?;
            }
            return Ok(summary);
        }
        let Some(saved_replay) = saved_replay else {
            return Err(TrainError::Checkpoint(
                "the checkpoint has no replay buffer (checkpoint_replay = false); it cannot be resumed exactly".into(),
            ));
        };
        replay = saved_replay;
        rng = state.rng.restore();
        metrics.restore(&state.metrics);
        eval_csv = state.eval_csv;
        first_step = state.step + 1;
        episode = state.episode;
        last_return = state.last_return;
        update_seconds = state.update_seconds;
        elapsed_before = state.elapsed;
        last_eval = state.last_eval;
        if opts.progress {
            eprintln!("[{}/{condition}/seed-{seed}] resuming at step {}", variant.name, state.step);
        }
    }
    let provenance = super::provenance::Provenance::now(first_step);
    if first_step == 1 {
        let config_path = dir.join("config.toml");
        let text = format!("{resolved}{}", provenance.config_comment());
        write_atomically(&config_path, text.as_bytes()).map_err(io(&config_path))?;
    }
    // Episodes start at a reset, fresh or resumed (checkpoints are taken at episode boundaries).
    let obs = env.reset(seed.wrapping_mul(1_000_003) + episode);
    if first_step == 1 {
        replay.start_episode(&obs);
    }
    stacker.reset(&obs);
    let (mut ep_return, mut ep_len, mut ep_distance) = (0.0f64, 0usize, 0.0f64);
    let start = Instant::now();
    let elapsed = |start: &Instant| elapsed_before + start.elapsed().as_secs_f64();
    let terminal = std::io::stderr().is_terminal();
    let mut last_progress_write = Instant::now();
    let mut next_checkpoint = ((first_step - 1) / settings.checkpoint_every + 1) * settings.checkpoint_every;

    let random_policy = sac.is_random();
    for step in first_step..=steps {
        let unit: Vec<f32> = if step <= sac.init_steps || random_policy {
            (0..env_spec.action.dim()).map(|_| rng.gen_range(-1.0f32..1.0)).collect()
        } else {
            agent.act(&stacker, false)
        };
        let t = env.step(&env_spec.action.scale(&unit));
        replay.push(&unit, t.reward, &t.observation, t.terminated, t.truncated);
        stacker.push(&t.observation);
        ep_return += f64::from(t.reward);
        ep_len += 1;
        ep_distance += t.info.get("distance").copied().unwrap_or(0.0);
        let episode_ended = t.terminated || t.truncated;
        if episode_ended {
            metrics.record(step, "charts/episodic_return", ep_return);
            metrics.record(step, "charts/episodic_length", ep_len as f64);
            metrics.record(step, "charts/distance", ep_distance);
            last_return = Some(ep_return);
            episode += 1;
            let obs = env.reset(seed.wrapping_mul(1_000_003) + episode);
            replay.start_episode(&obs);
            stacker.reset(&obs);
            (ep_return, ep_len, ep_distance) = (0.0, 0, 0.0);
        }

        if step > sac.init_steps && !random_policy {
            for _ in 0..sac.updates_at(step) {
                let batch = replay.sample(sac.batch_size, &mut rng);
                let t0 = Instant::now();
                let m = agent.update(batch);
                let dt = t0.elapsed().as_secs_f64();
                update_seconds += dt;
                for (name, &v) in &m {
                    if name.starts_with("losses/") && !v.is_finite() {
                        let _ = metrics.flush();
                        return Err(TrainError::NonFinite { loss: name.clone(), value: v, step });
                    }
                }
                if step % 100 == 0 {
                    for (name, v) in &m {
                        metrics.record(step, name, *v);
                    }
                    metrics.record(step, "perf/update_ms", dt * 1e3);
                }
            }
        }
        if step % 100 == 0 {
            metrics.record(step, "perf/sps", (step + 1 - first_step) as f64 / start.elapsed().as_secs_f64());
        }

        let final_step = step == steps;
        if step % settings.eval_every == 0 || final_step {
            let episodes = if final_step { settings.final_eval_episodes } else { settings.eval_episodes };
            let r = evaluate(&mut agent, eval_env.as_mut(), episodes, seed, step);
            // Empty cells where the env reports no distance / collisions.
            let cell = |v: &[f64]| {
                let (m, _) = super::metrics::mean_std(v);
                if m.is_nan() { String::new() } else { m.to_string() }
            };
            let (md, mc) = (cell(&r.distances), cell(&r.collisions));
            let _ = writeln!(eval_csv, "{step},{},{},{md},{mc},{episodes}", r.mean_return, r.std_return);
            metrics.record(step, "eval/mean_return", r.mean_return);
            let eval_path = dir.join("eval.csv");
            write_atomically(&eval_path, eval_csv.as_bytes()).map_err(io(&eval_path))?;
            metrics.flush().map_err(io(&dir))?;
            if opts.progress {
                eprintln!(
                    "[{}/{condition}/seed-{seed}] step {step}/{steps}: eval return {:.1} +- {:.1} over {episodes} episodes",
                    variant.name, r.mean_return, r.std_return
                );
            }
            last_eval = Some(r);
        }
        if (episode_ended && step >= next_checkpoint) || final_step {
            next_checkpoint = (step / settings.checkpoint_every + 1) * settings.checkpoint_every;
            let state = TrainState {
                config_hash: hash.clone(),
                step,
                episode,
                rng: RngState::of(&rng),
                agent: agent.state(),
                metrics: metrics.text().to_string(),
                eval_csv: eval_csv.clone(),
                last_eval: last_eval.clone(),
                last_return,
                update_seconds,
                elapsed: elapsed(&start),
                finished: final_step,
                checksums: Default::default(),
            };
            metrics.flush().map_err(io(&dir))?;
            let with_replay = settings.checkpoint_replay && !final_step;
            checkpoint::save(&dir, &state, &agent, with_replay.then_some(&replay)).map_err(ckpt_err)?;
        }
        lock.refresh();
        if opts.progress_file && (final_step || last_progress_write.elapsed().as_secs_f64() > 0.5) {
            write_progress(&dir, step, steps).map_err(io(&dir))?;
            last_progress_write = Instant::now();
        }
        if opts.progress && (step % if terminal { 100 } else { 1000 } == 0 || final_step) {
            let sps = (step + 1 - first_step) as f64 / start.elapsed().as_secs_f64();
            let eta = (steps - step) as f64 / sps;
            let line = format!(
                "[{}/{condition}/seed-{seed}] step {step}/{steps}  {sps:.0} steps/s  last return {}  \
                 update {:.1} ms  eta {}",
                variant.name,
                last_return.map_or("-".into(), |r| format!("{r:.1}")),
                if agent.updates() > 0 { update_seconds * 1e3 / agent.updates() as f64 } else { 0.0 },
                format_eta(eta)
            );
            if terminal {
                let filled = 20 * step / steps;
                let bar = format!("[{}{}]", "#".repeat(filled), "-".repeat(20 - filled));
                eprint!("\r{bar} {line}\x1b[K");
                if final_step {
                    eprintln!();
                }
            } else {
                eprintln!("{line}");
            }
        }
    }

    let summary = RunSummary {
        dir: dir.clone(),
        variant: variant.name.clone(),
        condition: condition.to_string(),
        seed,
        steps,
        updates: agent.updates(),
        seconds: elapsed(&start),
        final_eval: last_eval.expect("the final step evaluates"),
        threads: Some(rayon::current_num_threads()),
        provenance: Some(provenance.finished_now()),
    };
    let path = dir.join("summary.json");
    let json = serde_json::to_string_pretty(&summary).expect("summary serialises");
    write_atomically(&path, json.as_bytes()).map_err(io(&path))?;
    Ok(summary)
}

/// Whether a checkpoint's counters agree with each other, with the step budget and with the
/// replay buffer it carries; the message says what disagrees.
fn check_counters(
    state: &TrainState,
    replay: Option<&ReplayBuffer>,
    steps: usize,
    sac: &crate::config::SacConfig,
) -> Result<(), String> {
    if state.step > steps || (!state.finished && state.step == steps) {
        return Err(format!(
            "step {} does not fit the run's budget of {steps} steps (finished: {})",
            state.step, state.finished
        ));
    }
    if state.finished && state.step != steps {
        return Err(format!("it says finished at step {}, but the budget is {steps}", state.step));
    }
    let expected = sac.updates_by(state.step);
    if state.agent.updates != expected {
        return Err(format!("step {} implies {expected} updates, but it records {}", state.step, state.agent.updates));
    }
    if let Some(r) = replay
        && (r.len() > state.step.min(sac.replay_capacity) || (state.step > 0 && r.is_empty()))
    {
        return Err(format!("step {} but the replay buffer holds {} transitions", state.step, r.len()));
    }
    let last_eval = state.eval_csv.lines().skip(1).filter_map(|l| l.split(',').next()?.parse::<usize>().ok()).max();
    if let Some(e) = last_eval
        && e > state.step
    {
        return Err(format!("step {} but eval.csv has an evaluation at step {e}", state.step));
    }
    Ok(())
}

/// `1h05m` or `3m07s`.
pub fn format_eta(seconds: f64) -> String {
    let s = seconds.max(0.0) as u64;
    if s >= 3600 { format!("{}h{:02}m", s / 3600, (s % 3600) / 60) } else { format!("{}m{:02}s", s / 60, s % 60) }
}
