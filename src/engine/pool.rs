//! Where the compute runs: on one of rayon's worker threads, not beside them.
//!
//! Every conv pass and most of burn flex's ops fan out with rayon. Called from a thread outside
//! rayon's pool (a program's main thread), each such loop is handed to the pool and the caller
//! sleeps until a worker has run it: hundreds of hand-offs per update, each a wake-up and a
//! sleep in the kernel (`_raw_spin_unlock_irqrestore`, `finish_task_switch` and the scheduler
//! were about 10 % of a 32 px update's profile with one worker, on top of the wake-up latency).
//! [`on_pool`] moves a whole piece of work onto a worker once, so the loops inside it run on
//! that worker directly (and, with more threads, share the work by stealing). Which thread runs
//! a loop changes no number: every kernel's sums run in a fixed order whatever the thread count
//! (the conv kernels' parts, burn's chunked ops).

use crate::engine::kernel_choice::KernelChoice;

/// Runs `f` on a thread of rayon's global pool, with this thread's kernel choices
/// ([`KernelChoice`]) in force there; on a pool thread already, runs it here. Panics in `f`
/// propagate to the caller.
pub fn on_pool<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    if rayon::current_thread_index().is_some() {
        return f();
    }
    let choice = KernelChoice::here();
    rayon::scope(|_| choice.install(f))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::kernel_choice::{im2col_forced, with_im2col_convs};

    #[test]
    fn the_work_runs_on_a_pool_thread_with_the_callers_kernel_choices() {
        assert!(rayon::current_thread_index().is_none(), "a test thread is outside the pool");
        let (on_worker, im2col) =
            with_im2col_convs(|| on_pool(|| (rayon::current_thread_index().is_some(), im2col_forced())));
        assert!(on_worker && im2col);
        assert!(!on_pool(im2col_forced), "the choice is the caller's, not left behind on the worker");
        let nested = on_pool(|| {
            let outer = std::thread::current().id();
            on_pool(|| std::thread::current().id()) == outer
        });
        assert!(nested, "already on the pool: runs in place");
        let panicked = std::panic::catch_unwind(|| on_pool(|| panic!("inside")));
        assert!(panicked.is_err());
    }
}
