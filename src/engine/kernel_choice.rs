//! Which implementation the conv layer and GELU use: mmrl's own CPU kernels (on burn's flex
//! backend, f32) or burn's ops (every other backend, and on demand).
//!
//! [`with_burn_ops`] forces burn's ops on the current thread, so a CPU test can run the exact
//! path a GPU backend takes (`tests/fallback.rs`) and check that it computes what the CPU
//! kernels do.

use std::cell::Cell;

thread_local! {
    static BURN_OPS: Cell<bool> = const { Cell::new(false) };
}

/// Run `f` with the conv layer and GELU on burn's ops (the non-flex path) on this thread.
pub fn with_burn_ops<T>(f: impl FnOnce() -> T) -> T {
    struct Restore(bool);
    impl Drop for Restore {
        fn drop(&mut self) {
            BURN_OPS.with(|b| b.set(self.0));
        }
    }
    let _restore = Restore(BURN_OPS.with(|b| b.replace(true)));
    f()
}

/// Whether burn's ops are forced on this thread.
pub fn burn_ops_forced() -> bool {
    BURN_OPS.with(Cell::get)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_switch_is_scoped_and_restored_after_a_panic() {
        assert!(!burn_ops_forced());
        assert!(with_burn_ops(burn_ops_forced));
        assert!(!burn_ops_forced());
        let _ = std::panic::catch_unwind(|| with_burn_ops(|| panic!("inside")));
        assert!(!burn_ops_forced(), "restored by the guard");
    }
}
