//! Freed memory kept for the next update: glibc's `malloc` told, once at program start, to serve
//! every thread from one heap that it neither trims nor hands back to the kernel.
//!
//! An update frees its large tensors (conv4's first map at 64 px, batch 128, is 15.7-29.6 MB) and
//! asks for the same sizes again in the next one. With glibc's defaults each rayon worker has an
//! arena of its own, whose heaps (64 MiB at most) are unmapped as soon as they are empty, and the
//! main heap is trimmed when more than twice the last large block is free at its top; the next
//! update then takes every page again from the kernel, which zeroes it on the first touch. Over
//! a criterion run of the 64 px `paper` update on the Zen 3 VM (one binary, three rounds each
//! way) that was 0.61-0.75 M page faults and 2.7-2.9 s of system time; with
//! [`keep_freed_memory`] 0.195-0.196 M (the heap's first growth) and 1.0-1.1 s, the kernel's
//! share of the update threads' samples 4.1 % -> 1.9 % (docs/results/speed-zen3/heap-ab.txt).
//! Where a value lives changes no arithmetic: the same bits (`tests/update_pinned.rs`).
//!
//! The price is resident memory: a process keeps the most it has had live at once. Set
//! [`OPT_OUT_VARIABLE`] to `0` to keep glibc's defaults (the same binary, for an A/B). On other C
//! libraries this does nothing.

/// Environment variable that switches [`keep_freed_memory`] off when set to `0`.
pub const OPT_OUT_VARIABLE: &str = "MMRL_KEEP_FREED_MEMORY";

/// Largest block served from the heap rather than by its own `mmap` (glibc accepts at most
/// 32 MiB on 64-bit targets); larger ones are still mapped and unmapped one by one.
pub const MMAP_THRESHOLD_BYTES: i32 = 32 << 20;

/// What [`keep_freed_memory`] did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HeapSetting {
    /// Every setting was taken: one arena, blocks up to [`MMAP_THRESHOLD_BYTES`] from the heap,
    /// no trimming.
    Kept,
    /// [`OPT_OUT_VARIABLE`] is `0`: glibc's defaults left as they are.
    OptedOut,
    /// Not glibc: nothing to set.
    Unsupported,
    /// glibc refused the setting named (its `mallopt` parameter).
    Refused(&'static str),
}

/// Tell glibc's `malloc` to keep freed memory for reuse (see the module docs). Call it first
/// thing in `main`, before any thread allocates: threads that already have an arena keep it.
pub fn keep_freed_memory() -> HeapSetting {
    if std::env::var(OPT_OUT_VARIABLE).is_ok_and(|v| v.trim() == "0") {
        return HeapSetting::OptedOut;
    }
    set_glibc_options()
}

#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn set_glibc_options() -> HeapSetting {
    let settings = [
        ("M_ARENA_MAX", libc::M_ARENA_MAX, 1),
        ("M_MMAP_THRESHOLD", libc::M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES),
        ("M_TRIM_THRESHOLD", libc::M_TRIM_THRESHOLD, i32::MAX),
    ];
    for (name, parameter, value) in settings {
        // SAFETY: mallopt only changes malloc's tuning parameters; it returns 0 on a refusal.
        if unsafe { libc::mallopt(parameter, value) } != 1 {
            return HeapSetting::Refused(name);
        }
    }
    HeapSetting::Kept
}

#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
fn set_glibc_options() -> HeapSetting {
    HeapSetting::Unsupported
}
