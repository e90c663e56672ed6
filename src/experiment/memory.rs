//! A run's memory estimate, checked before anything is allocated: `mmrl validate` prints it,
//! and `validate`, `train`, `run` and `render` refuse a config whose estimate exceeds the
//! machine's memory (or `--max-memory`), naming the biggest item. The estimate is deliberately
//! simple (a rough guess that catches impossible sizes, not a measurement): replay at capacity
//! (frames stored once per transition; event voxels at 5 % non-zero), the update batch, encoder
//! activations (per sample 8 x its input plus 16 x the trunk's output map, for the online pass on
//! s and the two passes on s'), the cameras' render buffers (256 bytes per pixel), and the
//! parameters mmrl's core builds with their gradients and Adam state ([`core_parameters`]'s
//! list; plugin layers other than the encoders' latent heads are not counted).

use crate::config::ResolvedVariant;
use crate::plugin::{FrameStorage, ModalitySpec};

/// One item of the estimate.
#[derive(Clone, Debug, PartialEq)]
pub struct MemoryItem {
    /// What it is.
    pub name: String,
    /// Bytes.
    pub bytes: u64,
}

/// Bytes per pixel of the driving cameras' render buffers (G-buffer, radiance, depth, caches).
pub const RENDER_BYTES_PER_PIXEL: u64 = 256;
/// Share of non-zero values assumed for sparse (event) frames.
const SPARSE_DENSITY: f64 = 0.05;

fn frame_bytes(m: &ModalitySpec) -> f64 {
    let n = m.frame_len() as f64;
    match m.storage {
        FrameStorage::Sparse => 8.0 * n * SPARSE_DENSITY,
        s => s.bytes() as f64 * n,
    }
}

/// Render buffers of one camera image of `height x width` pixels.
pub fn render_bytes_at(height: usize, width: usize) -> u64 {
    (height as u64).saturating_mul(width as u64).saturating_mul(RENDER_BYTES_PER_PIXEL)
}

/// Render buffers for the image modalities (all share one render; 0 without one).
pub fn render_bytes(modalities: &[ModalitySpec]) -> u64 {
    modalities
        .iter()
        .filter_map(|m| match m.frame {
            crate::plugin::FrameShape::Image { height, width, .. } => Some(render_bytes_at(height, width)),
            _ => None,
        })
        .max()
        .unwrap_or(0)
}

/// Parameters of the parts mmrl's core builds, whatever the plugins: each encoder's latent head
/// (map -> latent, the largest layer of a pixel encoder) three times (the critic's, its target's
/// and the actor's), the aux models (`Linear -> LayerNorm -> Linear`) and the actor trunk. The
/// conv trunks, fusion layers and value heads are not counted. Each parameter costs 16 bytes: the
/// f32 weight, its gradient and Adam's two moments.
fn core_parameters(v: &ResolvedVariant) -> f64 {
    let sac = &v.config.sac;
    let a = v.env.action.dim() as f64;
    let g = v.global_dim as f64;
    let heads: f64 = v.encoded.iter().map(|e| (e.map.iter().product::<usize>() as f64 + 1.0) * e.latent as f64).sum();
    let h = sac.aux.hidden as f64;
    let aux_model = |input: f64, output: f64| (input + 1.0) * h + 2.0 * h + (h + 1.0) * output;
    let mut aux = 0.0;
    if v.runs_local_transitions() {
        aux += v.encoded.iter().map(|e| aux_model(e.latent as f64 + a, e.latent as f64)).sum::<f64>();
    }
    if sac.aux.transition_global {
        aux += aux_model(g + a, g);
    }
    if sac.aux.reward {
        aux += aux_model(g + a, 1.0);
    }
    let mut widths = vec![g];
    widths.extend(sac.actor_hidden.iter().map(|&w| w as f64));
    widths.push(2.0 * a);
    let actor: f64 = widths.windows(2).map(|w| (w[0] + 1.0) * w[1]).sum();
    3.0 * heads + aux + actor
}

/// The estimate for one variant, biggest item first.
pub fn estimate(v: &ResolvedVariant) -> Vec<MemoryItem> {
    let sac = &v.config.sac;
    let mods = &v.env.modalities;
    let action = v.env.action.dim() as f64;
    let per_transition: f64 = mods.iter().map(frame_bytes).sum::<f64>() + 4.0 * action + 30.0;
    let batch = sac.batch_size as f64;
    let obs: f64 = mods.iter().map(|m| m.observation_shape().iter().product::<usize>() as f64).sum();
    let maps: f64 = v.encoded.iter().map(|e| e.map.iter().product::<usize>() as f64).sum();
    let activations = 3.0 * batch * (8.0 * obs + 16.0 * maps) * 4.0;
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
        MemoryItem { name: "render buffers (two envs: training and evaluation)".into(), bytes: 2 * render_bytes(mods) },
        MemoryItem {
            name: "parameters with gradients and Adam state (encoder latent heads, aux models, actor trunk)".into(),
            bytes: (16.0 * core_parameters(v)) as u64,
        },
    ];
    items.sort_by_key(|i| std::cmp::Reverse(i.bytes));
    items
}

/// The machine's memory in bytes (`MemTotal` of /proc/meminfo), if known.
pub fn machine_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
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

/// The memory limit of this process's cgroup (v2 `memory.max`, or v1 `memory.limit_in_bytes`) in
/// bytes, if one is set.
pub fn cgroup_limit() -> Option<u64> {
    let own = std::fs::read_to_string("/proc/self/cgroup").ok()?;
    // v2: one line `0::/path`; v1: `N:memory:/path`.
    let (v2, v1) = own.lines().fold((None, None), |(v2, v1), l| {
        let mut parts = l.splitn(3, ':');
        match (parts.next(), parts.next(), parts.next()) {
            (Some("0"), Some(""), Some(path)) => (Some(path.to_string()), v1),
            (_, Some(c), Some(path)) if c.split(',').any(|c| c == "memory") => (v2, Some(path.to_string())),
            _ => (v2, v1),
        }
    });
    let read = |file: String| std::fs::read_to_string(file).ok().and_then(|t| t.trim().parse::<u64>().ok());
    v2.and_then(|p| read(format!("/sys/fs/cgroup{p}/memory.max")))
        .or_else(|| v1.and_then(|p| read(format!("/sys/fs/cgroup/memory{p}/memory.limit_in_bytes"))))
        // v1 reports "no limit" as a huge number.
        .filter(|&b| b < 1 << 60)
}

/// The smallest of the machine's memory, the address-space limit and the cgroup limit, with
/// what it is; `None` when none is known.
pub fn memory_limit() -> Option<(u64, &'static str)> {
    [
        machine_memory().map(|b| (b, "the machine's memory")),
        address_space_limit().map(|b| (b, "the process's address-space limit (ulimit -v)")),
        cgroup_limit().map(|b| (b, "the cgroup's memory limit")),
    ]
    .into_iter()
    .flatten()
    .min_by_key(|(b, _)| *b)
}

/// `bytes` as GiB with one decimal.
pub fn gib(bytes: u64) -> String {
    format!("{:.1} GiB", bytes as f64 / f64::from(1u32 << 30))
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
