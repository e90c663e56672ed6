//! How much memory an env's cameras need and how much the machine has, so that every front end
//! (the `mmrl` CLI, the Python package) refuses an impossible camera size with a message instead
//! of an aborted allocation.

use crate::{FrameShape, ModalitySpec};

/// Bytes per pixel of the driving cameras' render buffers (G-buffer, radiance, depth, caches).
pub const RENDER_BYTES_PER_PIXEL: u64 = 256;

/// Render buffers of one camera image of `height x width` pixels (saturating).
pub fn render_bytes_at(height: usize, width: usize) -> u64 {
    (height as u64).saturating_mul(width as u64).saturating_mul(RENDER_BYTES_PER_PIXEL)
}

/// Render buffers for the image modalities of one env (all share one render; 0 without one).
pub fn render_bytes(modalities: &[ModalitySpec]) -> u64 {
    modalities
        .iter()
        .filter_map(|m| match m.frame {
            FrameShape::Image { height, width, .. } => Some(render_bytes_at(height, width)),
            _ => None,
        })
        .max()
        .unwrap_or(0)
}

/// Bytes of one observation as `f32` (what a front end hands out per step; saturating).
pub fn observation_bytes(modalities: &[ModalitySpec]) -> u64 {
    modalities
        .iter()
        .map(|m| (m.frame_len() as u64).saturating_mul(m.stack as u64).saturating_mul(4))
        .fold(0, u64::saturating_add)
}

/// The machine's memory in bytes (`MemTotal` of /proc/meminfo), if known.
pub fn machine_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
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

/// The smaller of the machine's memory and the cgroup's limit, with what it is; `None` when
/// neither is known (mmrl's CLI adds the address-space limit, which needs libc).
pub fn system_limit() -> Option<(u64, &'static str)> {
    [machine_memory().map(|b| (b, "the machine's memory")), cgroup_limit().map(|b| (b, "the cgroup's memory limit"))]
        .into_iter()
        .flatten()
        .min_by_key(|(b, _)| *b)
}

/// `bytes` as GiB with one decimal.
pub fn gib(bytes: u64) -> String {
    format!("{:.1} GiB", bytes as f64 / f64::from(1u32 << 30))
}

/// Refuse `envs` envs of `modalities` when their render buffers and observations need more than
/// `budget` bytes (`source` says where the budget comes from); the message names the largest
/// camera, its size and what it needs.
pub fn check_cameras(modalities: &[ModalitySpec], envs: usize, budget: u64, source: &str) -> Result<(), String> {
    let per_env = render_bytes(modalities).saturating_add(observation_bytes(modalities));
    let total = per_env.saturating_mul(envs as u64);
    if total <= budget {
        return Ok(());
    }
    let camera = modalities
        .iter()
        .filter_map(|m| match m.frame {
            FrameShape::Image { height, width, .. } => Some((m, height, width)),
            _ => None,
        })
        .max_by_key(|(_, h, w)| (*h as u64).saturating_mul(*w as u64));
    let what = match camera {
        Some((m, h, w)) => format!("the `{}` camera's {h} x {w} pixels", m.name),
        None => "the observations".to_string(),
    };
    Err(format!(
        "{what} need about {} per env ({RENDER_BYTES_PER_PIXEL} bytes per pixel of render buffers, plus the \
         observation) x {envs} env(s), more than the {} available ({source}); use fewer pixels (size, height, width)",
        gib(per_env),
        gib(budget)
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sensor_config::image_spec;

    #[test]
    fn a_camera_beyond_the_budget_is_refused_naming_it() {
        let rgb = image_spec("rgb", "rgb", 3, (1_000_000, 1_000_000, 1), crate::FrameStorage::U8);
        let err = check_cameras(std::slice::from_ref(&rgb), 1, 24 << 30, "the machine's memory").unwrap_err();
        assert!(err.contains("`rgb` camera's 1000000 x 1000000 pixels") && err.contains("24.0 GiB"), "{err}");
        let small = image_spec("rgb", "rgb", 3, (64, 64, 1), crate::FrameStorage::U8);
        assert!(check_cameras(std::slice::from_ref(&small), 8, 24 << 30, "x").is_ok());
        // Many envs of a fine size add up.
        assert!(check_cameras(std::slice::from_ref(&small), 1 << 20, 1 << 30, "x").is_err());
    }
}
