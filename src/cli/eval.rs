//! `mmrl eval`: a finished (or partial) run's checkpoint, evaluated with the mean action (one
//! episode after another, or `--batch N` side by side), and optionally its first evaluation
//! episode recorded as a GIF.

use crate::config::load_study;
use crate::engine::DeviceChoice;
use crate::engine::checkpoint::write_to_user_path;
use crate::experiment::evaluate::evaluate_batched;
use crate::experiment::evaluate_observed;
use crate::experiment::recording::EpisodeRecorder;
use crate::experiment::render::encode_gif;
use crate::experiment::step_trace::StepTrace;
use crate::plugin::Env;
use crate::sac::Agent;
use anyhow::{Context, Result, anyhow, bail};
use std::path::Path;

/// The most frames `--gif-steps` records (episodes are at most this long).
const MAX_GIF_STEPS: usize = 1_000_000;

/// GIF frame delay in hundredths of a second: 5 = 20 Hz, the driving env's step rate.
const GIF_DELAY_CS: u16 = 5;

/// What `mmrl eval` was asked.
pub(super) struct EvalRequest<'a> {
    /// The run directory.
    pub run_dir: &'a Path,
    /// Episodes to run.
    pub episodes: usize,
    /// The condition (default: the run's own).
    pub condition: Option<&'a str>,
    /// `--device`.
    pub device: &'a str,
    /// `--gif`: where episode 0's GIF goes.
    pub gif: Option<&'a Path>,
    /// `--gif-steps`.
    pub gif_steps: usize,
    /// `--trace`: where every step's CSV row goes.
    pub trace: Option<&'a Path>,
    /// `--batch`: episodes side by side.
    pub batch: usize,
}

/// Run `mmrl eval`.
pub(super) fn eval_command(request: &EvalRequest) -> Result<()> {
    let &EvalRequest { run_dir, episodes, condition, device, gif, gif_steps, trace, batch } = request;
    let device = device.parse::<DeviceChoice>()?.autodiff_device()?;
    if episodes == 0 {
        bail!("--episodes must be at least 1");
    }
    if batch == 0 || batch > crate::config::schema::MAX_EVAL_BATCH {
        bail!("--batch must be 1..={} episodes side by side, got {batch}", crate::config::schema::MAX_EVAL_BATCH);
    }
    if batch > 1 && (gif.is_some() || trace.is_some()) {
        bail!("--batch runs episodes side by side; --gif and --trace follow one episode after another: drop --batch");
    }
    if gif.is_some() && gif_steps == 0 {
        bail!("--gif-steps must be at least 1");
    }
    if gif_steps > MAX_GIF_STEPS {
        bail!("--gif-steps must be at most {MAX_GIF_STEPS} (an episode's frames), got {gif_steps}");
    }
    let LoadedRun { mut agent, mut envs, seed } = load_run(run_dir, condition, &device, batch.min(episodes))?;
    if batch > 1 {
        let started = std::time::Instant::now();
        let r = evaluate_batched(&mut agent, &mut envs, episodes, seed, 0);
        println!(
            "{}: eval return {:.2} +- {:.2} over {} episodes ({} side by side, {:.1} s)",
            run_dir.display(),
            r.mean_return,
            r.std_return,
            r.returns.len(),
            envs.len(),
            started.elapsed().as_secs_f64()
        );
        return Ok(());
    }
    let mut env = envs.swap_remove(0);
    let mut recorder = EpisodeRecorder::new(&env.spec().modalities, 0, gif_steps + 1);
    if gif.is_some() && !recorder.has_images() {
        bail!("--gif: the run's modalities include no camera (rgb, events or depth) to record");
    }
    let mut steps = StepTrace::new();
    let r = evaluate_observed(&mut agent, env.as_mut(), episodes, seed, 0, &mut |event| {
        if trace.is_some() {
            steps.observe(event);
        }
        if gif.is_some() {
            recorder.observe(event);
        }
    });
    println!(
        "{}: eval return {:.2} +- {:.2} over {} episodes",
        run_dir.display(),
        r.mean_return,
        r.std_return,
        r.returns.len()
    );
    if let Some(path) = trace {
        write_to_user_path(path, steps.to_csv().as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))?;
        println!("{}: every step of the {} episodes", path.display(), r.returns.len());
        for (name, mean, std, lo, hi) in steps.weight_summary() {
            println!("critic weight {name} per step: {mean:.3} +- {std:.3} (min {lo:.3}, max {hi:.3})");
        }
    }
    if let Some(path) = gif {
        let bytes =
            encode_gif(&recorder.frames, GIF_DELAY_CS).map_err(|e| anyhow!("cannot encode {}: {e}", path.display()))?;
        write_to_user_path(path, &bytes).with_context(|| format!("cannot write {}", path.display()))?;
        println!("{}: {} frames of evaluation episode 0", path.display(), recorder.frames.len());
    }
    Ok(())
}

/// A run's trained agent and fresh envs of its condition.
struct LoadedRun {
    agent: Agent,
    /// Fresh envs of its condition (one, or `--batch` of them).
    envs: Vec<Box<dyn Env>>,
    /// The run's seed (evaluation seeds derive from it).
    seed: u64,
}

/// Load the run at `dir` (its config, verified checkpoint and seed) for `condition` (default:
/// the run's own), with `envs` envs (at least one).
fn load_run(dir: &Path, condition: Option<&str>, device: &burn::tensor::Device, envs: usize) -> Result<LoadedRun> {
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
    let mut agent = Agent::new(v, seed, device)?;
    if !crate::experiment::checkpoint::has_checkpoint(dir) {
        let progress = crate::experiment::train::read_progress(dir)
            .map_or(String::new(), |(step, steps)| format!(" (it reached step {step} of {steps})"));
        bail!(
            "{}: no checkpoint yet{progress}: the run stopped before its first checkpoint, so there is nothing to \
             evaluate or resume; train it again from the start with `mmrl run STUDY.toml` (or `mmrl train` without \
             --resume), which starts such a run over",
            dir.display()
        );
    }
    let (state, params) = crate::experiment::checkpoint::load_verified_params(dir)?;
    if let Some(bad) = params.iter().find(|t| t.values.iter().any(|x| !x.is_finite())) {
        bail!(
            "{}: parameter `{}` holds NaN or infinite values; the network cannot be evaluated",
            dir.display(),
            bad.name
        );
    }
    if !state.finished {
        // The budget it trains for is its config's header's (`--steps` included), not `[study] steps`.
        let budget = std::fs::read_to_string(&config)
            .ok()
            .and_then(|t| crate::experiment::train::config_steps(&t))
            .unwrap_or(study.settings.steps);
        eprintln!(
            "note: {} is a partial run (checkpoint at step {} of {budget}); evaluating that checkpoint",
            dir.display(),
            state.step
        );
    }
    agent.load_params(params)?;
    let specs: Vec<_> = v.config.modality.iter().map(|m| m.spec()).collect();
    let envs = (0..envs.max(1)).map(|_| v.config.env.build(&specs, &condition)).collect::<Result<Vec<_>, _>>()?;
    Ok(LoadedRun { agent, envs, seed })
}
