//! [`keep_freed_memory`]: glibc's malloc told to keep the update's large buffers for reuse.
//!
//! An update allocates and frees the same activation- and gradient-sized buffers (hundreds of
//! KiB to a few MiB) every step. glibc serves blocks above its mmap threshold (128 KiB at start,
//! raised only when such a block is freed, at most to 32 MiB) with fresh `mmap`s and gives them
//! back with `munmap`, and trims the heap's free top past 128 KiB; each new page then costs a
//! page fault and the kernel's zeroing. Raising both thresholds once per process lets freed
//! blocks be reused instead. Only where they come from changes, never a value: results are the
//! same bits. Other platforms' allocators (and glibc runs whose `GLIBC_TUNABLES` already set a
//! malloc tunable) are left as they are.

/// Blocks up to this size come from the heap and are reused after `free`.
pub const MMAP_THRESHOLD: usize = 64 << 20;

/// Free memory at the heap's top is given back to the system only past this size.
pub const TRIM_THRESHOLD: usize = 256 << 20;

/// Sets glibc's mmap and trim thresholds to [`MMAP_THRESHOLD`] and [`TRIM_THRESHOLD`], once per
/// process (later calls do nothing). Returns whether they are in force: `false` off glibc, or
/// where `GLIBC_TUNABLES` names a `glibc.malloc.` tunable (the user's choice is kept).
pub fn keep_freed_memory() -> bool {
    static SET: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *SET.get_or_init(|| {
        let user_tuned = std::env::var("GLIBC_TUNABLES").is_ok_and(|t| t.contains("glibc.malloc."));
        !user_tuned && set_thresholds()
    })
}

#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn set_thresholds() -> bool {
    let int = |v: usize| libc::c_int::try_from(v).expect("threshold fits a C int");
    // SAFETY: mallopt only changes the allocator's parameters; it is thread-safe in glibc.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, int(MMAP_THRESHOLD)) == 1
            && libc::mallopt(libc::M_TRIM_THRESHOLD, int(TRIM_THRESHOLD)) == 1
    }
}

#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
fn set_thresholds() -> bool {
    false
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_thresholds_are_set_once_and_reported() {
        let first = keep_freed_memory();
        assert_eq!(keep_freed_memory(), first, "a second call reports the same");
        let tuned = std::env::var("GLIBC_TUNABLES").is_ok_and(|t| t.contains("glibc.malloc."));
        assert_eq!(first, cfg!(all(target_os = "linux", target_env = "gnu")) && !tuned);
        // Allocations still work and hold what is written, below and above the old threshold.
        for len in [1 << 10, 1 << 18, 1 << 22] {
            let v = vec![1.5f32; len];
            assert!(v.iter().all(|&x| x == 1.5));
        }
    }
}
