//! Run checkpoints: everything needed to continue a run exactly where it stopped.
//!
//! `checkpoint/` holds `params.safetensors` (every parameter by name), `optimizer.bin` (each
//! network's Adam state), `state.json` (counters, random-generator states, metrics so far, the
//! config hash) and, when enabled, `replay.bin`. Checkpoints are taken at episode boundaries, so
//! the env's state is just the seed of the next reset. A new checkpoint is written beside the old
//! one (`checkpoint.new/`) and swapped in by renames; a killed write never damages the last good
//! checkpoint. `state.json`, written last, holds the SHA-256 of every other file; loading
//! verifies each before reading it, so a flipped bit anywhere is refused with the file's name.

use crate::engine::checkpoint::parse_safetensors;
use crate::engine::checkpoint::write_atomically;
use crate::engine::{CheckpointError, NamedTensor, save_safetensors};
use crate::experiment::evaluate::EvalResult;
use crate::replay::ReplayBuffer;
use crate::sac::{Agent, AgentState, RngState};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The trainer's state at a checkpoint.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TrainState {
    /// Hash of the fully resolved run config; a checkpoint from another config is refused.
    pub config_hash: String,
    /// Env steps done.
    pub step: usize,
    /// Episodes finished (the next reset uses this).
    pub episode: u64,
    /// The trainer's generator (random actions, replay sampling).
    pub rng: RngState,
    /// The agent's counters and noise generator.
    pub agent: AgentState,
    /// metrics.csv so far.
    pub metrics: String,
    /// eval.csv so far.
    pub eval_csv: String,
    /// The last evaluation.
    pub last_eval: Option<EvalResult>,
    /// The last finished episode's return.
    pub last_return: Option<f64>,
    /// Seconds spent in updates so far.
    pub update_seconds: f64,
    /// Wall-clock seconds of training so far.
    pub elapsed: f64,
    /// Whether the run finished.
    pub finished: bool,
    /// File name -> SHA-256 (hex) of every other file of the checkpoint.
    #[serde(default)]
    pub checksums: BTreeMap<String, String>,
}

/// The file beside `state.json` holding the SHA-256 (hex) of its bytes, so an edit of any
/// counter (the episode count, the generator's position) is refused. Absent only in checkpoints
/// written before it was recorded, which also record no per-file checksums (their state.json is
/// accepted unchecked); missing beside a state.json that records checksums, it is refused.
pub const STATE_CHECKSUM_FILE: &str = "state.json.sha256";

/// SHA-256 of `bytes`, hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes).iter().map(|b| format!("{b:02x}")).collect()
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> CheckpointError + '_ {
    move |error| CheckpointError::Io { path: path.to_path_buf(), error }
}

fn corrupt(path: &Path, reason: impl Into<String>) -> CheckpointError {
    CheckpointError::Corrupt { path: path.to_path_buf(), reason: reason.into() }
}

/// The checkpoint directory of a run.
pub fn checkpoint_dir(run: &Path) -> PathBuf {
    run.join("checkpoint")
}

/// Whether a run directory has a (complete) checkpoint.
pub fn has_checkpoint(run: &Path) -> bool {
    checkpoint_dir(run).join("state.json").is_file() || run.join("checkpoint.old").join("state.json").is_file()
}

/// Write a checkpoint of `agent`, `state` and optionally `replay` into `run/checkpoint/`.
pub fn save(
    run: &Path,
    state: &TrainState,
    agent: &Agent,
    replay: Option<&ReplayBuffer>,
) -> Result<(), CheckpointError> {
    let fresh = run.join("checkpoint.new");
    let _ = std::fs::remove_dir_all(&fresh);
    std::fs::create_dir_all(&fresh).map_err(io(&fresh))?;
    let mut checksums = BTreeMap::new();
    let p = fresh.join("params.safetensors");
    save_safetensors(&p, &agent.named_params())?;
    // Hash what is on disk, so the checksum also covers the write.
    checksums.insert("params.safetensors".to_string(), sha256_hex(&std::fs::read(&p).map_err(io(&p))?));
    let optim = bincode::serialize(&agent.optimizer_states()).expect("optimiser states serialise");
    let p = fresh.join("optimizer.bin");
    write_atomically(&p, &optim).map_err(io(&p))?;
    checksums.insert("optimizer.bin".to_string(), sha256_hex(&optim));
    if let Some(r) = replay {
        let p = fresh.join("replay.bin");
        let bytes = r.to_bytes();
        write_atomically(&p, &bytes).map_err(io(&p))?;
        checksums.insert("replay.bin".to_string(), sha256_hex(&bytes));
    }
    // state.json last: its presence marks a complete checkpoint.
    let state = TrainState { checksums, ..state.clone() };
    let text = serde_json::to_string(&state).expect("state serialises");
    let sum = fresh.join(STATE_CHECKSUM_FILE);
    write_atomically(&sum, sha256_hex(text.as_bytes()).as_bytes()).map_err(io(&sum))?;
    let p = fresh.join("state.json");
    write_atomically(&p, text.as_bytes()).map_err(io(&p))?;
    let current = checkpoint_dir(run);
    let old = run.join("checkpoint.old");
    let _ = std::fs::remove_dir_all(&old);
    if current.exists() {
        std::fs::rename(&current, &old).map_err(io(&current))?;
    }
    std::fs::rename(&fresh, &current).map_err(io(&fresh))?;
    let _ = std::fs::remove_dir_all(&old);
    Ok(())
}

/// The directory holding the run's last complete checkpoint and its parsed `state.json`.
fn read_state(run: &Path) -> Result<(PathBuf, TrainState), CheckpointError> {
    let mut dir = checkpoint_dir(run);
    if !dir.join("state.json").is_file() {
        // A crash between the two renames of `save` leaves the previous checkpoint here.
        dir = run.join("checkpoint.old");
    }
    let p = dir.join("state.json");
    let text = std::fs::read_to_string(&p).map_err(io(&p))?;
    let sum = dir.join(STATE_CHECKSUM_FILE);
    let recorded = std::fs::read_to_string(&sum);
    if let Ok(want) = &recorded
        && want.trim() != sha256_hex(text.as_bytes())
    {
        return Err(corrupt(
            &p,
            "its own SHA-256 does not match: the state was edited or damaged (counters, generator \
             position); a resume from it would not give the uninterrupted run's numbers",
        ));
    }
    let state: TrainState = serde_json::from_str(&text).map_err(|e| corrupt(&p, e.to_string()))?;
    // Checkpoints that record per-file checksums were written with the state's own checksum too:
    // without it, an edit of the counters could not be told from the real state.
    if let Err(e) = recorded
        && !state.checksums.is_empty()
    {
        return Err(corrupt(
            &sum,
            format!(
                "cannot be read ({e}), and state.json beside it records per-file checksums, so it was \
                 written too: without it an edited state (episode count, generator position) cannot be \
                 told from the real one; the checkpoint is refused"
            ),
        ));
    }
    Ok((dir, state))
}

/// The bytes of checkpoint file `name`, once they match the checksum `state.json` recorded.
fn verified(dir: &Path, state: &TrainState, name: &str) -> Result<Vec<u8>, CheckpointError> {
    let p = dir.join(name);
    let bytes = std::fs::read(&p).map_err(io(&p))?;
    let Some(want) = state.checksums.get(name) else {
        return Err(corrupt(
            &p,
            "state.json lists no checksum for it (an older or damaged checkpoint); it cannot be verified",
        ));
    };
    let got = sha256_hex(&bytes);
    if &got != want {
        return Err(corrupt(
            &p,
            format!("its SHA-256 is {got}, state.json recorded {want}: the file changed since it was written"),
        ));
    }
    Ok(bytes)
}

/// Load the run's checkpoint into `agent`; returns the trainer state and the replay buffer (if
/// one was saved). Refuses a checkpoint whose config hash differs from `config_hash`, and any
/// file that does not match its recorded checksum (nothing is written either way).
pub fn load(
    run: &Path,
    config_hash: &str,
    agent: &mut Agent,
) -> Result<(TrainState, Option<ReplayBuffer>), CheckpointError> {
    let (dir, state) = read_state(run)?;
    if state.config_hash != config_hash {
        return Err(CheckpointError::Foreign {
            path: dir.join("state.json"),
            reason: format!(
                "it was written by a different config (hash {} vs {config_hash}); use a fresh output directory",
                state.config_hash
            ),
        });
    }
    let p = dir.join("params.safetensors");
    agent.load_params(parse_safetensors(&p, &verified(&dir, &state, "params.safetensors")?)?)?;
    let p = dir.join("optimizer.bin");
    let bytes = verified(&dir, &state, "optimizer.bin")?;
    let optim: Vec<(String, Vec<u8>)> = bincode::deserialize(&bytes).map_err(|e| corrupt(&p, e.to_string()))?;
    agent.load_optimizer_states(&optim)?;
    agent.set_state(&state.agent);
    let p = dir.join("replay.bin");
    let replay = if p.is_file() || state.checksums.contains_key("replay.bin") {
        let bytes = verified(&dir, &state, "replay.bin")?;
        Some(ReplayBuffer::from_bytes(&bytes).ok_or_else(|| corrupt(&p, "not a replay buffer"))?)
    } else {
        None
    };
    Ok((state, replay))
}

/// The trainer state and the verified parameters of a run's checkpoint (for `mmrl eval`).
pub fn load_verified_params(run: &Path) -> Result<(TrainState, Vec<NamedTensor>), CheckpointError> {
    let (dir, state) = read_state(run)?;
    let p = dir.join("params.safetensors");
    let params = parse_safetensors(&p, &verified(&dir, &state, "params.safetensors")?)?;
    Ok((state, params))
}

/// A short stable hash of text (FNV-1a, hex).
pub fn config_hash(text: &str) -> String {
    format!("{:016x}", crate::engine::net::stable_id(text))
}
