//! Zero-filled output buffers whose fill is split over rayon's threads.
//!
//! A conv pass's output or gradient buffer (15.7 MB for conv4's first map at 64 px, batch 128)
//! was `vec![0f32; n]`: glibc hands a large chunk freed by the previous update back to `calloc`,
//! which then zero-fills it with one `memset` on the calling thread while the other cores wait
//! (1.7 % of the 64 px update's samples, all on one worker: docs/results/speed-zen3/). The values
//! are the same +0.0 either way.

use rayon::prelude::*;
use std::mem::MaybeUninit;

/// Buffers of fewer values are zero-filled on the calling thread, as are the chunks of a larger
/// one on each thread (256 KiB of `f32`).
const CHUNK: usize = 1 << 16;

/// `len` zeros, `[len]`: filled in chunks on rayon's threads where `len >= CHUNK`.
pub fn zeroed(len: usize) -> Vec<f32> {
    if len < CHUNK {
        return vec![0.0; len];
    }
    let mut buffer = Vec::<f32>::with_capacity(len);
    buffer.spare_capacity_mut()[..len].par_chunks_mut(CHUNK).for_each(|chunk| chunk.fill(MaybeUninit::new(0.0)));
    // SAFETY: the capacity is at least `len` and its first `len` values were just written.
    unsafe { buffer.set_len(len) };
    buffer
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_value_is_positive_zero_at_every_length_around_the_chunk() {
        for len in [0, 1, CHUNK - 1, CHUNK, CHUNK + 1, 3 * CHUNK + 17] {
            let buffer = zeroed(len);
            assert_eq!(buffer.len(), len);
            assert!(buffer.iter().all(|v| v.to_bits() == 0), "len {len}");
        }
    }

    #[test]
    fn a_reused_chunk_comes_back_zeroed() {
        // Free a large buffer of non-zero values, then ask for one of the same size.
        drop(vec![1.5f32; 4 * CHUNK]);
        assert!(zeroed(4 * CHUNK).iter().all(|v| v.to_bits() == 0));
    }
}
