//! Scratch buffers for the im2col route, reused across calls: each thread keeps the buffers its
//! last passes used (patch matrices, regrouped gradients, row phases), so an update's conv calls
//! neither allocate nor zero them again. A buffer's contents are whatever its last user left:
//! every user writes each value it reads (im2col every column it hands to gemm, gemm with
//! `accumulate = false` every entry of its destination, col2im zeroes its sums first), so reuse
//! changes no number (`tests/update_pinned.rs`).

use std::cell::RefCell;
use std::ops::{Deref, DerefMut};

/// Buffers a thread keeps at most; more are freed when handed back.
const KEPT_PER_THREAD: usize = 8;

thread_local! {
    static FREE: RefCell<Vec<Vec<f32>>> = const { RefCell::new(Vec::new()) };
}

/// `len` values borrowed from this thread's free buffers (or newly allocated), handed back when
/// dropped.
pub struct Scratch {
    buffer: Vec<f32>,
    len: usize,
}

impl Scratch {
    /// A buffer of `len` values: the smallest free one that holds them, else the largest free
    /// one grown (new values zero), else a new one; none for `len` 0.
    pub fn take(len: usize) -> Self {
        if len == 0 {
            // Nothing to hold (the phases at stride 1): leave the free buffers to others.
            return Self { buffer: Vec::new(), len };
        }
        let mut buffer = FREE
            .try_with(|free| {
                let mut free = free.borrow_mut();
                let fits = (0..free.len()).filter(|&i| free[i].len() >= len).min_by_key(|&i| free[i].len());
                let pick = fits.or_else(|| (0..free.len()).max_by_key(|&i| free[i].len()));
                pick.map(|i| free.swap_remove(i))
            })
            .ok()
            .flatten()
            .unwrap_or_default();
        if buffer.len() < len {
            buffer.resize(len, 0.0);
        }
        Self { buffer, len }
    }
}

impl Deref for Scratch {
    type Target = [f32];

    fn deref(&self) -> &[f32] {
        &self.buffer[..self.len]
    }
}

impl DerefMut for Scratch {
    fn deref_mut(&mut self) -> &mut [f32] {
        &mut self.buffer[..self.len]
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let buffer = std::mem::take(&mut self.buffer);
        if buffer.is_empty() {
            return;
        }
        // At thread exit the pool may be gone already; the buffer is then simply freed.
        let _ = FREE.try_with(|free| {
            let mut free = free.borrow_mut();
            if free.len() < KEPT_PER_THREAD {
                free.push(buffer);
            }
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_handed_back_buffer_is_taken_again_without_allocating() {
        let first = Scratch::take(1000);
        let at = first.as_ptr();
        drop(first);
        let again = Scratch::take(600);
        assert_eq!(again.len(), 600);
        assert_eq!(again.as_ptr(), at, "the free 1000-value buffer serves a 600-value request");
        let both = Scratch::take(600);
        assert_ne!(both.as_ptr(), again.as_ptr(), "two live scratches never share a buffer");
    }

    #[test]
    fn an_empty_request_leaves_the_free_buffers_alone() {
        let first = Scratch::take(100);
        let at = first.as_ptr();
        drop(first);
        assert!(Scratch::take(0).is_empty());
        let _empty = Scratch::take(0);
        assert_eq!(Scratch::take(50).as_ptr(), at, "the free buffer is still there");
    }

    #[test]
    fn a_request_larger_than_every_free_buffer_grows_one() {
        drop(Scratch::take(10));
        let big = Scratch::take(5000);
        assert_eq!(big.len(), 5000);
        assert!(big.iter().skip(10).all(|v| *v == 0.0), "grown values start at zero");
    }
}
