//! `engine::heap::keep_freed_memory` keeps freed blocks for reuse: blocks freed and asked for
//! again come back without page faults, where glibc's defaults (the same binary with the
//! opt-out set, run as a child process) take every page from the kernel again.
//!
//! Its own binary without libtest's harness (`Cargo.toml`): the measurement must run on the
//! main thread of a process whose malloc was set before any other thread allocated.

use mmrl::engine::heap::{HeapSetting, OPT_OUT_VARIABLE, keep_freed_memory};

/// Set in the child process, which prints its faults instead of checking them.
const CHILD_VARIABLE: &str = "MMRL_HEAP_TEST_CHILD";
/// Blocks per round and their size: together more than twice one block, so glibc's default
/// trims them from the heap's top when they are freed.
const BLOCKS: usize = 3;
const BLOCK_BYTES: usize = 24 << 20;
/// The fewest faults fresh memory of a round can take: one per 2 MiB where the kernel backs it
/// with transparent huge pages (`always`), one per 4 KiB page otherwise (`madvise`, `never`).
const FRESH_FAULTS_AT_LEAST: i64 = (BLOCKS * BLOCK_BYTES / (2 << 20)) as i64;

fn minor_faults() -> i64 {
    // SAFETY: `rusage` is a plain C struct, for which all zeros is a valid value.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: getrusage only writes the struct it is given.
    assert_eq!(unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut usage) }, 0);
    usage.ru_minflt
}

/// One round: BLOCKS blocks allocated, every byte written, all freed.
fn round() {
    let blocks: Vec<Vec<u8>> = (0..BLOCKS).map(|i| vec![i as u8 + 1; BLOCK_BYTES]).collect();
    assert!(blocks.iter().all(|b| b[BLOCK_BYTES / 2] != 0));
}

/// Minor page faults of the third of three rounds.
fn faults_of_a_reuse_round() -> i64 {
    round();
    round();
    let before = minor_faults();
    round();
    minor_faults() - before
}

fn main() {
    let setting = keep_freed_memory();
    if std::env::var_os(CHILD_VARIABLE).is_some() {
        assert_eq!(setting, HeapSetting::OptedOut);
        println!("{}", faults_of_a_reuse_round());
        return;
    }
    if !cfg!(all(target_os = "linux", target_env = "gnu")) {
        assert_eq!(setting, HeapSetting::Unsupported);
        println!("heap_retention: not glibc, nothing to check");
        return;
    }
    assert_eq!(setting, HeapSetting::Kept, "glibc refused a setting");
    let bytes = BLOCKS * BLOCK_BYTES;
    let kept = faults_of_a_reuse_round();
    assert!(
        kept < FRESH_FAULTS_AT_LEAST / 4,
        "{kept} page faults in a reuse round of {bytes} bytes with the setting: the blocks were not kept"
    );

    let child = std::process::Command::new(std::env::current_exe().unwrap())
        .env(CHILD_VARIABLE, "1")
        .env(OPT_OUT_VARIABLE, "0")
        .output()
        .unwrap();
    assert!(child.status.success(), "child: {}", String::from_utf8_lossy(&child.stderr));
    let default: i64 = String::from_utf8_lossy(&child.stdout).trim().parse().unwrap();
    assert!(
        default >= FRESH_FAULTS_AT_LEAST / 2,
        "glibc's defaults gave only {default} faults in a round of {bytes} bytes: the check would not tell"
    );
    println!("heap_retention: reuse round of {bytes} bytes: {kept} page faults kept, {default} with glibc's defaults");
}
