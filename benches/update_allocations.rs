//! Heap allocations per update, counted: a counting global allocator around the system one, and
//! HAVE's update at the mini studies' scale (RGB + events at 32 px, `sac-ae`, `concat`, batch 32)
//! and at 64 px (`conv4`, batch 128), each schedule, after two warm-up updates. Prints calls to
//! `alloc` / `realloc` per update and the bytes they asked for; a count, not a timing (the
//! counter's atomic adds would bias `update_step`'s times, so it lives in its own binary).
//!
//!   cargo bench --bench update_allocations

use mmrl::config::{Study, parse_study};
use mmrl::engine::device::cpu;
use mmrl::sac::Agent;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::alloc::{GlobalAlloc, Layout, System};
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};

#[path = "../tests/common/mod.rs"]
mod common;

/// The system allocator, counting the calls that ask for memory and the bytes asked for.
struct Counting;

static CALLS: AtomicU64 = AtomicU64::new(0);
static BYTES: AtomicU64 = AtomicU64::new(0);

// SAFETY: every call is forwarded unchanged to the system allocator.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        CALLS.fetch_add(1, Relaxed);
        BYTES.fetch_add(layout.size() as u64, Relaxed);
        // SAFETY: the caller's contract, forwarded.
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        CALLS.fetch_add(1, Relaxed);
        BYTES.fetch_add(layout.size() as u64, Relaxed);
        // SAFETY: the caller's contract, forwarded.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        CALLS.fetch_add(1, Relaxed);
        BYTES.fetch_add(new_size as u64, Relaxed);
        // SAFETY: the caller's contract, forwarded.
        unsafe { System.realloc(ptr, layout, new_size) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: the caller's contract, forwarded.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

fn study(side: usize, encoder: &str, batch: usize, schedule: &str) -> Study {
    let text = format!(
        "[study]\nname = \"alloc\"\nseeds = 1\n[env]\nkind = \"synthetic\"\n\
         [[modality]]\nkind = \"rgb\"\nheight = {side}\nwidth = {side}\n\
         [[modality]]\nkind = \"events\"\nheight = {side}\nwidth = {side}\n\
         [encoder]\nkind = \"{encoder}\"\n[fusion]\nkind = \"concat\"\n[value]\nkind = \"have\"\n\
         [sac]\nbatch_size = {batch}\nreplay_capacity = 1000\nschedule = \"{schedule}\"\n"
    );
    parse_study(Path::new("alloc.toml"), &text).unwrap()
}

fn main() {
    mmrl::engine::heap::keep_freed_memory();
    // `cargo bench` passes `--bench`; a filter argument (any other) picks cases by substring.
    let filter: Option<String> = std::env::args().skip(1).find(|a| !a.starts_with("--"));
    let cases = [(32, "sac-ae", 32, 5), (64, "conv4", 128, 2)];
    for (side, encoder, batch, updates) in cases {
        for schedule in ["paper", "fused"] {
            let name = format!("update HAVE {schedule} {side}px {encoder} batch {batch}");
            if filter.as_ref().is_some_and(|f| !name.contains(f.as_str())) {
                continue;
            }
            let s = study(side, encoder, batch, schedule);
            let mut agent = Agent::new(&s.variants[0], 0, &cpu()).unwrap();
            let buffer = common::filled_buffer(&s, 200, 0);
            let mut rng = ChaCha8Rng::seed_from_u64(1);
            for _ in 0..2 {
                agent.update(buffer.sample(batch, &mut rng));
            }
            let batches: Vec<_> = (0..updates).map(|_| buffer.sample(batch, &mut rng)).collect();
            let (calls, bytes) = (CALLS.load(Relaxed), BYTES.load(Relaxed));
            for b in batches {
                agent.update(b);
            }
            let per = |v: u64| v as f64 / updates as f64;
            println!(
                "{name}: {:.0} allocations per update, {:.1} MiB asked for (mean over {updates} updates)",
                per(CALLS.load(Relaxed) - calls),
                per(BYTES.load(Relaxed) - bytes) / f64::from(1u32 << 20)
            );
        }
    }
}
