//! One training run's state and its phases, in the order `train::train` calls them each step:
//! [`Run::start`] (fresh, or resumed from the run directory's checkpoint), [`Run::collect`] (one
//! env step into replay), [`Run::update`] (the SAC updates the schedule asks for),
//! [`Run::evaluate`], [`Run::checkpoint`], [`Run::report_progress`], then [`Run::finish`].

use crate::config::{BudgetError, MAX_STEPS, ResolvedVariant, SacConfig, StudySettings};
use crate::engine::CheckpointError;
use crate::engine::checkpoint::write_atomically;
use crate::experiment::checkpoint::{self, TrainState, config_hash};
use crate::experiment::evaluate::{EvalResult, evaluate_batched};
use crate::experiment::metrics::MetricsLog;
use crate::experiment::train::{
    RunSummary, TrainError, TrainOptions, format_eta, resolved_config, run_dir, write_progress,
};
use crate::plugin::{Env, EnvSpec};
use crate::replay::{FrameStacker, ReplayBuffer};
use crate::sac::{Agent, RngState};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::fmt::Write as _;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The running episode's totals.
#[derive(Default)]
struct EpisodeTotals {
    reward: f64,
    length: usize,
    distance: f64,
}

/// A run in progress: the env, the agent, replay and every record the loop keeps.
pub struct Run<'a> {
    settings: &'a StudySettings,
    variant: &'a ResolvedVariant,
    sac: &'a SacConfig,
    opts: &'a TrainOptions,
    condition: &'a str,
    seed: u64,
    /// The step budget.
    pub steps: usize,
    /// The first step this process takes (1, or the step after the checkpoint).
    pub first_step: usize,
    dir: PathBuf,
    hash: String,
    lock: crate::experiment::run_lock::RunLock,
    env: Box<dyn Env>,
    /// The evaluation's envs: `[study] eval_batch` of them (at most the episodes it runs).
    eval_envs: Vec<Box<dyn Env>>,
    env_spec: EnvSpec,
    agent: Agent,
    replay: ReplayBuffer,
    stacker: FrameStacker,
    rng: ChaCha8Rng,
    metrics: MetricsLog,
    eval_csv: String,
    episode: u64,
    totals: EpisodeTotals,
    last_return: Option<f64>,
    last_eval: Option<EvalResult>,
    update_seconds: f64,
    elapsed_before: f64,
    started: Instant,
    next_checkpoint: usize,
    last_progress_write: Instant,
    terminal: bool,
    /// Taken when training starts (after a resume: with its first step).
    provenance: Option<crate::experiment::provenance::Provenance>,
}

/// What starting a run found.
pub enum Started<'a> {
    /// A run ready for its first (or next) step.
    Running(Box<Run<'a>>),
    /// The run directory holds a finished run: its summary.
    Finished(Box<RunSummary>),
}

/// A step budget's error as a library caller sees it.
fn budget_message(e: BudgetError) -> String {
    match e {
        BudgetError::Zero => "the step budget must be at least 1".into(),
        BudgetError::TooLarge(n) => format!("the step budget must be at most {MAX_STEPS}, got {n}"),
        BudgetError::InsideWarmUp { steps, init_steps } => {
            format!("{steps} steps with sac.init_steps = {init_steps}: the run would end before its first update")
        }
    }
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> TrainError + '_ {
    move |error| TrainError::Io { path: path.to_path_buf(), error }
}

fn ckpt_err(e: CheckpointError) -> TrainError {
    TrainError::Checkpoint(e.to_string())
}

impl<'a> Run<'a> {
    /// Build the env, the agent and replay in the run directory (locked for this process) and,
    /// with `opts.resume`, continue from its checkpoint; the first episode is reset.
    pub fn start(
        settings: &'a StudySettings,
        variant: &'a ResolvedVariant,
        condition: &'a str,
        seed: u64,
        opts: &'a TrainOptions,
    ) -> Result<Started<'a>, TrainError> {
        let steps = opts.steps.unwrap_or(settings.steps);
        let sac = &variant.config.sac;
        sac.check_budget(steps).map_err(|e| TrainError::Build(budget_message(e)))?;
        let dir = run_dir(&opts.out_root, &settings.name, &variant.name, condition, seed);
        std::fs::create_dir_all(&dir).map_err(io(&dir))?;
        // Held until the run returns: a second trainer of this directory is refused, not interleaved.
        let lock = crate::experiment::run_lock::RunLock::acquire(&dir)?;
        remove_stale_temporaries(&dir);
        let resolved = resolved_config(variant, condition, seed, steps);
        let hash = config_hash(&resolved);

        let build = |e: crate::plugin::InvalidConfig| TrainError::Build(e.to_string());
        let specs = variant.config.modality.iter().map(|m| m.spec()).collect::<Vec<_>>();
        let env = variant.config.env.build(&specs, condition).map_err(build)?;
        let eval_count = settings.eval_batch.min(settings.eval_episodes.max(settings.final_eval_episodes)).max(1);
        let eval_envs = (0..eval_count)
            .map(|_| variant.config.env.build(&specs, condition))
            .collect::<Result<Vec<_>, _>>()
            .map_err(build)?;
        let agent = Agent::new(variant, seed, &opts.device).map_err(build)?;
        let env_spec = env.spec().clone();
        let mut run = Box::new(Run {
            settings,
            variant,
            sac,
            opts,
            condition,
            seed,
            steps,
            first_step: 1,
            replay: ReplayBuffer::new(&env_spec.modalities, env_spec.action.dim(), sac.replay_capacity),
            stacker: FrameStacker::new(&env_spec.modalities),
            rng: ChaCha8Rng::seed_from_u64(seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ 0x7261_6e64),
            metrics: MetricsLog::new(&dir.join("metrics.csv")),
            eval_csv: String::from("step,mean_return,std_return,mean_distance,mean_collisions,episodes\n"),
            episode: 0,
            totals: EpisodeTotals::default(),
            last_return: None,
            last_eval: None,
            update_seconds: 0.0,
            elapsed_before: 0.0,
            started: Instant::now(),
            next_checkpoint: 0,
            last_progress_write: Instant::now(),
            terminal: std::io::stderr().is_terminal(),
            provenance: None,
            dir,
            hash,
            lock,
            env,
            eval_envs,
            env_spec,
            agent,
        });
        if opts.resume
            && checkpoint::has_checkpoint(&run.dir)
            && let Some(summary) = run.resume()?
        {
            return Ok(Started::Finished(Box::new(summary)));
        }
        let provenance = crate::experiment::provenance::Provenance::now(run.first_step);
        if run.first_step == 1 {
            let config_path = run.dir.join("config.toml");
            let text = format!("{resolved}{}", provenance.config_comment());
            write_atomically(&config_path, text.as_bytes()).map_err(io(&config_path))?;
        }
        run.provenance = Some(provenance);
        // Episodes start at a reset, fresh or resumed (checkpoints are taken at episode boundaries).
        let obs = run.env.reset(run.episode_seed());
        if run.first_step == 1 {
            run.replay.start_episode(&obs);
        }
        run.stacker.reset(&obs);
        run.started = Instant::now();
        run.last_progress_write = Instant::now();
        let every = settings.checkpoint_every;
        run.next_checkpoint = ((run.first_step - 1) / every + 1) * every;
        Ok(Started::Running(run))
    }

    /// Load the checkpoint: `Some(summary)` for a finished run (its summary rewritten if it went
    /// missing), else the run continues after the checkpoint's step.
    fn resume(&mut self) -> Result<Option<RunSummary>, TrainError> {
        let (state, saved_replay) = checkpoint::load(&self.dir, &self.hash, &mut self.agent).map_err(ckpt_err)?;
        check_counters(&state, saved_replay.as_ref(), self.steps, self.sac).map_err(|m| {
            TrainError::Checkpoint(format!(
                "{}: {m}; refusing to resume",
                checkpoint::checkpoint_dir(&self.dir).join("state.json").display()
            ))
        })?;
        if state.finished {
            let summary = RunSummary {
                dir: self.dir.clone(),
                variant: self.variant.name.clone(),
                condition: self.condition.to_string(),
                seed: self.seed,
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
            let path = self.dir.join("summary.json");
            if !path.is_file() {
                let json = serde_json::to_string_pretty(&summary).expect("summary serialises");
                write_atomically(&path, json.as_bytes()).map_err(io(&path))?;
            }
            return Ok(Some(summary));
        }
        let Some(saved_replay) = saved_replay else {
            return Err(TrainError::Checkpoint(
                "the checkpoint has no replay buffer (checkpoint_replay = false); it cannot be resumed exactly".into(),
            ));
        };
        self.replay = saved_replay;
        self.rng = state.rng.restore();
        self.metrics.restore(&state.metrics);
        self.eval_csv = state.eval_csv;
        self.first_step = state.step + 1;
        self.episode = state.episode;
        self.last_return = state.last_return;
        self.update_seconds = state.update_seconds;
        self.elapsed_before = state.elapsed;
        self.last_eval = state.last_eval;
        if self.opts.progress {
            eprintln!("[{}] resuming at step {}", self.label(), state.step);
        }
        Ok(None)
    }

    /// The seed of the current episode's reset.
    fn episode_seed(&self) -> u64 {
        self.seed.wrapping_mul(1_000_003) + self.episode
    }

    fn label(&self) -> String {
        format!("{}/{}/seed-{}", self.variant.name, self.condition, self.seed)
    }

    fn elapsed(&self) -> f64 {
        self.elapsed_before + self.started.elapsed().as_secs_f64()
    }

    /// The action for `step`: uniform in the unit box during the random warm-up (and for a
    /// random policy), else the agent's sample from the stacked observation.
    pub fn choose_action(&mut self, step: usize) -> Vec<f32> {
        if step <= self.sac.init_steps || self.sac.is_random() {
            (0..self.env_spec.action.dim()).map(|_| self.rng.gen_range(-1.0f32..1.0)).collect()
        } else {
            self.agent.act(&self.stacker, false)
        }
    }

    /// One env step with `unit` (in the unit box) into replay; an episode that ends is recorded
    /// and the next one reset. Returns whether an episode ended.
    pub fn collect(&mut self, step: usize, unit: &[f32]) -> bool {
        let t = self.env.step(&self.env_spec.action.scale(unit));
        self.replay.push(unit, t.reward, &t.observation, t.terminated, t.truncated);
        self.stacker.push(&t.observation);
        self.totals.reward += f64::from(t.reward);
        self.totals.length += 1;
        self.totals.distance += t.info.get("distance").copied().unwrap_or(0.0);
        let ended = t.terminated || t.truncated;
        if ended {
            let totals = std::mem::take(&mut self.totals);
            self.metrics.record(step, "charts/episodic_return", totals.reward);
            self.metrics.record(step, "charts/episodic_length", totals.length as f64);
            self.metrics.record(step, "charts/distance", totals.distance);
            self.last_return = Some(totals.reward);
            self.episode += 1;
            let obs = self.env.reset(self.episode_seed());
            self.replay.start_episode(&obs);
            self.stacker.reset(&obs);
        }
        ended
    }

    /// The SAC updates the schedule asks for at `step` (none during the warm-up); a non-finite
    /// loss stops the run. Losses are recorded every 100 steps, steps per second too.
    pub fn update(&mut self, step: usize) -> Result<(), TrainError> {
        if step > self.sac.init_steps && !self.sac.is_random() {
            for _ in 0..self.sac.updates_at(step) {
                let batch = self.replay.sample(self.sac.batch_size, &mut self.rng);
                let t0 = Instant::now();
                let m = self.agent.update_at_step(batch, step);
                let dt = t0.elapsed().as_secs_f64();
                self.update_seconds += dt;
                for (name, &v) in &m {
                    if name.starts_with("losses/") && !v.is_finite() {
                        let _ = self.metrics.flush();
                        return Err(TrainError::NonFinite { loss: name.clone(), value: v, step });
                    }
                }
                if step.is_multiple_of(100) {
                    for (name, v) in &m {
                        self.metrics.record(step, name, *v);
                    }
                    self.metrics.record(step, "perf/update_ms", dt * 1e3);
                }
            }
        }
        if step.is_multiple_of(100) {
            let sps = (step + 1 - self.first_step) as f64 / self.started.elapsed().as_secs_f64();
            self.metrics.record(step, "perf/sps", sps);
        }
        Ok(())
    }

    /// Whether `step` evaluates: every `eval_every` steps and at the last.
    pub fn evaluation_due(&self, step: usize) -> bool {
        step.is_multiple_of(self.settings.eval_every) || step == self.steps
    }

    /// Evaluate the agent (the final evaluation's episode count at the last step), append the
    /// row to `eval.csv` and write it.
    pub fn evaluate(&mut self, step: usize) -> Result<(), TrainError> {
        let final_step = step == self.steps;
        let episodes = if final_step { self.settings.final_eval_episodes } else { self.settings.eval_episodes };
        let r = evaluate_batched(&mut self.agent, &mut self.eval_envs, episodes, self.seed, step);
        // Empty cells where the env reports no distance / collisions.
        let cell = |v: &[f64]| {
            let (m, _) = crate::experiment::metrics::mean_std(v);
            if m.is_nan() { String::new() } else { m.to_string() }
        };
        let (md, mc) = (cell(&r.distances), cell(&r.collisions));
        let _ = writeln!(self.eval_csv, "{step},{},{},{md},{mc},{episodes}", r.mean_return, r.std_return);
        self.metrics.record(step, "eval/mean_return", r.mean_return);
        let eval_path = self.dir.join("eval.csv");
        write_atomically(&eval_path, self.eval_csv.as_bytes()).map_err(io(&eval_path))?;
        self.metrics.flush().map_err(io(&self.dir))?;
        if self.opts.progress {
            eprintln!(
                "[{}] step {step}/{}: eval return {:.1} +- {:.1} over {episodes} episodes",
                self.label(),
                self.steps,
                r.mean_return,
                r.std_return
            );
        }
        self.last_eval = Some(r);
        Ok(())
    }

    /// Whether `step` checkpoints: at the first episode boundary at or past each
    /// `checkpoint_every` steps, and at the last step.
    pub fn checkpoint_due(&self, step: usize, episode_ended: bool) -> bool {
        (episode_ended && step >= self.next_checkpoint) || step == self.steps
    }

    /// Save the agent, the counters, the records and (unless the run is over or it is turned
    /// off) the replay buffer, so that resuming gives the numbers an uninterrupted run gives.
    pub fn checkpoint(&mut self, step: usize) -> Result<(), TrainError> {
        let final_step = step == self.steps;
        self.next_checkpoint = (step / self.settings.checkpoint_every + 1) * self.settings.checkpoint_every;
        let state = TrainState {
            config_hash: self.hash.clone(),
            step,
            episode: self.episode,
            rng: RngState::of(&self.rng),
            agent: self.agent.state(),
            metrics: self.metrics.text().to_string(),
            eval_csv: self.eval_csv.clone(),
            last_eval: self.last_eval.clone(),
            last_return: self.last_return,
            update_seconds: self.update_seconds,
            elapsed: self.elapsed(),
            finished: final_step,
            checksums: Default::default(),
        };
        self.metrics.flush().map_err(io(&self.dir))?;
        let with_replay = self.settings.checkpoint_replay && !final_step;
        checkpoint::save(&self.dir, &state, &self.agent, with_replay.then_some(&self.replay)).map_err(ckpt_err)
    }

    /// Keep the run lock fresh, `progress.txt` current (for `mmrl run --jobs`) and, with
    /// `opts.progress`, the progress line (a bar on a terminal, a line per 1000 steps otherwise).
    pub fn report_progress(&mut self, step: usize) -> Result<(), TrainError> {
        let final_step = step == self.steps;
        self.lock.refresh();
        if self.opts.progress_file && (final_step || self.last_progress_write.elapsed().as_secs_f64() > 0.5) {
            write_progress(&self.dir, step, self.steps).map_err(io(&self.dir))?;
            self.last_progress_write = Instant::now();
        }
        if self.opts.progress && (step.is_multiple_of(if self.terminal { 100 } else { 1000 }) || final_step) {
            let sps = (step + 1 - self.first_step) as f64 / self.started.elapsed().as_secs_f64();
            let eta = (self.steps - step) as f64 / sps;
            let updates = self.agent.updates();
            let line = format!(
                "[{}] step {step}/{}  {sps:.0} steps/s  last return {}  update {:.1} ms  eta {}",
                self.label(),
                self.steps,
                self.last_return.map_or("-".into(), |r| format!("{r:.1}")),
                if updates > 0 { self.update_seconds * 1e3 / updates as f64 } else { 0.0 },
                format_eta(eta)
            );
            if self.terminal {
                let filled = 20 * step / self.steps;
                let bar = format!("[{}{}]", "#".repeat(filled), "-".repeat(20 - filled));
                eprint!("\r{bar} {line}\x1b[K");
                if final_step {
                    eprintln!();
                }
            } else {
                eprintln!("{line}");
            }
        }
        Ok(())
    }

    /// Write `summary.json` (the final evaluation, time, threads, provenance) and return it.
    pub fn finish(self) -> Result<RunSummary, TrainError> {
        let summary = RunSummary {
            dir: self.dir.clone(),
            variant: self.variant.name.clone(),
            condition: self.condition.to_string(),
            seed: self.seed,
            steps: self.steps,
            updates: self.agent.updates(),
            seconds: self.elapsed(),
            final_eval: self.last_eval.clone().expect("the final step evaluates"),
            threads: Some(rayon::current_num_threads()),
            provenance: self.provenance.map(|p| p.finished_now()),
        };
        let path = self.dir.join("summary.json");
        let json = serde_json::to_string_pretty(&summary).expect("summary serialises");
        write_atomically(&path, json.as_bytes()).map_err(io(&path))?;
        Ok(summary)
    }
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

/// Whether a checkpoint's counters agree with each other, with the step budget and with the
/// replay buffer it carries; the message says what disagrees.
fn check_counters(
    state: &TrainState,
    replay: Option<&ReplayBuffer>,
    steps: usize,
    sac: &SacConfig,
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
