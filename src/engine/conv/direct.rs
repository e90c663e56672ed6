//! Direct convolution kernels for x86-64 with AVX2 + FMA: no patch matrix, no packing.
//!
//! The im2col route ([`super::kernels`]) copies every input value `k * k` times into a patch
//! matrix and gemm copies it once more into its packed panels; on the encoders' small maps
//! (15 x 15 to 9 x 9, 32 channels, batch 32) those copies and the zeroed buffers around them cost
//! about as much as the arithmetic (ARCHITECTURE.md, "Where an update's time goes"). Here the
//! micro-kernel reads the input where it lies:
//!
//! - forward: a tile of 16 output channels (two 8-lane registers) x 6 output positions of one
//!   row, 12 accumulators; per patch entry `(c, i, j)` it loads the 16 weights (the weight is
//!   transposed once per call to `[C k k, C_out]`) and broadcasts the 6 input values
//!   `x[c, y s + i, (x0 + t) s + j]`. Each output value is one fixed-order sum over the patch,
//!   bias first.
//! - input gradient (stride 1): the full convolution of the zero-padded output gradient with the
//!   flipped kernel, channels swapped, through the same forward kernel; on the AVX2 tiles the
//!   output rows at the map's edges leave out the kernel rows that read only padding
//!   (`EdgeRows`: the same bits, 10-13 % less time on SAC-AE's layers).
//! - weight gradient: a tile of 16 output channels x 6 patch entries held in registers while the
//!   loop runs over every output position of an item (the output gradient transposed to
//!   `[positions, C_out]` per item); items are summed in `GRADIENT_PARTS` fixed batch parts,
//!   then the parts in order, so results do not depend on the thread count. The bias gradient
//!   sums that transposed gradient over positions, all channels at once; the transposes move
//!   8 x 8 blocks in registers.
//!
//! Where the CPU has AVX-512F ([`wide_tiles`]), the kernels run on AVX-512 tiles instead: blocks
//! of 32 output channels as two 16-lane registers per position (16 and 8 for what is left), up
//! to 10 positions (forward; 12 for a 16-channel block) or [`WIDE_TILE`] patch entries (weight
//! gradient) per tile, so each broadcast input value feeds 32 channels and each weight (or
//! output-gradient) load 10-12 multiply-adds. Every output lane is the same chain of fused multiply-adds in the same order
//! as on the AVX2 tiles, so the bits are the same (tested). On the 32 px SAC-AE stack
//! 16-channel AVX-512 tiles ran the forward passes 1.28-1.39x and the weight gradients
//! 1.12-1.27x faster than the AVX2 tiles (`conv_direct` bench, `narrow` cases, one sitting);
//! docs/guides/speed.md has the 32-channel blocks' numbers.
//!
//! [`serves`] says which shapes and machines these kernels take; the layer uses im2col + gemm for
//! the rest. Sums run in a different order than gemm's, so results differ from the im2col route
//! in the last bits (tests compare both against the definition).

use super::kernels::ConvShape;
use super::zeroed::zeroed;
use crate::engine::kernel_choice::im2col_forced;
use rayon::prelude::*;

/// Lanes of one AVX2 register.
const LANES: usize = 8;

/// Output positions (forward) or patch entries (weight gradient) per tile.
const TILE: usize = 6;

/// The weight / bias gradient is summed over this many contiguous batch parts, in order.
const GRADIENT_PARTS: usize = 8;

/// The fewest output positions per item the direct kernels take: below it (conv4's last layer at
/// 64 px has 4) im2col + gemm, which groups items into one gemm, was faster (`conv_direct` bench).
pub const MIN_POSITIONS: usize = 16;

/// The most input values per item (`C H W`) the direct kernels take. Each output-channel block
/// re-reads the whole item, so it has to stay in the core's cache: on conv4 at 128 px (items of
/// 115k-246k values) the update ran 14 % slower than on im2col + gemm, whose gemm blocks for the
/// caches; at 64 px, items of 25k and 37k values ran faster direct and one of 58k about even.
pub const MAX_INPUT_VALUES: usize = 48 * 1024;

/// Which of the three passes the direct kernels compute for a shape on this machine.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Served {
    /// The forward pass and the weight / bias gradient (`C_out` a multiple of 8, at least
    /// [`MIN_POSITIONS`] output positions, at most [`MAX_INPUT_VALUES`] input values per item).
    pub forward_and_weight: bool,
    /// The input gradient (also stride 1 and `C` a multiple of 8).
    pub input: bool,
}

/// Whether this CPU runs the kernels (AVX2 and FMA, detected at run time).
pub fn available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Whether the kernels run on AVX-512 tiles (32- and 16-channel blocks, one 16-lane register
/// per 16 channels and position): where the CPU has AVX-512F, unless [`with_narrow_tiles`] is
/// in force. Each output value (forward) and each gradient entry (weight gradient) is the same
/// chain of fused multiply-adds in the same order either way, so both give the same bits
/// (tested); only the instructions differ.
pub fn wide_tiles() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx512f") && !crate::engine::kernel_choice::narrow_tiles_forced()
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Runs `f` with the direct kernels on their AVX2 tiles only, for the conv calls made on this
/// thread (each call picks its tiles before it fans out to rayon's workers): for tests and
/// benches that compare the two.
pub use crate::engine::kernel_choice::with_narrow_tiles;

/// Output positions (forward) or patch entries (weight gradient) per AVX-512 tile.
pub const WIDE_TILE: usize = 12;

/// Output positions per forward tile of a 32-channel block (two registers per position): rows of
/// 11 ran about 10 % slower as one tile of 11 than as 6 + 5 on SAC-AE's conv3 (min of 300 calls,
/// one core), so these tiles hold at most 10 (20 accumulators).
const PAIR_TILE: usize = 10;

/// The passes of `s` the direct kernels take here (none under
/// [`crate::engine::kernel_choice::with_im2col_convs`]).
pub fn serves(s: &ConvShape) -> Served {
    let on = !im2col_forced()
        && available()
        && s.c_out.is_multiple_of(LANES)
        && s.positions() >= MIN_POSITIONS
        && s.input_len() <= MAX_INPUT_VALUES;
    Served { forward_and_weight: on, input: on && s.stride == 1 && s.c_in.is_multiple_of(LANES) }
}

/// `[rows, cols]` -> `[cols, rows]`.
fn transpose(a: &[f32], rows: usize, cols: usize) -> Vec<f32> {
    let mut t = vec![0f32; a.len()];
    transpose_into(a, rows, cols, &mut t);
    t
}

/// `t = a^T`: `[rows, cols]` -> `[cols, rows]` into a buffer of the same length: 8 x 8 blocks
/// in AVX registers where the CPU has AVX2, the edges (and other CPUs) one value at a time.
fn transpose_into(a: &[f32], rows: usize, cols: usize, t: &mut [f32]) {
    assert_eq!(a.len(), t.len(), "transpose lengths");
    assert_eq!(a.len(), rows * cols, "transpose shape");
    let (mut block_rows, mut block_cols) = (0, 0);
    #[cfg(target_arch = "x86_64")]
    if available() {
        (block_rows, block_cols) = (rows / LANES * LANES, cols / LANES * LANES);
        // SAFETY: AVX2 checked; the blocks lie inside both `rows x cols` buffers.
        unsafe { avx2::transpose_blocks(a, rows, cols, t, block_rows, block_cols) };
    }
    for (r, row) in a.chunks_exact(cols).enumerate() {
        let from = if r < block_rows { block_cols } else { 0 };
        for (c, v) in row.iter().enumerate().skip(from) {
            t[c * rows + r] = *v;
        }
    }
}

/// The output-channel blocks the kernels step through: `widest` channels at a time (16 on the
/// AVX2 tiles, 32 on the AVX-512 tiles), then 16 and 8 for what is left (`C_out` is a multiple
/// of 8). Yields (first channel, channels).
fn channel_blocks(c_out: usize, widest: usize) -> impl Iterator<Item = (usize, usize)> {
    let mut co = 0;
    std::iter::from_fn(move || {
        let width = [widest, 2 * LANES, LANES].into_iter().find(|&w| w <= widest && co + w <= c_out)?;
        co += width;
        Some((co - width, width))
    })
}

/// The widest channel block of this machine's tiles: 32 (two AVX-512 registers) where
/// [`wide_tiles`], else 16 (two AVX2 registers).
fn widest_block(wide: bool) -> usize {
    if wide { 2 * WIDE_LANES } else { 2 * LANES }
}

/// Lanes of one AVX-512 register.
const WIDE_LANES: usize = 16;

/// A row of `width` output positions as tiles of at most `most`, near-equal (13 in sixes ->
/// 5, 4, 4 rather than 6, 6, 1: a narrow tile does as many weight loads for fewer
/// multiply-adds). Yields (first column, positions).
fn row_tiles(width: usize, most: usize) -> impl Iterator<Item = (usize, usize)> {
    let tiles = width.div_ceil(most);
    (0..tiles).scan(0, move |ox, tile| {
        let t = width / tiles + usize::from(tile < width % tiles);
        *ox += t;
        Some((*ox - t, t))
    })
}

/// `weight_t` `[C k k, C_out]` regrouped so each channel block's weights are one contiguous
/// `[C k k, width]` panel, starting at `first channel * C k k`.
fn channel_panels(weight_t: &[f32], kk: usize, c_out: usize, widest: usize) -> Vec<f32> {
    let mut panels = vec![0f32; weight_t.len()];
    for (co, width) in channel_blocks(c_out, widest) {
        let panel = &mut panels[co * kk..][..kk * width];
        for (dst, src) in panel.chunks_exact_mut(width).zip(weight_t.chunks_exact(c_out)) {
            dst.copy_from_slice(&src[co..co + width]);
        }
    }
    panels
}

/// Offsets of the patch entries `(c, i, j)` (in `[C k k]` order) from a patch's top-left input.
fn patch_offsets(s: &ConvShape) -> Vec<usize> {
    let (k, plane) = (s.kernel, s.height * s.width);
    let mut offsets = Vec::with_capacity(s.patch_len());
    for c in 0..s.c_in {
        for i in 0..k {
            for j in 0..k {
                offsets.push(c * plane + i * s.width + j);
            }
        }
    }
    offsets
}

/// Forward: `y = conv(x, weight) + bias`, `[B, C, H, W] -> [B, C_out, oh, ow]`.
///
/// # Panics
/// When [`serves`] does not grant `forward_and_weight` or a length disagrees with `s`.
pub fn forward(s: &ConvShape, x: &[f32], weight: &[f32], bias: &[f32]) -> Vec<f32> {
    assert!(serves(s).forward_and_weight, "direct conv forward does not serve {s:?}");
    assert_eq!(weight.len(), s.c_out * s.patch_len(), "conv2d weight length");
    forward_transposed(s, x, &transpose(weight, s.c_out, s.patch_len()), bias, 0..s.height)
}

/// The output rows whose kernel reaches rows of zeros (the input gradient's padding) with some
/// of its rows: for each, the patch entries (in `[C k k]` order) on rows that may hold values,
/// with their weights regrouped as [`channel_panels`] groups them. The other rows sum every
/// entry. The same sums, less `w * 0` terms (see [`backward_input`]).
#[derive(Debug, Default)]
struct EdgeRows {
    /// Per output row: `None` (every entry) or an index into `sets`; empty: every row `None`.
    of_row: Vec<Option<usize>>,
    /// One per kernel-row window.
    sets: Vec<EntrySet>,
}

/// The patch entries on kernel rows `lo..hi`: their offsets and their weights' panels.
#[derive(Debug)]
struct EntrySet {
    window: (usize, usize),
    offsets: Vec<usize>,
    panels: Vec<f32>,
}

impl EdgeRows {
    /// For a map whose input rows outside `rows` are zero; `offsets` and `panels` are the whole
    /// patch's, panels built for blocks of at most `widest` channels.
    fn of(s: &ConvShape, rows: &std::ops::Range<usize>, offsets: &[usize], panels: &[f32], widest: usize) -> Self {
        let (k, kk) = (s.kernel, s.patch_len());
        let mut edges = Self::default();
        for oy in 0..s.out_h {
            let top = oy * s.stride;
            let lo = rows.start.saturating_sub(top).min(k);
            let hi = rows.end.saturating_sub(top).min(k).max(lo);
            if (lo, hi) == (0, k) {
                edges.of_row.push(None);
                continue;
            }
            let set = match edges.sets.iter().position(|set| set.window == (lo, hi)) {
                Some(set) => set,
                None => {
                    // Entry r = (c k + i) k + j reads kernel row i = (r / k) % k.
                    let entries: Vec<usize> = (0..kk).filter(|r| (lo..hi).contains(&(r / k % k))).collect();
                    let mut sub = vec![0f32; entries.len() * s.c_out];
                    for (co, width) in channel_blocks(s.c_out, widest) {
                        for (e, &r) in entries.iter().enumerate() {
                            sub[co * entries.len() + e * width..][..width]
                                .copy_from_slice(&panels[co * kk + r * width..][..width]);
                        }
                    }
                    let offsets = entries.iter().map(|&r| offsets[r]).collect();
                    edges.sets.push(EntrySet { window: (lo, hi), offsets, panels: sub });
                    edges.sets.len() - 1
                }
            };
            edges.of_row.push(Some(set));
        }
        edges
    }

    /// The offsets and panels output row `oy` sums: its window's, or the whole patch's.
    fn entries<'a>(&'a self, oy: usize, offsets: &'a [usize], panels: &'a [f32]) -> (&'a [usize], &'a [f32]) {
        match self.of_row.get(oy).copied().flatten() {
            Some(set) => (&self.sets[set].offsets, &self.sets[set].panels),
            None => (offsets, panels),
        }
    }
}

/// The forward pass with the weight already as `[C k k, C_out]`; input rows outside `rows` must
/// be zero (the AVX2 tiles then leave out the kernel rows that read only them, [`EdgeRows`]).
fn forward_transposed(
    s: &ConvShape,
    x: &[f32],
    weight_t: &[f32],
    bias: &[f32],
    rows: std::ops::Range<usize>,
) -> Vec<f32> {
    assert_eq!(x.len(), s.batch * s.input_len(), "conv2d input length");
    assert_eq!(weight_t.len(), s.c_out * s.patch_len(), "conv2d weight length");
    assert_eq!(bias.len(), s.c_out, "conv2d bias length");
    let offsets = patch_offsets(s);
    let wide = wide_tiles();
    let panels = channel_panels(weight_t, s.patch_len(), s.c_out, widest_block(wide));
    let edges = if wide || rows == (0..s.height) {
        EdgeRows::default()
    } else {
        EdgeRows::of(s, &rows, &offsets, &panels, widest_block(wide))
    };
    let mut y = zeroed(s.batch * s.output_len());
    y.par_chunks_mut(s.output_len()).zip(x.par_chunks(s.input_len())).for_each(|(y_item, x_item)| {
        // SAFETY: `serves` checked AVX2 + FMA (and `wide_tiles` AVX-512F); the lengths are
        // asserted above and in the call.
        unsafe {
            if wide {
                avx512::forward_item(s, x_item, &panels, bias, &offsets, y_item)
            } else {
                avx2::forward_item(s, x_item, &panels, bias, &offsets, y_item, &edges)
            }
        }
    });
    y
}

/// Input gradient (stride 1): `dL/dx` `[B, C, H, W]` from `gy` `[B, C_out, oh, ow]`.
///
/// The full convolution of the gradient padded by `k - 1` zeros on each side. On the AVX2 tiles
/// the kernel rows that read only padding rows are left out of each output row's sums (11-18 %
/// of the multiply-adds on SAC-AE's 15 x 15 to 11 x 11 maps). That gives the same bits: every
/// sum starts at +0, a fused multiply-add of a finite weight and a zero adds a signed zero, and
/// adding a zero leaves any accumulator as it is, except a -0 that only an underflowing product
/// can make (a zero term then turns it into +0). Padding columns are still summed (a row tile
/// spans them and real columns).
///
/// # Panics
/// When [`serves`] does not grant `input` or a length disagrees with `s`.
pub fn backward_input(s: &ConvShape, weight: &[f32], gy: &[f32]) -> Vec<f32> {
    assert!(serves(s).input, "direct conv input gradient does not serve {s:?}");
    let full = FullConvolution::of(s, weight, gy);
    full.forward(full.gradient_rows.clone())
}

/// The input gradient as a forward pass: the output gradient zero-padded by `k - 1` on each side
/// `[B, C_out, oh + 2 (k - 1), ow + 2 (k - 1)]` and the flipped kernel with channels swapped,
/// already transposed.
struct FullConvolution {
    shape: ConvShape,
    padded: Vec<f32>,
    flipped_t: Vec<f32>,
    /// The padded map's rows that hold the gradient (the others are zero).
    gradient_rows: std::ops::Range<usize>,
}

impl FullConvolution {
    fn of(s: &ConvShape, weight: &[f32], gy: &[f32]) -> Self {
        assert_eq!(weight.len(), s.c_out * s.patch_len(), "conv2d weight length");
        assert_eq!(gy.len(), s.batch * s.output_len(), "conv2d output-gradient length");
        let (k, pad) = (s.kernel, s.kernel - 1);
        let (ph, pw) = (s.out_h + 2 * pad, s.out_w + 2 * pad);
        let mut padded = zeroed(s.batch * s.c_out * ph * pw);
        padded.par_chunks_exact_mut(ph * pw).zip(gy.par_chunks_exact(s.positions())).for_each(|(dst, src)| {
            for (y, row) in src.chunks_exact(s.out_w).enumerate() {
                dst[(y + pad) * pw + pad..][..s.out_w].copy_from_slice(row);
            }
        });
        // Entry (co, i, j) of output channel c is weight[c_out = co][c][k - 1 - i][k - 1 - j],
        // stored at [(co k + i) k + j][c].
        let mut flipped_t = vec![0f32; weight.len()];
        for co in 0..s.c_out {
            for c in 0..s.c_in {
                for i in 0..k {
                    for j in 0..k {
                        let from = ((co * s.c_in + c) * k + (k - 1 - i)) * k + (k - 1 - j);
                        flipped_t[((co * k + i) * k + j) * s.c_in + c] = weight[from];
                    }
                }
            }
        }
        let shape = ConvShape::new([s.batch, s.c_out, ph, pw], [s.c_in, s.c_out, k, k], 1);
        Self { shape, padded, flipped_t, gradient_rows: pad..pad + s.out_h }
    }

    /// `[B, C, H, W]`: the forward pass over the padded map, kernel rows that read only rows
    /// outside `rows` left out (on the AVX2 tiles).
    fn forward(&self, rows: std::ops::Range<usize>) -> Vec<f32> {
        let zero_bias = vec![0f32; self.shape.c_out];
        forward_transposed(&self.shape, &self.padded, &self.flipped_t, &zero_bias, rows)
    }
}

/// Weight and bias gradients, `[C_out, C, k, k]` and `[C_out]`, summed over the batch.
///
/// # Panics
/// When [`serves`] does not grant `forward_and_weight` or a length disagrees with `s`.
pub fn backward_params(s: &ConvShape, x: &[f32], gy: &[f32]) -> (Vec<f32>, Vec<f32>) {
    assert!(serves(s).forward_and_weight, "direct conv weight gradient does not serve {s:?}");
    assert_eq!(x.len(), s.batch * s.input_len(), "conv2d input length");
    assert_eq!(gy.len(), s.batch * s.output_len(), "conv2d output-gradient length");
    let (kk, l) = (s.patch_len(), s.positions());
    let offsets = patch_offsets(s);
    let parts = s.batch.clamp(1, GRADIENT_PARTS);
    let wide = wide_tiles();
    let partials: Vec<(Vec<f32>, Vec<f32>)> = (0..parts)
        .into_par_iter()
        .map(|part| {
            let (mut gw_t, mut gb) = (vec![0f32; kk * s.c_out], vec![0f32; s.c_out]);
            let mut gy_t = vec![0f32; s.output_len()];
            let mut item_sums = vec![0f32; s.c_out];
            for item in part * s.batch / parts..(part + 1) * s.batch / parts {
                let x_item = &x[item * s.input_len()..][..s.input_len()];
                let gy_item = &gy[item * s.output_len()..][..s.output_len()];
                transpose_into(gy_item, s.c_out, l, &mut gy_t);
                add_item_bias_gradient(&gy_t, &mut item_sums, &mut gb);
                // SAFETY: `serves` checked AVX2 + FMA (and `wide_tiles` AVX-512F); the lengths
                // are asserted above.
                unsafe {
                    if wide {
                        avx512::weight_gradient_item(s, x_item, &gy_t, &offsets, &mut gw_t)
                    } else {
                        avx2::weight_gradient_item(s, x_item, &gy_t, &offsets, &mut gw_t)
                    }
                }
            }
            (gw_t, gb)
        })
        .collect();
    let mut iter = partials.into_iter();
    let (mut gw_t, mut gb) = iter.next().expect("at least one part");
    for (pw, pb) in iter {
        gw_t.iter_mut().zip(pw).for_each(|(a, b)| *a += b);
        gb.iter_mut().zip(pb).for_each(|(a, b)| *a += b);
    }
    (transpose(&gw_t, kk, s.c_out), gb)
}

/// `gb += ` one item's bias gradient, each channel's sum over the item's positions in position
/// order, from `gy_t` `[positions, C_out]`. The same additions as `*b += row.iter().sum()` over
/// the untransposed rows (`Iterator::sum` on floats starts at -0.0), but all channels at once:
/// one chain of dependent additions per channel instead of one per value.
fn add_item_bias_gradient(gy_t: &[f32], item_sums: &mut [f32], gb: &mut [f32]) {
    item_sums.fill(-0.0);
    for row in gy_t.chunks_exact(item_sums.len()) {
        item_sums.iter_mut().zip(row).for_each(|(a, g)| *a += g);
    }
    gb.iter_mut().zip(item_sums.iter()).for_each(|(b, a)| *b += a);
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::{ConvShape, EdgeRows, LANES, TILE};
    use std::arch::x86_64::*;

    /// Calls `$tile::<V, T>(args)` with `V` = `$registers` (1 or 2) and `T` = `$t` (1 to 6), the
    /// register tile's sizes as constants.
    macro_rules! dispatch_tile {
        ($tile:ident, $registers:expr, $t:expr, ($($arg:expr),*)) => {
            match ($registers, $t) {
                (2, 6) => $tile::<2, 6>($($arg),*),
                (2, 5) => $tile::<2, 5>($($arg),*),
                (2, 4) => $tile::<2, 4>($($arg),*),
                (2, 3) => $tile::<2, 3>($($arg),*),
                (2, 2) => $tile::<2, 2>($($arg),*),
                (2, _) => $tile::<2, 1>($($arg),*),
                (_, 6) => $tile::<1, 6>($($arg),*),
                (_, 5) => $tile::<1, 5>($($arg),*),
                (_, 4) => $tile::<1, 4>($($arg),*),
                (_, 3) => $tile::<1, 3>($($arg),*),
                (_, 2) => $tile::<1, 2>($($arg),*),
                (_, _) => $tile::<1, 1>($($arg),*),
            }
        };
    }

    /// `t[c rows + r] = a[r cols + c]` for `r < block_rows`, `c < block_cols` (multiples of 8),
    /// one 8 x 8 block at a time in registers.
    ///
    /// # Safety
    /// The CPU has AVX2; `a` and `t` hold `rows x cols` values, `block_rows <= rows`,
    /// `block_cols <= cols`.
    #[target_feature(enable = "avx2")]
    pub unsafe fn transpose_blocks(
        a: &[f32],
        rows: usize,
        cols: usize,
        t: &mut [f32],
        block_rows: usize,
        block_cols: usize,
    ) {
        assert!(a.len() >= rows * cols && t.len() >= rows * cols && block_rows <= rows && block_cols <= cols);
        // SAFETY: every load reads a[r cols + c .. + 8] with r < block_rows, c + 8 <= block_cols,
        // every store t[c rows + r .. + 8] with c < block_cols, r + 8 <= block_rows.
        unsafe {
            for r0 in (0..block_rows).step_by(LANES) {
                for c0 in (0..block_cols).step_by(LANES) {
                    let src = a.as_ptr().add(r0 * cols + c0);
                    // No closure here: it would not inherit this function's AVX2 (see the tiles).
                    let mut r = [_mm256_setzero_ps(); LANES];
                    for (i, v) in r.iter_mut().enumerate() {
                        *v = _mm256_loadu_ps(src.add(i * cols));
                    }
                    let [r0v, r1, r2, r3, r4, r5, r6, r7] = r;
                    let (t0, t1) = (_mm256_unpacklo_ps(r0v, r1), _mm256_unpackhi_ps(r0v, r1));
                    let (t2, t3) = (_mm256_unpacklo_ps(r2, r3), _mm256_unpackhi_ps(r2, r3));
                    let (t4, t5) = (_mm256_unpacklo_ps(r4, r5), _mm256_unpackhi_ps(r4, r5));
                    let (t6, t7) = (_mm256_unpacklo_ps(r6, r7), _mm256_unpackhi_ps(r6, r7));
                    let u0 = _mm256_shuffle_ps::<0x44>(t0, t2);
                    let u1 = _mm256_shuffle_ps::<0xEE>(t0, t2);
                    let u2 = _mm256_shuffle_ps::<0x44>(t1, t3);
                    let u3 = _mm256_shuffle_ps::<0xEE>(t1, t3);
                    let u4 = _mm256_shuffle_ps::<0x44>(t4, t6);
                    let u5 = _mm256_shuffle_ps::<0xEE>(t4, t6);
                    let u6 = _mm256_shuffle_ps::<0x44>(t5, t7);
                    let u7 = _mm256_shuffle_ps::<0xEE>(t5, t7);
                    let out = [
                        _mm256_permute2f128_ps::<0x20>(u0, u4),
                        _mm256_permute2f128_ps::<0x20>(u1, u5),
                        _mm256_permute2f128_ps::<0x20>(u2, u6),
                        _mm256_permute2f128_ps::<0x20>(u3, u7),
                        _mm256_permute2f128_ps::<0x31>(u0, u4),
                        _mm256_permute2f128_ps::<0x31>(u1, u5),
                        _mm256_permute2f128_ps::<0x31>(u2, u6),
                        _mm256_permute2f128_ps::<0x31>(u3, u7),
                    ];
                    let dst = t.as_mut_ptr().add(c0 * rows + r0);
                    for (i, v) in out.iter().enumerate() {
                        _mm256_storeu_ps(dst.add(i * rows), *v);
                    }
                }
            }
        }
    }

    /// One item's forward pass: `y_item` `[C_out, oh, ow]` from `x_item` `[C, H, W]`, each
    /// output row summing the entries `edges` gives it.
    ///
    /// # Safety
    /// The CPU has AVX2 and FMA; `x_item`, `panels` (`super::channel_panels`), `bias`, `offsets`
    /// (`C k k`) and `y_item` have the lengths `s` gives them.
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn forward_item(
        s: &ConvShape,
        x_item: &[f32],
        panels: &[f32],
        bias: &[f32],
        offsets: &[usize],
        y_item: &mut [f32],
        edges: &EdgeRows,
    ) {
        assert_eq!(x_item.len(), s.input_len());
        assert_eq!(y_item.len(), s.output_len());
        assert_eq!(offsets.len(), s.patch_len());
        for (co, width) in super::channel_blocks(s.c_out, super::widest_block(false)) {
            // SAFETY: the caller's contract.
            unsafe { forward_block(s, x_item, panels, bias, offsets, y_item, co, width / LANES, edges) }
        }
    }

    /// One output-channel block (`registers` x 8 channels from `co`) of an item's forward pass,
    /// each output row summing the entries `edges` gives it.
    ///
    /// # Safety
    /// As [`forward_item`]; `co` and `registers` x 8 come from `channel_blocks`.
    #[allow(clippy::too_many_arguments)]
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn forward_block(
        s: &ConvShape,
        x_item: &[f32],
        panels: &[f32],
        bias: &[f32],
        offsets: &[usize],
        y_item: &mut [f32],
        co: usize,
        registers: usize,
        edges: &EdgeRows,
    ) {
        for oy in 0..s.out_h {
            let (offsets, panels) = edges.entries(oy, offsets, panels);
            for (ox, t) in super::row_tiles(s.out_w, TILE) {
                let at = Position { co, oy, ox };
                // SAFETY: the tile's reads stay inside `x_item` (the patch of the last
                // position ends inside the map) and its writes inside `y_item`.
                unsafe { dispatch_tile!(forward_tile, registers, t, (s, x_item, panels, bias, offsets, y_item, at)) }
            }
        }
    }

    /// Where a forward tile starts: first output channel, output row, first output column.
    #[derive(Clone, Copy)]
    pub struct Position {
        co: usize,
        oy: usize,
        ox: usize,
    }

    /// `V x 8` output channels x `T` positions of one row, accumulated in registers.
    // The tile loops index `acc[v][t]` across both axes at once, as the register tile wants.
    #[allow(clippy::needless_range_loop)]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn forward_tile<const V: usize, const T: usize>(
        s: &ConvShape,
        x_item: &[f32],
        panels: &[f32],
        bias: &[f32],
        offsets: &[usize],
        y_item: &mut [f32],
        Position { co, oy, ox }: Position,
    ) {
        // SAFETY: the caller's contract (AVX2 + FMA, lengths from `s`) keeps every pointer
        // inside its slice.
        unsafe {
            let base = x_item.as_ptr().add(oy * s.stride * s.width + ox * s.stride);
            let w = panels.as_ptr().add(co * offsets.len());
            let mut acc = [[_mm256_setzero_ps(); T]; V];
            for (v, row) in acc.iter_mut().enumerate() {
                let b = _mm256_loadu_ps(bias.as_ptr().add(co + v * LANES));
                row.iter_mut().for_each(|a| *a = b);
            }
            for (r, &offset) in offsets.iter().enumerate() {
                let wr = w.add(r * V * LANES);
                let mut wv = [_mm256_setzero_ps(); V];
                for (v, reg) in wv.iter_mut().enumerate() {
                    *reg = _mm256_loadu_ps(wr.add(v * LANES));
                }
                let xp = base.add(offset);
                for t in 0..T {
                    let xv = _mm256_broadcast_ss(&*xp.add(t * s.stride));
                    for v in 0..V {
                        acc[v][t] = _mm256_fmadd_ps(wv[v], xv, acc[v][t]);
                    }
                }
            }
            let l = s.positions();
            let out = y_item.as_mut_ptr().add(co * l + oy * s.out_w + ox);
            let mut lanes = [0f32; LANES];
            for (v, row) in acc.iter().enumerate() {
                for (t, a) in row.iter().enumerate() {
                    _mm256_storeu_ps(lanes.as_mut_ptr(), *a);
                    for (lane, value) in lanes.iter().enumerate() {
                        *out.add((v * LANES + lane) * l + t) = *value;
                    }
                }
            }
        }
    }

    /// Adds one item's weight gradient to `gw_t` `[C k k, C_out]`; `gy_t` is the item's output
    /// gradient as `[oh ow, C_out]`.
    ///
    /// # Safety
    /// The CPU has AVX2 and FMA; the slices have the lengths `s` gives them.
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn weight_gradient_item(
        s: &ConvShape,
        x_item: &[f32],
        gy_t: &[f32],
        offsets: &[usize],
        gw_t: &mut [f32],
    ) {
        assert_eq!(x_item.len(), s.input_len());
        assert_eq!(gy_t.len(), s.output_len());
        assert_eq!(offsets.len(), s.patch_len());
        assert_eq!(gw_t.len(), s.patch_len() * s.c_out);
        for (co, width) in super::channel_blocks(s.c_out, super::widest_block(false)) {
            // SAFETY: the caller's contract.
            unsafe { weight_block(s, x_item, gy_t, offsets, gw_t, co, width / LANES) }
        }
    }

    /// One output-channel block (`registers` x 8 channels from `co`) of an item's weight
    /// gradient.
    ///
    /// # Safety
    /// As [`weight_gradient_item`]; `co` and `registers` x 8 come from `channel_blocks`.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn weight_block(
        s: &ConvShape,
        x_item: &[f32],
        gy_t: &[f32],
        offsets: &[usize],
        gw_t: &mut [f32],
        co: usize,
        registers: usize,
    ) {
        let mut r = 0;
        while r < s.patch_len() {
            let t = TILE.min(s.patch_len() - r);
            let at = (co, r);
            // SAFETY: every position's patch lies inside `x_item`; the tile's gradient
            // entries lie inside `gw_t`.
            unsafe { dispatch_tile!(weight_tile, registers, t, (s, x_item, gy_t, offsets, gw_t, at)) }
            r += t;
        }
    }

    /// `V x 8` output channels x `T` patch entries from `r`, summed over every output position.
    #[allow(clippy::needless_range_loop)]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn weight_tile<const V: usize, const T: usize>(
        s: &ConvShape,
        x_item: &[f32],
        gy_t: &[f32],
        offsets: &[usize],
        gw_t: &mut [f32],
        (co, r): (usize, usize),
    ) {
        // SAFETY: the caller's contract (AVX2 + FMA, lengths from `s`) keeps every pointer
        // inside its slice.
        unsafe {
            let g = gw_t.as_mut_ptr().add(r * s.c_out + co);
            let mut acc = [[_mm256_setzero_ps(); T]; V];
            for (v, row) in acc.iter_mut().enumerate() {
                for (t, a) in row.iter_mut().enumerate() {
                    *a = _mm256_loadu_ps(g.add(t * s.c_out + v * LANES));
                }
            }
            let mut xs = [x_item.as_ptr(); T];
            for (t, p) in xs.iter_mut().enumerate() {
                *p = p.add(offsets[r + t]);
            }
            let mut gp = gy_t.as_ptr().add(co);
            for oy in 0..s.out_h {
                for ox in 0..s.out_w {
                    let at = oy * s.stride * s.width + ox * s.stride;
                    let mut gv = [_mm256_setzero_ps(); V];
                    for (v, reg) in gv.iter_mut().enumerate() {
                        *reg = _mm256_loadu_ps(gp.add(v * LANES));
                    }
                    for t in 0..T {
                        let xv = _mm256_broadcast_ss(&*xs[t].add(at));
                        for v in 0..V {
                            acc[v][t] = _mm256_fmadd_ps(gv[v], xv, acc[v][t]);
                        }
                    }
                    gp = gp.add(s.c_out);
                }
            }
            for (v, row) in acc.iter().enumerate() {
                for (t, a) in row.iter().enumerate() {
                    _mm256_storeu_ps(g.add(t * s.c_out + v * LANES), *a);
                }
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod avx512 {
    use super::{ConvShape, LANES, PAIR_TILE, WIDE_LANES, WIDE_TILE};
    use std::arch::x86_64::*;

    /// Calls `$tile::<V, T>(args)` with `V` = `$registers` (1 or 2) and `T` = `$t` (1 to 12) as
    /// constants.
    macro_rules! dispatch_wide {
        ($tile:ident, $registers:expr, $t:expr, ($($arg:expr),*)) => {
            match ($registers, $t) {
                (2, 12) => $tile::<2, 12>($($arg),*),
                (2, 11) => $tile::<2, 11>($($arg),*),
                (2, 10) => $tile::<2, 10>($($arg),*),
                (2, 9) => $tile::<2, 9>($($arg),*),
                (2, 8) => $tile::<2, 8>($($arg),*),
                (2, 7) => $tile::<2, 7>($($arg),*),
                (2, 6) => $tile::<2, 6>($($arg),*),
                (2, 5) => $tile::<2, 5>($($arg),*),
                (2, 4) => $tile::<2, 4>($($arg),*),
                (2, 3) => $tile::<2, 3>($($arg),*),
                (2, 2) => $tile::<2, 2>($($arg),*),
                (2, _) => $tile::<2, 1>($($arg),*),
                (_, 12) => $tile::<1, 12>($($arg),*),
                (_, 11) => $tile::<1, 11>($($arg),*),
                (_, 10) => $tile::<1, 10>($($arg),*),
                (_, 9) => $tile::<1, 9>($($arg),*),
                (_, 8) => $tile::<1, 8>($($arg),*),
                (_, 7) => $tile::<1, 7>($($arg),*),
                (_, 6) => $tile::<1, 6>($($arg),*),
                (_, 5) => $tile::<1, 5>($($arg),*),
                (_, 4) => $tile::<1, 4>($($arg),*),
                (_, 3) => $tile::<1, 3>($($arg),*),
                (_, 2) => $tile::<1, 2>($($arg),*),
                (_, _) => $tile::<1, 1>($($arg),*),
            }
        };
    }

    /// [`super::avx2::forward_item`] on AVX-512 tiles: 32-channel blocks (two 16-lane registers
    /// per position), then a 16-channel block (one), an 8-channel block left over on the AVX2
    /// tile. The same sums, bias first, then the patch in `[C k k]` order, one fused
    /// multiply-add per entry.
    ///
    /// # Safety
    /// The CPU has AVX-512F, AVX2 and FMA; the slices have the lengths `s` gives them, `panels`
    /// built for `channel_blocks(C_out, 32)`.
    #[target_feature(enable = "avx512f,avx2,fma")]
    pub unsafe fn forward_item(
        s: &ConvShape,
        x_item: &[f32],
        panels: &[f32],
        bias: &[f32],
        offsets: &[usize],
        y_item: &mut [f32],
    ) {
        assert_eq!(x_item.len(), s.input_len());
        assert_eq!(y_item.len(), s.output_len());
        assert_eq!(offsets.len(), s.patch_len());
        for (co, width) in super::channel_blocks(s.c_out, super::widest_block(true)) {
            if width == LANES {
                // SAFETY: the caller's contract covers the AVX2 tile's.
                let every_entry = super::EdgeRows::default();
                unsafe { super::avx2::forward_block(s, x_item, panels, bias, offsets, y_item, co, 1, &every_entry) };
                continue;
            }
            let registers = width / WIDE_LANES;
            let most = if registers == 2 { PAIR_TILE } else { WIDE_TILE };
            for oy in 0..s.out_h {
                for (ox, t) in super::row_tiles(s.out_w, most) {
                    let at = (co, oy, ox);
                    // SAFETY: as in the AVX2 tile: reads inside `x_item`, writes inside `y_item`.
                    unsafe {
                        dispatch_wide!(forward_tile, registers, t, (s, x_item, panels, bias, offsets, y_item, at))
                    }
                }
            }
        }
    }

    /// `V x 16` output channels x `T` positions of one row, accumulated in registers.
    #[allow(clippy::needless_range_loop)]
    #[target_feature(enable = "avx512f")]
    unsafe fn forward_tile<const V: usize, const T: usize>(
        s: &ConvShape,
        x_item: &[f32],
        panels: &[f32],
        bias: &[f32],
        offsets: &[usize],
        y_item: &mut [f32],
        (co, oy, ox): (usize, usize, usize),
    ) {
        // SAFETY: the caller's contract keeps every pointer inside its slice.
        unsafe {
            let base = x_item.as_ptr().add(oy * s.stride * s.width + ox * s.stride);
            let w = panels.as_ptr().add(co * s.patch_len());
            let mut acc = [[_mm512_setzero_ps(); T]; V];
            for (v, row) in acc.iter_mut().enumerate() {
                let b = _mm512_loadu_ps(bias.as_ptr().add(co + v * WIDE_LANES));
                row.iter_mut().for_each(|a| *a = b);
            }
            for (r, &offset) in offsets.iter().enumerate() {
                let wr = w.add(r * V * WIDE_LANES);
                let mut wv = [_mm512_setzero_ps(); V];
                for (v, reg) in wv.iter_mut().enumerate() {
                    *reg = _mm512_loadu_ps(wr.add(v * WIDE_LANES));
                }
                let xp = base.add(offset);
                for t in 0..T {
                    let xv = _mm512_set1_ps(*xp.add(t * s.stride));
                    for v in 0..V {
                        acc[v][t] = _mm512_fmadd_ps(wv[v], xv, acc[v][t]);
                    }
                }
            }
            let l = s.positions();
            let out = y_item.as_mut_ptr().add(co * l + oy * s.out_w + ox);
            let mut lanes = [0f32; WIDE_LANES];
            for (v, row) in acc.iter().enumerate() {
                for (t, a) in row.iter().enumerate() {
                    _mm512_storeu_ps(lanes.as_mut_ptr(), *a);
                    for (lane, value) in lanes.iter().enumerate() {
                        *out.add((v * WIDE_LANES + lane) * l + t) = *value;
                    }
                }
            }
        }
    }

    /// [`super::avx2::weight_gradient_item`] on AVX-512 tiles (32-, then 16-channel blocks; an
    /// 8-channel block left over on the AVX2 tile): each gradient entry starts from `gw_t` and
    /// adds the positions in order, one fused multiply-add each, as there.
    ///
    /// # Safety
    /// The CPU has AVX-512F, AVX2 and FMA; the slices have the lengths `s` gives them.
    #[target_feature(enable = "avx512f,avx2,fma")]
    pub unsafe fn weight_gradient_item(
        s: &ConvShape,
        x_item: &[f32],
        gy_t: &[f32],
        offsets: &[usize],
        gw_t: &mut [f32],
    ) {
        assert_eq!(x_item.len(), s.input_len());
        assert_eq!(gy_t.len(), s.output_len());
        assert_eq!(offsets.len(), s.patch_len());
        assert_eq!(gw_t.len(), s.patch_len() * s.c_out);
        for (co, width) in super::channel_blocks(s.c_out, super::widest_block(true)) {
            if width == LANES {
                // SAFETY: the caller's contract covers the AVX2 tile's.
                unsafe { super::avx2::weight_block(s, x_item, gy_t, offsets, gw_t, co, 1) };
                continue;
            }
            let registers = width / WIDE_LANES;
            let mut r = 0;
            while r < s.patch_len() {
                let t = WIDE_TILE.min(s.patch_len() - r);
                // SAFETY: every position's patch lies inside `x_item`; the tile's entries
                // inside `gw_t`.
                unsafe { dispatch_wide!(weight_tile, registers, t, (s, x_item, gy_t, offsets, gw_t, (co, r))) }
                r += t;
            }
        }
    }

    /// `V x 16` output channels x `T` patch entries from `r`, summed over every output position.
    #[allow(clippy::needless_range_loop)]
    #[target_feature(enable = "avx512f")]
    unsafe fn weight_tile<const V: usize, const T: usize>(
        s: &ConvShape,
        x_item: &[f32],
        gy_t: &[f32],
        offsets: &[usize],
        gw_t: &mut [f32],
        (co, r): (usize, usize),
    ) {
        // SAFETY: the caller's contract keeps every pointer inside its slice.
        unsafe {
            let g = gw_t.as_mut_ptr().add(r * s.c_out + co);
            let mut acc = [[_mm512_setzero_ps(); T]; V];
            for (v, row) in acc.iter_mut().enumerate() {
                for (t, a) in row.iter_mut().enumerate() {
                    *a = _mm512_loadu_ps(g.add(t * s.c_out + v * WIDE_LANES));
                }
            }
            let mut xs = [x_item.as_ptr(); T];
            for (t, p) in xs.iter_mut().enumerate() {
                *p = p.add(offsets[r + t]);
            }
            let mut gp = gy_t.as_ptr().add(co);
            for oy in 0..s.out_h {
                for ox in 0..s.out_w {
                    let at = oy * s.stride * s.width + ox * s.stride;
                    let mut gv = [_mm512_setzero_ps(); V];
                    for (v, reg) in gv.iter_mut().enumerate() {
                        *reg = _mm512_loadu_ps(gp.add(v * WIDE_LANES));
                    }
                    for t in 0..T {
                        let xv = _mm512_set1_ps(*xs[t].add(at));
                        for v in 0..V {
                            acc[v][t] = _mm512_fmadd_ps(gv[v], xv, acc[v][t]);
                        }
                    }
                    gp = gp.add(s.c_out);
                }
            }
            for (v, row) in acc.iter().enumerate() {
                for (t, a) in row.iter().enumerate() {
                    _mm512_storeu_ps(g.add(t * s.c_out + v * WIDE_LANES), *a);
                }
            }
        }
    }
}

// Off x86-64 neither tile width runs (`serves` grants nothing there): stubs.
#[cfg(not(target_arch = "x86_64"))]
mod avx512 {
    use super::ConvShape;

    pub unsafe fn forward_item(_: &ConvShape, _: &[f32], _: &[f32], _: &[f32], _: &[usize], _: &mut [f32]) {
        unreachable!("`serves` grants nothing off x86-64")
    }

    pub use super::avx2::weight_gradient_item;
}

#[cfg(not(target_arch = "x86_64"))]
mod avx2 {
    use super::ConvShape;

    #[allow(clippy::too_many_arguments)]
    pub unsafe fn forward_item(
        _: &ConvShape,
        _: &[f32],
        _: &[f32],
        _: &[f32],
        _: &[usize],
        _: &mut [f32],
        _: &super::EdgeRows,
    ) {
        unreachable!("`serves` grants nothing off x86-64")
    }

    pub unsafe fn weight_gradient_item(_: &ConvShape, _: &[f32], _: &[f32], _: &[usize], _: &mut [f32]) {
        unreachable!("`serves` grants nothing off x86-64")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::conv::kernels;

    fn values(n: usize, seed: u32) -> Vec<f32> {
        (0..n).map(|i| ((i as u32).wrapping_mul(2654435761).wrapping_add(seed) % 1000) as f32 / 500.0 - 1.0).collect()
    }

    fn close(what: &str, a: &[f32], b: &[f32]) {
        assert_eq!(a.len(), b.len(), "{what}: lengths");
        for (i, (x, y)) in a.iter().zip(b).enumerate() {
            assert!((x - y).abs() <= 1e-4 * (1.0 + y.abs()), "{what}[{i}]: {x} vs {y}");
        }
    }

    /// Shapes with every tile width (rows of 2-13), both channel blocks (16 and 8), strides 1-3,
    /// kernels 1, 3, 4 and 5, and one item.
    const SHAPES: [([usize; 4], [usize; 4], usize); 7] = [
        ([3, 8, 9, 11], [24, 8, 3, 3], 1),
        ([2, 9, 32, 32], [32, 9, 3, 3], 2),
        ([4, 32, 15, 15], [32, 32, 3, 3], 1),
        ([1, 16, 12, 13], [8, 16, 5, 5], 2),
        ([2, 8, 4, 6], [16, 8, 1, 1], 1),
        ([3, 5, 16, 16], [8, 5, 4, 4], 3),
        ([2, 16, 9, 9], [40, 16, 3, 3], 1),
    ];

    #[test]
    fn the_avx512_tiles_give_the_avx2_tiles_bits() {
        if !(available() && wide_tiles()) {
            eprintln!("no AVX-512F here: only the AVX2 tiles run");
            return;
        }
        // Every shape above, plus rows of 14-16 positions (two wide tiles) and 40 / 48 / 56
        // output channels (a 32-channel block with 8, 16 and 16 + 8 left over).
        let extra = [
            ([2, 8, 18, 18], [16, 8, 3, 3], 1),
            ([1, 24, 16, 17], [40, 24, 2, 2], 1),
            ([2, 16, 11, 14], [48, 16, 3, 3], 1),
            ([2, 8, 13, 13], [56, 8, 3, 3], 2),
        ];
        for (xd, wd, stride) in SHAPES.into_iter().chain(extra) {
            let s = ConvShape::new(xd, wd, stride);
            let (x, w, b) = (values(xd.iter().product(), 5), values(wd.iter().product(), 6), values(wd[0], 7));
            let gy = values(s.batch * s.output_len(), 8);
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            let wide = (forward(&s, &x, &w, &b), backward_params(&s, &x, &gy));
            let narrow = with_narrow_tiles(|| (forward(&s, &x, &w, &b), backward_params(&s, &x, &gy)));
            assert_eq!(bits(&wide.0), bits(&narrow.0), "forward {s:?}");
            assert_eq!(bits(&wide.1.0), bits(&narrow.1.0), "weight gradient {s:?}");
            assert_eq!(bits(&wide.1.1), bits(&narrow.1.1), "bias gradient {s:?}");
            if serves(&s).input {
                let input = backward_input(&s, &w, &gy);
                assert_eq!(bits(&input), bits(&with_narrow_tiles(|| backward_input(&s, &w, &gy))), "input {s:?}");
            }
        }
    }

    #[test]
    fn leaving_out_the_padding_rows_gives_the_full_sums_bits() {
        if !available() {
            return;
        }
        // Mixed magnitudes, exact zeros (as a ReLU's gradient has) and negative values.
        let mixed = |n: usize, seed: u32| -> Vec<f32> {
            values(n, seed)
                .iter()
                .enumerate()
                .map(|(i, v)| match i % 7 {
                    0 => 0.0,
                    3 => v * 1e3,
                    5 => v * 1e-3,
                    _ => *v,
                })
                .collect()
        };
        let shapes = [
            ([4, 32, 15, 15], [32, 32, 3, 3]),
            ([3, 32, 13, 13], [32, 32, 3, 3]),
            ([2, 8, 9, 11], [24, 8, 3, 3]),
            ([2, 16, 12, 13], [8, 16, 5, 5]),
            ([2, 8, 4, 6], [16, 8, 1, 1]),
            ([1, 16, 10, 10], [16, 16, 5, 5]),
        ];
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        for (xd, wd) in shapes {
            let s = ConvShape::new(xd, wd, 1);
            assert!(serves(&s).input, "{s:?}");
            let (w, gy) = (mixed(wd.iter().product(), 11), mixed(s.batch * s.output_len(), 12));
            let full = FullConvolution::of(&s, &w, &gy);
            let every_row = full.forward(0..full.shape.height);
            assert_eq!(bits(&backward_input(&s, &w, &gy)), bits(&every_row), "{s:?}");
        }
    }

    #[test]
    fn the_edge_rows_keep_the_entries_on_rows_with_values() {
        let s = ConvShape::new([1, 2, 9, 9], [16, 2, 3, 3], 1);
        let offsets = patch_offsets(&s);
        let panels: Vec<f32> = (0..s.patch_len() * 16).map(|v| v as f32).collect();
        // Rows 2..7 hold values: output row 0 reads rows 0-2 (kernel row 2 only), 1 rows 1-3,
        // 2-4 every row, 5 rows 5-7, 6 row 6 only.
        let edges = EdgeRows::of(&s, &(2..7), &offsets, &panels, 16);
        assert_eq!(edges.of_row, [Some(0), Some(1), None, None, None, Some(2), Some(3)]);
        let windows: Vec<_> = edges.sets.iter().map(|set| set.window).collect();
        assert_eq!(windows, [(2, 3), (1, 3), (0, 2), (0, 1)]);
        let (first_offsets, first_panels) = edges.entries(0, &offsets, &panels);
        // Kernel row 2 of both channels: entries 6-8 and 15-17, each with its 16 weights.
        assert_eq!(first_offsets, [offsets[6], offsets[7], offsets[8], offsets[15], offsets[16], offsets[17]]);
        assert_eq!(first_panels[..16], panels[6 * 16..7 * 16]);
        assert_eq!(first_panels[3 * 16..4 * 16], panels[15 * 16..16 * 16]);
        assert_eq!(edges.entries(3, &offsets, &panels).0, offsets);
    }

    #[test]
    fn the_bias_gradient_adds_as_the_sum_of_each_row() {
        let (c_out, l) = (24, 37);
        let gy: Vec<f32> = values(c_out * l, 9)
            .iter()
            .enumerate()
            .map(|(i, v)| if i % 5 == 0 { -0.0 } else { v * 1e-3f32.powi((i % 3) as i32) })
            .collect();
        let mut want = values(c_out, 10);
        let mut got = want.clone();
        for (b, row) in want.iter_mut().zip(gy.chunks_exact(l)) {
            *b += row.iter().sum::<f32>();
        }
        let (mut gy_t, mut sums) = (vec![0f32; gy.len()], vec![0f32; c_out]);
        transpose_into(&gy, c_out, l, &mut gy_t);
        add_item_bias_gradient(&gy_t, &mut sums, &mut got);
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&got), bits(&want));
        // An all -0 row sums to -0 both ways, and a +0 bias stays +0.
        let mut zero = vec![0f32; 2];
        add_item_bias_gradient(&[-0.0; 6], &mut [0.0; 2], &mut zero);
        assert!(zero.iter().all(|z| z.to_bits() == 0));
    }

    #[test]
    fn the_transpose_moves_every_value_once() {
        for (rows, cols) in [(32, 225), (8, 8), (16, 81), (13, 29), (5, 3), (24, 7), (40, 16), (1, 9)] {
            let a = values(rows * cols, 13);
            let mut t = vec![f32::NAN; a.len()];
            transpose_into(&a, rows, cols, &mut t);
            for r in 0..rows {
                for c in 0..cols {
                    assert_eq!(t[c * rows + r].to_bits(), a[r * cols + c].to_bits(), "{rows} x {cols} at ({r}, {c})");
                }
            }
        }
    }

    #[test]
    fn the_row_tiles_are_near_equal_and_cover_the_row() {
        let tiles = |width, most| row_tiles(width, most).collect::<Vec<_>>();
        assert_eq!(tiles(13, 6), [(0, 5), (5, 4), (9, 4)]);
        assert_eq!(tiles(11, 10), [(0, 6), (6, 5)]);
        assert_eq!(tiles(9, 12), [(0, 9)]);
    }

    #[test]
    fn the_channel_blocks_cover_the_channels_widest_first() {
        let blocks = |c_out, widest| channel_blocks(c_out, widest).collect::<Vec<_>>();
        assert_eq!(blocks(56, 32), [(0, 32), (32, 16), (48, 8)]);
        assert_eq!(blocks(64, 32), [(0, 32), (32, 32)]);
        assert_eq!(blocks(40, 16), [(0, 16), (16, 16), (32, 8)]);
        assert_eq!(blocks(8, 32), [(0, 8)]);
        assert_eq!(blocks(0, 16), []);
    }

    #[test]
    fn every_pass_matches_the_im2col_kernels() {
        if !available() {
            eprintln!("no AVX2 + FMA here: the direct kernels are not used");
            return;
        }
        for (xd, wd, stride) in SHAPES {
            let s = ConvShape::new(xd, wd, stride);
            assert!(serves(&s).forward_and_weight, "{s:?}");
            let (x, w, b) = (values(xd.iter().product(), 1), values(wd.iter().product(), 2), values(wd[0], 3));
            let gy = values(s.batch * s.output_len(), 4);
            close("forward", &forward(&s, &x, &w, &b), &kernels::forward(&s, &x, &w, &b));
            let (gw, gb) = backward_params(&s, &x, &gy);
            let (want_gw, want_gb) = kernels::backward_params(&s, &x, &gy);
            close("weight gradient", &gw, &want_gw);
            close("bias gradient", &gb, &want_gb);
            if serves(&s).input {
                close("input gradient", &backward_input(&s, &w, &gy), &kernels::backward_input(&s, &w, &gy));
            }
        }
    }

    #[test]
    fn the_served_shapes_are_those_with_whole_registers() {
        let s = |c_in, c_out, stride| ConvShape::new([1, c_in, 12, 12], [c_out, c_in, 3, 3], stride);
        let on = available();
        assert!(!serves(&ConvShape::new([1, 32, 5, 5], [32, 32, 3, 3], 1)).forward_and_weight, "9 positions");
        let large = ConvShape::new([1, 64, 62, 62], [128, 64, 3, 3], 2);
        assert!(!serves(&large).forward_and_weight, "246k input values");
        assert_eq!(serves(&s(9, 32, 2)), Served { forward_and_weight: on, input: false });
        assert_eq!(serves(&s(32, 32, 1)), Served { forward_and_weight: on, input: on });
        assert_eq!(serves(&s(9, 32, 1)), Served { forward_and_weight: on, input: false });
        assert_eq!(serves(&s(32, 12, 1)), Served { forward_and_weight: false, input: false });
        let off = Served { forward_and_weight: false, input: false };
        assert_eq!(crate::engine::kernel_choice::with_im2col_convs(|| serves(&s(32, 32, 1))), off);
    }

    #[test]
    fn the_weight_gradient_does_not_depend_on_the_thread_count() {
        if !available() {
            return;
        }
        let s = ConvShape::new([13, 16, 9, 9], [16, 16, 3, 3], 1);
        let (x, gy) = (values(13 * s.input_len(), 7), values(13 * s.output_len(), 8));
        let run = |threads| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| backward_params(&s, &x, &gy))
        };
        let one = run(1);
        assert_eq!(one, run(2));
        assert_eq!(one, run(3));
    }
}
