//! A run's memory estimate, checked before anything is allocated: `mmrl validate` prints it,
//! and `validate`, `train`, `run` and `render` refuse a config whose estimate exceeds the
//! machine's memory (or `--max-memory`), naming the biggest item. The estimate is deliberately
//! simple (a rough guess that catches impossible sizes, not a measurement): replay at capacity
//! (frames stored once per transition; event voxels at 5 % non-zero), the update batch, encoder
//! activations (per sample 8 x its input plus 16 x the trunk's output map, for the online pass on
//! s and the two passes on s', plus what the fusion declares it keeps: attention tokens and
//! scores), the cameras' render buffers (256 bytes per pixel), the process itself, and every
//! parameter the run builds with its gradient, Adam state and target copy ([`parameter_count`]:
//! the plugins count their own layers through `parameter_count` on their config traits; a
//! plugin that gives no count is named in the estimate as left out).

use crate::config::{ResolvedVariant, UpdateSchedule};
use crate::plugin::{FrameStorage, ModalitySpec, parameters};

/// One item of the estimate.
#[derive(Clone, Debug, PartialEq)]
pub struct MemoryItem {
    /// What it is.
    pub name: String,
    /// Bytes.
    pub bytes: u64,
}

pub use mmrl_env::memory::{
    RENDER_BYTES_PER_PIXEL, cgroup_limit, gib, machine_memory, render_bytes, render_bytes_at, system_limit,
};
/// What a training process holds before any of the items above: code, the allocator's arena,
/// thread stacks, burn's runtime (a tiny pendulum run peaks at 34 MiB; 64 MiB for margin).
pub const PROCESS_BYTES: u64 = 64 << 20;
/// Share of non-zero values assumed for sparse (event) frames.
const SPARSE_DENSITY: f64 = 0.05;

fn frame_bytes(m: &ModalitySpec) -> f64 {
    let n = m.frame_len() as f64;
    match m.storage {
        FrameStorage::Sparse => 8.0 * n * SPARSE_DENSITY,
        s => s.bytes() as f64 * n,
    }
}

/// Every parameter a run builds, counted from its configs before anything is allocated.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ParameterCount {
    /// Parameters that train: each has its weight, a gradient and Adam's two moments.
    pub trained: u64,
    /// Of those, the ones a second Adam also steps (the critic's encoders and fusion under the
    /// `paper` schedule, whose encoder optimiser keeps its own two moments).
    pub second_optimizer: u64,
    /// Parameters of the target copies (critic encoders, fusion, value): weights only.
    pub targets: u64,
    /// Parts whose plugin gives no count (`EncoderConfig::parameter_count` and its kin return
    /// `None`); they are left out of the totals.
    pub uncounted: Vec<String>,
}

impl ParameterCount {
    /// The bytes they take: 4 per weight, 4 per gradient, 8 per Adam state (two f32 moments).
    pub fn bytes(&self) -> u64 {
        let weights = self.trained.saturating_add(self.targets);
        parameters::total([
            weights.saturating_mul(4),
            self.trained.saturating_mul(4 + 8),
            self.second_optimizer.saturating_mul(8),
        ])
    }

    /// The weights alone (what `Agent::named_params` holds, every copy).
    pub fn weights(&self) -> u64 {
        self.trained.saturating_add(self.targets)
    }
}

/// The parameters of every network of `v`: per modality the encoder (trunk and the critic's
/// head), the actor's own projection heads where the fusion reads latents, the critic's and the
/// actor's fusion, the value estimator, the policy trunk, the temperature, the aux models
/// (`Linear -> LayerNorm -> Linear`), and the target copies of encoders, fusion and value.
pub fn parameter_count(v: &ResolvedVariant) -> ParameterCount {
    let sac = &v.config.sac;
    let a = v.env.action.dim();
    let g = v.global_dim;
    let mut uncounted = Vec::new();
    let mut known = |what: String, n: Option<u64>| {
        n.unwrap_or_else(|| {
            uncounted.push(what);
            0
        })
    };
    let mut encoders = 0u64;
    let mut actor_heads = 0u64;
    for (e, m) in v.encoders.iter().zip(&v.env.modalities) {
        let kind = e.typetag_name();
        encoders = encoders.saturating_add(known(format!("encoder `{kind}` of `{}`", m.name), e.parameter_count(m)));
        if v.config.fusion.reads_latents() {
            let head = e.projection_parameter_count(m);
            actor_heads = actor_heads.saturating_add(known(format!("actor head `{kind}` of `{}`", m.name), head));
        }
    }
    let fusion =
        known(format!("fusion `{}`", v.config.fusion.typetag_name()), v.config.fusion.parameter_count(&v.encoded));
    let value = known(format!("value `{}`", v.config.value.typetag_name()), v.config.value.parameter_count(&v.value));
    let h = sac.aux.hidden;
    let aux_model = |input: usize, output: usize| {
        parameters::total([parameters::linear(input, h), parameters::layer_norm(h), parameters::linear(h, output)])
    };
    let mut aux = 0u64;
    if v.runs_local_transitions() {
        aux = parameters::total(v.encoded.iter().map(|e| aux_model(e.latent.saturating_add(a), e.latent)));
    }
    if sac.aux.transition_global {
        aux = aux.saturating_add(aux_model(g.saturating_add(a), g));
    }
    if sac.aux.reward {
        aux = aux.saturating_add(aux_model(g.saturating_add(a), 1));
    }
    let policy = parameters::mlp(g, &sac.actor_hidden, 2 * a);
    let temperature = 1;
    let critic = parameters::total([encoders, fusion, value]);
    ParameterCount {
        trained: parameters::total([critic, actor_heads, fusion, aux, policy, temperature]),
        second_optimizer: if sac.schedule == UpdateSchedule::Paper { encoders.saturating_add(fusion) } else { 0 },
        targets: critic,
        uncounted,
    }
}

/// The estimate's name for the parameters: how many, and what it could not count.
fn parameters_item_name(c: &ParameterCount) -> String {
    let mut name = format!(
        "parameters ({} trained with gradients and Adam state, {} in target copies)",
        human_count(c.trained),
        human_count(c.targets)
    );
    if !c.uncounted.is_empty() {
        name.push_str(&format!("; not counted (the plugin gives no count): {}", c.uncounted.join(", ")));
    }
    name
}

/// `n` with a k / M / G suffix.
fn human_count(n: u64) -> String {
    match n {
        0..1_000 => n.to_string(),
        1_000..1_000_000 => format!("{:.1}k", n as f64 / 1e3),
        1_000_000..1_000_000_000 => format!("{:.1}M", n as f64 / 1e6),
        _ => format!("{:.1}G", n as f64 / 1e9),
    }
}

/// The estimate for one variant, biggest item first.
pub fn estimate(v: &ResolvedVariant) -> Vec<MemoryItem> {
    let sac = &v.config.sac;
    let mods = &v.env.modalities;
    let action = v.env.action.dim() as f64;
    let per_transition: f64 = mods.iter().map(frame_bytes).sum::<f64>() + 4.0 * action + 30.0;
    let batch = sac.batch_size as f64;
    let obs: f64 = mods.iter().map(|m| m.observation_shape().iter().product::<usize>() as f64).sum();
    let study = &v.config.study;
    let eval_envs = study.eval_batch.min(study.eval_episodes.max(study.final_eval_episodes)).max(1);
    let maps: f64 = v.encoded.iter().map(|e| e.map.iter().product::<usize>() as f64).sum();
    let fusion = v.config.fusion.activation_floats(&v.encoded) as f64;
    let activations = 3.0 * batch * (8.0 * obs + 16.0 * maps + fusion) * 4.0;
    let counted = parameter_count(v);
    let mut items = vec![
        MemoryItem {
            name: format!("replay buffer ({} transitions)", sac.replay_capacity),
            bytes: (sac.replay_capacity as f64 * per_transition) as u64,
        },
        MemoryItem {
            name: format!("update batch ({} x s, s')", sac.batch_size),
            bytes: (2.0 * batch * obs * 4.0) as u64,
        },
        MemoryItem { name: format!("encoder activations (batch {})", sac.batch_size), bytes: activations as u64 },
        MemoryItem {
            name: format!("render buffers ({} envs: training and evaluation)", 1 + eval_envs),
            bytes: (1 + eval_envs as u64) * render_bytes(mods),
        },
        MemoryItem { name: parameters_item_name(&counted), bytes: counted.bytes() },
        MemoryItem { name: "the process itself (code, allocator, threads)".into(), bytes: PROCESS_BYTES },
    ];
    items.sort_by_key(|i| std::cmp::Reverse(i.bytes));
    items
}

/// The process's address-space limit (`ulimit -v`, RLIMIT_AS) in bytes, if one is set.
pub fn address_space_limit() -> Option<u64> {
    let mut limit = libc::rlimit { rlim_cur: 0, rlim_max: 0 };
    // SAFETY: getrlimit writes one rlimit into the struct it is given.
    let ok = unsafe { libc::getrlimit(libc::RLIMIT_AS, &mut limit) } == 0;
    // rlim_t is u64 here but not on every target.
    #[allow(clippy::unnecessary_cast)]
    let current = limit.rlim_cur as u64;
    (ok && limit.rlim_cur != libc::RLIM_INFINITY).then_some(current)
}

/// The smallest of the machine's memory, the address-space limit and the cgroup limit, with
/// what it is; `None` when none is known.
pub fn memory_limit() -> Option<(u64, &'static str)> {
    [system_limit(), address_space_limit().map(|b| (b, "the process's address-space limit (ulimit -v)"))]
        .into_iter()
        .flatten()
        .min_by_key(|(b, _)| *b)
}

/// Refuse `items` (one variant's estimate) if their sum exceeds `budget` bytes; the error names
/// the variant, the total and the biggest item.
pub fn check(variant: &str, items: &[MemoryItem], budget: u64) -> Result<(), String> {
    check_against(variant, items, budget, "--max-memory")
}

/// [`check`], naming where the budget comes from (`--max-memory`, `ulimit -v`, ...).
pub fn check_against(variant: &str, items: &[MemoryItem], budget: u64, source: &str) -> Result<(), String> {
    let total: u64 = items.iter().map(|i| i.bytes).fold(0, u64::saturating_add);
    if total <= budget {
        return Ok(());
    }
    let biggest = items.iter().max_by_key(|i| i.bytes).expect("items are never empty");
    Err(format!(
        "variant `{variant}` needs about {} of memory, more than the {} available ({source}); \
         the biggest item is the {} at {}",
        gib(total),
        gib(budget),
        biggest.name,
        gib(biggest.bytes)
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_check_names_the_biggest_item() {
        let items = vec![
            MemoryItem { name: "replay buffer (10 transitions)".into(), bytes: 3 << 30 },
            MemoryItem { name: "update batch".into(), bytes: 1 << 30 },
        ];
        assert!(check("v", &items, 4 << 30).is_ok());
        let err = check("v", &items, 2 << 30).unwrap_err();
        assert!(err.contains("4.0 GiB") && err.contains("replay buffer (10 transitions) at 3.0 GiB"), "{err}");
    }
}
