//! Which implementation the conv layer and GELU use: mmrl's own CPU kernels (on burn's flex
//! backend, f32) or burn's ops (every other backend, and on demand).
//!
//! [`with_burn_ops`] forces burn's ops on the current thread, so a CPU test can run the exact
//! path a GPU backend takes (`tests/fallback.rs`) and check that it computes what the CPU
//! kernels do.

use std::cell::Cell;

thread_local! {
    static BURN_OPS: Cell<bool> = const { Cell::new(false) };
    static IM2COL: Cell<bool> = const { Cell::new(false) };
    static NARROW: Cell<bool> = const { Cell::new(false) };
    static ITEMWISE: Cell<bool> = const { Cell::new(false) };
}

/// Runs `f` with `flag` set on this thread, restoring it afterwards (also after a panic).
fn with_flag<T>(flag: &'static std::thread::LocalKey<Cell<bool>>, f: impl FnOnce() -> T) -> T {
    struct Restore(&'static std::thread::LocalKey<Cell<bool>>, bool);
    impl Drop for Restore {
        fn drop(&mut self) {
            self.0.with(|b| b.set(self.1));
        }
    }
    let _restore = Restore(flag, flag.with(|b| b.replace(true)));
    f()
}

/// Run `f` with the conv layer and GELU on burn's ops (the non-flex path) on this thread.
pub fn with_burn_ops<T>(f: impl FnOnce() -> T) -> T {
    with_flag(&BURN_OPS, f)
}

/// Run `f` with the conv layer on im2col + gemm for every pass, the direct kernels off
/// (`engine::conv::direct`), on this thread: the route before the direct kernels, for benches
/// that compare both in one run.
pub fn with_im2col_convs<T>(f: impl FnOnce() -> T) -> T {
    with_flag(&IM2COL, f)
}

/// Whether [`with_im2col_convs`] is in force on this thread.
pub fn im2col_forced() -> bool {
    IM2COL.with(Cell::get)
}

/// Whether burn's ops are forced on this thread.
pub fn burn_ops_forced() -> bool {
    BURN_OPS.with(Cell::get)
}

/// Run `f` with the direct conv kernels on their AVX2 tiles only, on this thread
/// (`engine::conv::direct::with_narrow_tiles`).
pub fn with_narrow_tiles<T>(f: impl FnOnce() -> T) -> T {
    with_flag(&NARROW, f)
}

/// Whether [`with_narrow_tiles`] is in force on this thread.
pub fn narrow_tiles_forced() -> bool {
    NARROW.with(Cell::get)
}

/// Run `f` with the conv layer's im2col + gemm route computing each batch item as its own gemm,
/// as a batch of one computes it, on this thread: a batched forward under it gives every item
/// the bits a forward of that item alone gives (gemm's rounding depends on its column count).
/// The direct kernels compute each item alone anyway. For batched inference whose rows must
/// equal one-at-a-time rows ([`crate::sac::Agent::act_batch`]).
pub fn with_itemwise_convs<T>(f: impl FnOnce() -> T) -> T {
    with_flag(&ITEMWISE, f)
}

/// Whether [`with_itemwise_convs`] is in force on this thread.
pub fn itemwise_convs_forced() -> bool {
    ITEMWISE.with(Cell::get)
}

/// The kernel choices in force on one thread, to carry onto another
/// (`engine::pool::on_pool` moves work onto rayon's threads).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct KernelChoice {
    burn_ops: bool,
    im2col: bool,
    narrow: bool,
    itemwise: bool,
}

impl KernelChoice {
    /// The choices in force on this thread.
    pub fn here() -> Self {
        Self {
            burn_ops: burn_ops_forced(),
            im2col: im2col_forced(),
            narrow: narrow_tiles_forced(),
            itemwise: itemwise_convs_forced(),
        }
    }

    /// Runs `f` with these choices in force on this thread (those forced here stay forced).
    pub fn install<T>(self, f: impl FnOnce() -> T) -> T {
        let f = || if self.itemwise { with_itemwise_convs(f) } else { f() };
        let f = || if self.narrow { with_narrow_tiles(f) } else { f() };
        let f = || if self.im2col { with_im2col_convs(f) } else { f() };
        if self.burn_ops { with_burn_ops(f) } else { f() }
    }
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
        assert!(with_im2col_convs(im2col_forced));
        assert!(!im2col_forced() && !with_im2col_convs(burn_ops_forced));
    }

    #[test]
    fn a_choice_carries_to_another_thread() {
        let choice = with_im2col_convs(|| with_narrow_tiles(KernelChoice::here));
        let seen =
            std::thread::spawn(move || choice.install(|| (burn_ops_forced(), im2col_forced(), narrow_tiles_forced())));
        assert_eq!(seen.join().unwrap(), (false, true, true));
        assert_eq!(with_burn_ops(KernelChoice::here).install(|| (burn_ops_forced(), im2col_forced())), (true, false));
        let itemwise = with_itemwise_convs(KernelChoice::here);
        assert!(std::thread::spawn(move || itemwise.install(itemwise_convs_forced)).join().unwrap());
        assert_eq!(
            KernelChoice::here(),
            KernelChoice { burn_ops: false, im2col: false, narrow: false, itemwise: false }
        );
    }
}
