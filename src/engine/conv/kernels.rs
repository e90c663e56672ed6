//! The CPU convolution kernels on plain `f32` slices: im2col + gemm for the forward pass, the
//! input gradient (gemm + col2im) and the weight / bias gradients (im2col + gemm).
//!
//! All tensors are row-major and contiguous: input `[B, C, H, W]`, weight `[C_out, C, k, k]`,
//! output `[B, C_out, oh, ow]`. The patch matrix of one batch item is `[C * k * k, oh * ow]`
//! (row `(c * k + i) * k + j`, column `y * ow + x`), so the weight is already its left factor.
//! Items are grouped so that every gemm has at least [`GEMM_COLUMNS`] columns (small late-layer
//! maps would otherwise re-pack the weight per item), groups run on rayon's threads, and every
//! reduction over the batch runs in a fixed order: results do not depend on the thread count.
//! Where there are fewer groups (or gradient parts) than threads (conv4's 2 x 2 last layer at
//! 64 px is one group of the whole batch), gemm splits each call's output tiles over the threads
//! itself ([`gemm_parallelism`]): every output is still one sum in gemm's order (its blocks of
//! the inner dimension follow from that dimension and the L1 cache alone), so the bits are the
//! same as on one thread (`tests/update_pinned.rs`). The copies around such a gemm go over the
//! threads too: im2col one input channel's patch rows per task, col2im one item per task, the
//! output gradient's gather one matrix row per task, the output's scatter one item per task.
//! Strided layers read and sum through each item's row phases (`Phases`), so im2col and col2im
//! are contiguous copies and adds (compiled for AVX2 where the CPU has it) at every stride, with
//! the same values and the same order of additions as one strided access at a time (tested bit
//! for bit).

use super::scratch::Scratch;
use super::zeroed::zeroed;
use gemm::{Parallelism, gemm};
use rayon::prelude::*;
use std::ops::Range;

/// The fewest gemm columns (batch items x output positions) one call gets, where the batch allows.
pub const GEMM_COLUMNS: usize = 512;

/// The weight / bias gradient is summed over this many contiguous batch parts, in order.
const GRADIENT_PARTS: usize = 8;

/// The sizes of one convolution: unpadded, square kernel and stride, no dilation, one group.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ConvShape {
    /// Batch size B.
    pub batch: usize,
    /// Input channels C.
    pub c_in: usize,
    /// Input height H.
    pub height: usize,
    /// Input width W.
    pub width: usize,
    /// Output channels C_out.
    pub c_out: usize,
    /// Kernel side k.
    pub kernel: usize,
    /// Stride.
    pub stride: usize,
    /// Output height `(H - k) / stride + 1`.
    pub out_h: usize,
    /// Output width `(W - k) / stride + 1`.
    pub out_w: usize,
}

impl ConvShape {
    /// The shape of `conv(x, weight)` for an input of `x` dims and a weight of `weight` dims.
    ///
    /// # Panics
    /// When the channels disagree, the kernel is not square, the stride is 0 or the map vanishes
    /// (the encoders check these at config validation, so this is a programming error).
    pub fn new(x: [usize; 4], weight: [usize; 4], stride: usize) -> Self {
        let [batch, c_in, height, width] = x;
        let [c_out, w_in, kernel, kernel_w] = weight;
        assert_eq!(c_in, w_in, "conv2d: input has {c_in} channels, the weight expects {w_in}");
        assert_eq!(kernel, kernel_w, "conv2d: only square kernels ({kernel}x{kernel_w} given)");
        assert!(stride > 0, "conv2d: stride must be positive");
        assert!(
            height >= kernel && width >= kernel && kernel > 0,
            "conv2d: a {kernel}x{kernel} kernel does not fit a {height}x{width} map"
        );
        let out_h = (height - kernel) / stride + 1;
        let out_w = (width - kernel) / stride + 1;
        Self { batch, c_in, height, width, c_out, kernel, stride, out_h, out_w }
    }

    /// Rows of the patch matrix: `C * k * k`.
    pub fn patch_len(&self) -> usize {
        self.c_in * self.kernel * self.kernel
    }

    /// Output positions per item: `oh * ow`.
    pub fn positions(&self) -> usize {
        self.out_h * self.out_w
    }

    /// Values of one input item: `C * H * W`.
    pub fn input_len(&self) -> usize {
        self.c_in * self.height * self.width
    }

    /// Values of one output item: `C_out * oh * ow`.
    pub fn output_len(&self) -> usize {
        self.c_out * self.positions()
    }

    /// Multiply-adds x 2 of the forward pass (each gradient costs the same).
    pub fn flop(&self) -> f64 {
        2.0 * (self.batch * self.output_len() * self.patch_len()) as f64
    }

    /// Batch items per gemm (one under [`crate::engine::kernel_choice::with_itemwise_convs`]).
    fn group(&self) -> usize {
        if crate::engine::kernel_choice::itemwise_convs_forced() {
            return 1;
        }
        GEMM_COLUMNS.div_ceil(self.positions()).clamp(1, self.batch.max(1))
    }
}

/// An item `[C, H, W]` with every input row split into its `stride` phases: phase `p` of row
/// `r` holds `x[c, r, u * stride + p]` for `u = 0, 1, ...` as one contiguous run of
/// `W.div_ceil(stride)` values (the last ones unused where `W` is not a multiple of `stride`).
/// So patch entry `j` of `ow` outputs with stride `s` reads the contiguous run from `u = j / s`
/// of phase `j % s`: im2col and col2im become contiguous copies and adds, however strided the
/// convolution. At stride 1 the phases are the item itself, in place.
struct Phases<'a> {
    data: &'a [f32],
    stride: usize,
    height: usize,
    run: usize,
}

impl<'a> Phases<'a> {
    /// `data` read as one item of `s` in the phase layout (the item itself at stride 1).
    fn of(s: &ConvShape, data: &'a [f32]) -> Self {
        Phases { data, stride: s.stride, height: s.height, run: s.width.div_ceil(s.stride) }
    }

    /// Values the phase layout of one item of `s` takes (`C H stride run`; `C H W` at stride 1).
    fn len(s: &ConvShape) -> usize {
        s.c_in * s.height * s.stride * s.width.div_ceil(s.stride)
    }

    /// Where the run that patch entry (`c`, input row `r`, column `j`) reads starts.
    #[inline]
    fn start(&self, c: usize, r: usize, j: usize) -> usize {
        ((c * self.height + r) * self.stride + j % self.stride) * self.run + j / self.stride
    }
}

/// The phases of item `x`: `x` itself at stride 1, else `x` split into `scratch`
/// ([`Phases::len`] values).
#[inline(always)]
fn phases<'a>(s: &ConvShape, x: &'a [f32], scratch: &'a mut [f32]) -> Phases<'a> {
    if s.stride == 1 {
        return Phases::of(s, x);
    }
    split_phases(s, x, scratch);
    Phases::of(s, scratch)
}

/// Writes item `x` `[C, H, W]` in the phase layout into `dst` ([`Phases::len`] values; stride > 1).
/// At stride 2 on AVX2 each row is split 16 values at a time by two shuffles (every conv4 layer
/// has stride 2, so this copy runs over each whole input of the im2col route); elsewhere value
/// by value.
/// The same values land in the same places either way; the unused last value of a phase where
/// `W` is not a multiple of the stride is left as it was.
#[inline(always)]
fn split_phases(s: &ConvShape, x: &[f32], dst: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if s.stride == 2 && super::direct::available() {
        // SAFETY: AVX2 and FMA were detected just now.
        return unsafe { on_avx2::split_two_phases(s, x, dst) };
    }
    split_phases_here(s, x, dst)
}

/// [`split_phases`] value by value.
#[inline(always)]
fn split_phases_here(s: &ConvShape, x: &[f32], dst: &mut [f32]) {
    let run = s.width.div_ceil(s.stride);
    for (row, phased) in x.chunks_exact(s.width).zip(dst.chunks_exact_mut(s.stride * run)) {
        for (p, dst) in phased.chunks_exact_mut(run).enumerate() {
            for (d, v) in dst.iter_mut().zip(row.iter().skip(p).step_by(s.stride)) {
                *d = *v;
            }
        }
    }
}

/// `dst = src` for the short runs of an output row (2 to 30 values on conv4 at 64 px), in
/// blocks of 8 with an overlapping last block rather than through a `memcpy` call per run.
#[inline(always)]
fn copy_run(dst: &mut [f32], src: &[f32]) {
    const BLOCK: usize = 8;
    let n = dst.len();
    let src = &src[..n];
    if n < BLOCK {
        dst.iter_mut().zip(src).for_each(|(d, v)| *d = *v);
        return;
    }
    let block = |dst: &mut [f32], src: &[f32], at: usize| {
        let d: &mut [f32; BLOCK] = (&mut dst[at..at + BLOCK]).try_into().expect("a block");
        *d = src[at..at + BLOCK].try_into().expect("a block");
    };
    let mut at = 0;
    while at + BLOCK <= n {
        block(dst, src, at);
        at += BLOCK;
    }
    if at < n {
        block(dst, src, n - BLOCK);
    }
}

/// A buffer for one item's phases: empty at stride 1, where the item is read in place.
fn phase_scratch(s: &ConvShape) -> Scratch {
    Scratch::take(if s.stride == 1 { 0 } else { Phases::len(s) })
}

/// Writes item `x`'s patches into columns `offset..offset + oh * ow` of `cols` (rows `columns`
/// long); `scratch` holds [`Phases::len`] values (unused at stride 1).
fn im2col(s: &ConvShape, x: &[f32], cols: &mut [f32], columns: usize, offset: usize, scratch: &mut [f32]) {
    let phased = phases(s, x, scratch);
    channel_patches(s, &phased, 0..s.c_in, cols, columns, offset);
}

/// Writes the patch rows of input channels `channels` of one item (given by its phases) into
/// columns `offset..offset + oh * ow` of `rows`, which starts at the first of those rows (rows
/// `columns` long).
#[inline(always)]
fn channel_patches_here(
    s: &ConvShape,
    phased: &Phases,
    channels: Range<usize>,
    rows: &mut [f32],
    columns: usize,
    offset: usize,
) {
    let (k, ow, first) = (s.kernel, s.out_w, channels.start);
    for c in channels {
        for i in 0..k {
            for j in 0..k {
                let row = &mut rows[(((c - first) * k + i) * k + j) * columns + offset..][..s.positions()];
                for (y, dst) in row.chunks_exact_mut(ow).enumerate() {
                    copy_run(dst, &phased.data[phased.start(c, y * s.stride + i, j)..][..ow]);
                }
            }
        }
    }
}

/// The patch matrix `cols` (`[C k k, n]`, rows `n` long) of a group of items `x_group`
/// `[items, C, H, W]`, item `g` in columns `g * oh * ow..`: item after item on the calling thread,
/// or, where the group is the pass's only work (`spread`), with the items' phases split and the
/// matrix filled one input channel per task on rayon's threads. The same copies either way.
fn im2col_group(s: &ConvShape, x_group: &[f32], cols: &mut [f32], n: usize, spread: bool, scratch: &mut [f32]) {
    let l = s.positions();
    if !spread {
        for (g, x_item) in x_group.chunks_exact(s.input_len()).enumerate() {
            im2col(s, x_item, cols, n, g * l, scratch);
        }
        return;
    }
    let (items, k2) = (x_group.len() / s.input_len(), s.kernel * s.kernel);
    let item_len = if s.stride == 1 { s.input_len() } else { Phases::len(s) };
    let mut split = Scratch::take(if s.stride == 1 { 0 } else { items * item_len });
    if s.stride > 1 {
        split
            .par_chunks_exact_mut(item_len)
            .zip(x_group.par_chunks_exact(s.input_len()))
            .for_each(|(dst, x_item)| split_phases(s, x_item, dst));
    }
    let source: &[f32] = if s.stride == 1 { x_group } else { &split };
    cols[..s.patch_len() * n].par_chunks_exact_mut(k2 * n).enumerate().for_each(|(c, rows)| {
        for g in 0..items {
            let phased = Phases::of(s, &source[g * item_len..][..item_len]);
            channel_patches(s, &phased, c..c + 1, rows, n, g * l);
        }
    });
}

/// [`channel_patches_here`], compiled for AVX2 where the CPU has it.
fn channel_patches(
    s: &ConvShape,
    phased: &Phases,
    channels: Range<usize>,
    rows: &mut [f32],
    columns: usize,
    offset: usize,
) {
    #[cfg(target_arch = "x86_64")]
    if super::direct::available() {
        // SAFETY: AVX2 and FMA were detected just now.
        return unsafe { on_avx2::channel_patches(s, phased, channels, rows, columns, offset) };
    }
    channel_patches_here(s, phased, channels, rows, columns, offset)
}

/// Item `gx`'s input gradient from columns `offset..offset + oh * ow` of `cols`: each input
/// position gets the columns that read it added in the order `(c, i, j, y)`, starting from the
/// zeros `gx` holds on entry. At stride > 1 the sums run in `scratch` ([`Phases::len`] values,
/// zeroed here) and are then copied into `gx`: the same additions in the same order.
fn col2im(s: &ConvShape, cols: &[f32], columns: usize, offset: usize, gx: &mut [f32], scratch: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if super::direct::available() {
        // SAFETY: AVX2 and FMA were detected just now.
        return unsafe { on_avx2::col2im(s, cols, columns, offset, gx, scratch) };
    }
    col2im_here(s, cols, columns, offset, gx, scratch)
}

/// [`col2im`] in the caller's instruction set.
#[inline(always)]
fn col2im_here(s: &ConvShape, cols: &[f32], columns: usize, offset: usize, gx: &mut [f32], scratch: &mut [f32]) {
    let (k, ow) = (s.kernel, s.out_w);
    let sums: &mut [f32] = if s.stride == 1 { gx } else { &mut scratch[..Phases::len(s)] };
    if s.stride > 1 {
        sums.fill(0.0);
    }
    let at = Phases::of(s, &[]);
    for c in 0..s.c_in {
        for i in 0..k {
            for j in 0..k {
                let row = &cols[((c * k + i) * k + j) * columns + offset..][..s.positions()];
                for (y, src) in row.chunks_exact(ow).enumerate() {
                    let dst = &mut sums[at.start(c, y * s.stride + i, j)..][..ow];
                    dst.iter_mut().zip(src).for_each(|(d, v)| *d += *v);
                }
            }
        }
    }
    if s.stride > 1 {
        merge_phases(s, scratch, gx);
    }
}

/// The inverse of [`split_phases`]: item `gx` `[C, H, W]` from its phase layout `phased`
/// (stride > 1), every value of `gx` written. At stride 2 on AVX2 by two unpacks and two lane
/// permutes per 16 values; elsewhere value by value. The same values either way.
#[inline(always)]
fn merge_phases(s: &ConvShape, phased: &[f32], gx: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if s.stride == 2 && super::direct::available() {
        // SAFETY: AVX2 and FMA were detected just now.
        return unsafe { on_avx2::merge_two_phases(s, phased, gx) };
    }
    merge_phases_here(s, phased, gx)
}

/// [`merge_phases`] value by value.
#[inline(always)]
fn merge_phases_here(s: &ConvShape, phased: &[f32], gx: &mut [f32]) {
    let run = s.width.div_ceil(s.stride);
    for (row, phased) in gx.chunks_exact_mut(s.width).zip(phased.chunks_exact(s.stride * run)) {
        for (p, src) in phased.chunks_exact(run).enumerate() {
            for (d, v) in row.iter_mut().skip(p).step_by(s.stride).zip(src) {
                *d = *v;
            }
        }
    }
}

/// The patch copies of [`im2col`] and the sums of [`col2im`] compiled for AVX2: the same copies
/// and the same additions (one `f32` add per element, in the same order), with 8-lane registers
/// instead of SSE's 4.
#[cfg(target_arch = "x86_64")]
mod on_avx2 {
    use super::{ConvShape, Phases};
    use std::arch::x86_64::{
        _mm256_castpd_ps, _mm256_castps_pd, _mm256_loadu_ps, _mm256_permute2f128_ps, _mm256_permute4x64_pd,
        _mm256_shuffle_ps, _mm256_storeu_ps, _mm256_unpackhi_ps, _mm256_unpacklo_ps,
    };
    use std::ops::Range;

    /// [`super::merge_phases`] at stride 2: 8 even and 8 odd values become 16 of a row by two
    /// in-lane unpacks and two 128-bit lane permutes; the row's last values one by one.
    ///
    /// # Safety
    /// The CPU has AVX2 and FMA.
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn merge_two_phases(s: &ConvShape, phased: &[f32], gx: &mut [f32]) {
        debug_assert_eq!(s.stride, 2);
        let (width, run) = (s.width, s.width.div_ceil(2));
        let blocks = width / 16;
        for (row, phased) in gx.chunks_exact_mut(width).zip(phased.chunks_exact(2 * run)) {
            let (even, odd) = phased.split_at(run);
            for b in 0..blocks {
                let (dst, at) = (&mut row[16 * b..16 * b + 16], 8 * b);
                let (even, odd) = (&even[at..at + 8], &odd[at..at + 8]);
                // SAFETY: `dst` holds 16 values and `even` / `odd` 8 each (the slices above).
                unsafe {
                    let e = _mm256_loadu_ps(even.as_ptr());
                    let o = _mm256_loadu_ps(odd.as_ptr());
                    // Per 128-bit lane: [e0 o0 e1 o1 | e4 o4 e5 o5] and [e2 o2 e3 o3 | e6 o6 e7 o7].
                    let low = _mm256_unpacklo_ps(e, o);
                    let high = _mm256_unpackhi_ps(e, o);
                    _mm256_storeu_ps(dst.as_mut_ptr(), _mm256_permute2f128_ps::<0x20>(low, high));
                    _mm256_storeu_ps(dst.as_mut_ptr().add(8), _mm256_permute2f128_ps::<0x31>(low, high));
                }
            }
            for u in 8 * blocks..run {
                row[2 * u] = even[u];
                if 2 * u + 1 < width {
                    row[2 * u + 1] = odd[u];
                }
            }
        }
    }

    /// [`super::split_phases`] at stride 2: each block of 16 values of a row goes to 8 even and
    /// 8 odd ones by two in-lane shuffles and a 64-bit lane permute; the row's last values
    /// (fewer than 16) one by one.
    ///
    /// # Safety
    /// The CPU has AVX2 and FMA.
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn split_two_phases(s: &ConvShape, x: &[f32], dst: &mut [f32]) {
        debug_assert_eq!(s.stride, 2);
        let (width, run) = (s.width, s.width.div_ceil(2));
        let blocks = width / 16;
        for (row, phased) in x.chunks_exact(width).zip(dst.chunks_exact_mut(2 * run)) {
            let (even, odd) = phased.split_at_mut(run);
            for b in 0..blocks {
                let (src, at) = (&row[16 * b..16 * b + 16], 8 * b);
                let (even, odd) = (&mut even[at..at + 8], &mut odd[at..at + 8]);
                // SAFETY: `src` holds 16 values and `even` / `odd` 8 each (the slices above).
                unsafe {
                    let low = _mm256_loadu_ps(src.as_ptr()); // x0 .. x7
                    let high = _mm256_loadu_ps(src.as_ptr().add(8)); // x8 .. x15
                    // Per 128-bit lane: [x0 x2 x8 x10 | x4 x6 x12 x14] and the odd ones alike.
                    let e = _mm256_shuffle_ps::<0b10_00_10_00>(low, high);
                    let o = _mm256_shuffle_ps::<0b11_01_11_01>(low, high);
                    // 64-bit pairs in the order 0, 2, 1, 3: x0 x2 x4 x6 x8 x10 x12 x14.
                    let e = _mm256_castpd_ps(_mm256_permute4x64_pd::<0b11_01_10_00>(_mm256_castps_pd(e)));
                    let o = _mm256_castpd_ps(_mm256_permute4x64_pd::<0b11_01_10_00>(_mm256_castps_pd(o)));
                    _mm256_storeu_ps(even.as_mut_ptr(), e);
                    _mm256_storeu_ps(odd.as_mut_ptr(), o);
                }
            }
            for u in 8 * blocks..run {
                even[u] = row[2 * u];
                if 2 * u + 1 < width {
                    odd[u] = row[2 * u + 1];
                }
            }
        }
    }

    /// # Safety
    /// The CPU has AVX2 and FMA.
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn channel_patches(
        s: &ConvShape,
        phased: &Phases,
        channels: Range<usize>,
        rows: &mut [f32],
        columns: usize,
        offset: usize,
    ) {
        super::channel_patches_here(s, phased, channels, rows, columns, offset)
    }

    /// # Safety
    /// The CPU has AVX2 and FMA.
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn col2im(
        s: &ConvShape,
        cols: &[f32],
        columns: usize,
        offset: usize,
        gx: &mut [f32],
        scratch: &mut [f32],
    ) {
        super::col2im_here(s, cols, columns, offset, gx, scratch)
    }
}

/// How each gemm call of a pass with `tasks` independent groups (or gradient parts) runs: on
/// the calling thread where the tasks already fill rayon's threads, else split over them by
/// gemm (which divides the output's tiles, never the inner dimension: the same sums).
pub fn gemm_parallelism(tasks: usize) -> Parallelism {
    if tasks < rayon::current_num_threads() { Parallelism::Rayon(0) } else { Parallelism::None }
}

/// Whether a pass whose gemm runs with `parallelism` also spreads its copies (im2col, col2im,
/// the gathers) over rayon's threads: where gemm is split, the pass has fewer tasks than threads.
fn spreads_copies(parallelism: Parallelism) -> bool {
    matches!(parallelism, Parallelism::Rayon(_))
}

/// `dst[m x n] = (accumulate ? dst : 0) + lhs[m x k] * rhs[k x n]`, each given by (row, column)
/// strides, on the calling thread or split over rayon's threads by gemm (`parallelism`).
#[allow(clippy::too_many_arguments)]
fn matmul(
    parallelism: Parallelism,
    [m, n, k]: [usize; 3],
    dst: &mut [f32],
    dst_rs: usize,
    accumulate: bool,
    lhs: &[f32],
    [lhs_rs, lhs_cs]: [usize; 2],
    rhs: &[f32],
    [rhs_rs, rhs_cs]: [usize; 2],
) {
    if m == 0 || n == 0 {
        return;
    }
    assert!(dst.len() >= (m - 1) * dst_rs + n, "gemm destination too small");
    assert!(k == 0 || lhs.len() > (m - 1) * lhs_rs + (k - 1) * lhs_cs, "gemm lhs too small");
    assert!(k == 0 || rhs.len() > (k - 1) * rhs_rs + (n - 1) * rhs_cs, "gemm rhs too small");
    // SAFETY: the asserts above keep every index the strides reach inside the three slices, and
    // `dst` is borrowed mutably so it cannot alias `lhs` or `rhs`.
    unsafe {
        gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            1,
            dst_rs as isize,
            accumulate,
            lhs.as_ptr(),
            lhs_cs as isize,
            lhs_rs as isize,
            rhs.as_ptr(),
            rhs_cs as isize,
            rhs_rs as isize,
            1.0,
            1.0,
            false,
            false,
            false,
            parallelism,
        );
    }
}

/// One group's output-side items `[items, C_out, oh * ow]` as a `[C_out, items * oh * ow]`
/// matrix: the items themselves when there is one, else gathered into `scratch` (one matrix
/// row per task on rayon's threads where `spread`).
fn items_as_matrix<'a>(s: &ConvShape, items: &'a [f32], scratch: &'a mut [f32], spread: bool) -> &'a [f32] {
    let (l, n) = (s.positions(), items.len() / s.output_len() * s.positions());
    if n == l {
        return items;
    }
    let gather = |co: usize, row: &mut [f32]| {
        for (dst, item) in row.chunks_exact_mut(l).zip(items.chunks_exact(s.output_len())) {
            dst.copy_from_slice(&item[co * l..][..l]);
        }
    };
    let matrix = &mut scratch[..s.c_out * n];
    if spread {
        matrix.par_chunks_exact_mut(n).enumerate().for_each(|(co, row)| gather(co, row));
    } else {
        matrix.chunks_exact_mut(n).enumerate().for_each(|(co, row)| gather(co, row));
    }
    matrix
}

/// The inverse of [`items_as_matrix`]: a `[C_out, items * oh * ow]` matrix back into items (one
/// item per task on rayon's threads where `spread`).
fn matrix_to_items(s: &ConvShape, matrix: &[f32], items: &mut [f32], spread: bool) {
    let (l, n) = (s.positions(), items.len() / s.output_len() * s.positions());
    let scatter = |g: usize, item: &mut [f32]| {
        for (co, row) in item.chunks_exact_mut(l).enumerate() {
            row.copy_from_slice(&matrix[co * n + g * l..][..l]);
        }
    };
    if spread {
        items.par_chunks_exact_mut(s.output_len()).enumerate().for_each(|(g, item)| scatter(g, item));
    } else {
        items.chunks_exact_mut(s.output_len()).enumerate().for_each(|(g, item)| scatter(g, item));
    }
}

/// Forward: `y = conv(x, weight) + bias`, `[B, C, H, W] -> [B, C_out, oh, ow]`.
pub fn forward(s: &ConvShape, x: &[f32], weight: &[f32], bias: &[f32]) -> Vec<f32> {
    check_lengths(s, x, weight, bias);
    let (kk, l, group) = (s.patch_len(), s.positions(), s.group());
    let parallelism = gemm_parallelism(s.batch.div_ceil(group));
    let spread = spreads_copies(parallelism);
    let mut y = zeroed(s.batch * s.output_len());
    y.par_chunks_mut(group * s.output_len()).zip(x.par_chunks(group * s.input_len())).for_each_init(
        || (Scratch::take(kk * group * l), Scratch::take(s.c_out * group * l), phase_scratch(s)),
        |(cols, scratch, phased), (y_group, x_group)| {
            let n = x_group.len() / s.input_len() * l;
            let out: &mut [f32] = if n == l { y_group } else { scratch };
            for (row, b) in out.chunks_exact_mut(n).zip(bias) {
                row.fill(*b);
            }
            im2col_group(s, x_group, cols, n, spread, phased);
            matmul(parallelism, [s.c_out, n, kk], out, n, true, weight, [kk, 1], cols, [n, 1]);
            if n != l {
                matrix_to_items(s, scratch, y_group, spread);
            }
        },
    );
    y
}

/// Input gradient: `dL/dx` `[B, C, H, W]` from the output gradient `gy` `[B, C_out, oh, ow]`.
pub fn backward_input(s: &ConvShape, weight: &[f32], gy: &[f32]) -> Vec<f32> {
    assert_eq!(weight.len(), s.c_out * s.patch_len(), "conv2d weight length");
    assert_eq!(gy.len(), s.batch * s.output_len(), "conv2d output-gradient length");
    let (kk, l, group) = (s.patch_len(), s.positions(), s.group());
    let parallelism = gemm_parallelism(s.batch.div_ceil(group));
    let spread = spreads_copies(parallelism);
    let mut gx = zeroed(s.batch * s.input_len());
    gx.par_chunks_mut(group * s.input_len()).zip(gy.par_chunks(group * s.output_len())).for_each_init(
        || (Scratch::take(kk * group * l), Scratch::take(s.c_out * group * l), phase_scratch(s)),
        |(cols, scratch, phased), (gx_group, gy_group)| {
            let n = gy_group.len() / s.output_len() * l;
            let gy_matrix = items_as_matrix(s, gy_group, scratch, spread);
            // cols [kk, n] = weight^T [kk, C_out] * gy [C_out, n]
            matmul(parallelism, [kk, n, s.c_out], cols, n, false, weight, [1, kk], gy_matrix, [n, 1]);
            if spread {
                // Fewer groups than threads (conv4's 2 x 2 last layer at 64 px is one group of the
                // whole batch): each item's col2im reads the shared patch matrix and writes only
                // its own gradient, with the same additions, so the items go to every thread.
                let cols: &[f32] = cols;
                gx_group.par_chunks_exact_mut(s.input_len()).enumerate().for_each_init(
                    || phase_scratch(s),
                    |phased, (g, gx_item)| col2im(s, cols, n, g * l, gx_item, phased),
                );
            } else {
                for (g, gx_item) in gx_group.chunks_exact_mut(s.input_len()).enumerate() {
                    col2im(s, cols, n, g * l, gx_item, phased);
                }
            }
        },
    );
    gx
}

/// Weight and bias gradients, `[C_out, C, k, k]` and `[C_out]`, summed over the batch.
pub fn backward_params(s: &ConvShape, x: &[f32], gy: &[f32]) -> (Vec<f32>, Vec<f32>) {
    assert_eq!(x.len(), s.batch * s.input_len(), "conv2d input length");
    assert_eq!(gy.len(), s.batch * s.output_len(), "conv2d output-gradient length");
    let (kk, l, group) = (s.patch_len(), s.positions(), s.group());
    let groups = s.batch.div_ceil(group);
    let parts = groups.clamp(1, GRADIENT_PARTS);
    let parallelism = gemm_parallelism(parts);
    let spread = spreads_copies(parallelism);
    let partials: Vec<(Vec<f32>, Vec<f32>)> = (0..parts)
        .into_par_iter()
        .map(|part| {
            let (mut gw, mut gb) = (vec![0f32; s.c_out * kk], vec![0f32; s.c_out]);
            let (mut cols, mut scratch) = (Scratch::take(kk * group * l), Scratch::take(s.c_out * group * l));
            let mut phased = phase_scratch(s);
            for grp in part * groups / parts..(part + 1) * groups / parts {
                let first = grp * group;
                let items = group.min(s.batch - first);
                let n = items * l;
                let x_group = &x[first * s.input_len()..][..items * s.input_len()];
                let gy_group = &gy[first * s.output_len()..][..items * s.output_len()];
                im2col_group(s, x_group, &mut cols, n, spread, &mut phased);
                let gy_matrix = items_as_matrix(s, gy_group, &mut scratch, spread);
                // gw [C_out, kk] += gy [C_out, n] * cols^T [n, kk]
                matmul(parallelism, [s.c_out, kk, n], &mut gw, kk, true, gy_matrix, [n, 1], &cols, [1, n]);
                for (b, row) in gb.iter_mut().zip(gy_matrix.chunks_exact(n)) {
                    *b += row.iter().sum::<f32>();
                }
            }
            (gw, gb)
        })
        .collect();
    let mut iter = partials.into_iter();
    let (mut gw, mut gb) = iter.next().expect("at least one part");
    for (pw, pb) in iter {
        gw.iter_mut().zip(pw).for_each(|(a, b)| *a += b);
        gb.iter_mut().zip(pb).for_each(|(a, b)| *a += b);
    }
    (gw, gb)
}

fn check_lengths(s: &ConvShape, x: &[f32], weight: &[f32], bias: &[f32]) {
    assert_eq!(x.len(), s.batch * s.input_len(), "conv2d input length");
    assert_eq!(weight.len(), s.c_out * s.patch_len(), "conv2d weight length");
    assert_eq!(bias.len(), s.c_out, "conv2d bias length");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stride_two_split_puts_every_value_where_the_value_by_value_split_does() {
        for width in 3..=50 {
            let s = ConvShape::new([2, 3, 5, width], [4, 3, 3, 3], 2);
            let x = values(s.input_len(), width as u32);
            // Both start from the same sentinel, so untouched (unused) places must agree too.
            let (mut fast, mut plain) = (vec![-7.0f32; Phases::len(&s)], vec![-7.0f32; Phases::len(&s)]);
            split_phases(&s, &x, &mut fast);
            split_phases_here(&s, &x, &mut plain);
            let bits = |v: &[f32]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&fast), bits(&plain), "width {width}");
        }
    }

    #[test]
    fn the_stride_two_merge_writes_every_value_as_the_value_by_value_merge_does() {
        for width in 3..=50 {
            let s = ConvShape::new([2, 3, 5, width], [4, 3, 3, 3], 2);
            let phased = values(Phases::len(&s), 7 * width as u32);
            let (mut fast, mut plain) = (vec![-7.0f32; s.input_len()], vec![-7.0f32; s.input_len()]);
            merge_phases(&s, &phased, &mut fast);
            merge_phases_here(&s, &phased, &mut plain);
            let bits = |v: &[f32]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&fast), bits(&plain), "width {width}");
            assert!(fast.iter().all(|&v| v != -7.0), "width {width}: a value left unwritten");
        }
    }

    /// The definition, one multiply-add at a time.
    fn naive(s: &ConvShape, x: &[f32], w: &[f32], b: &[f32]) -> Vec<f32> {
        let mut y = vec![0f32; s.batch * s.output_len()];
        for n in 0..s.batch {
            for co in 0..s.c_out {
                for oy in 0..s.out_h {
                    for ox in 0..s.out_w {
                        let mut acc = b[co] as f64;
                        for c in 0..s.c_in {
                            for i in 0..s.kernel {
                                for j in 0..s.kernel {
                                    let xv = x[((n * s.c_in + c) * s.height + oy * s.stride + i) * s.width
                                        + ox * s.stride
                                        + j];
                                    let wv = w[((co * s.c_in + c) * s.kernel + i) * s.kernel + j];
                                    acc += (xv * wv) as f64;
                                }
                            }
                        }
                        y[((n * s.c_out + co) * s.out_h + oy) * s.out_w + ox] = acc as f32;
                    }
                }
            }
        }
        y
    }

    fn values(n: usize, seed: u32) -> Vec<f32> {
        (0..n).map(|i| ((i as u32).wrapping_mul(2654435761).wrapping_add(seed) % 1000) as f32 / 500.0 - 1.0).collect()
    }

    fn close(a: &[f32], b: &[f32], tol: f32) {
        assert_eq!(a.len(), b.len());
        for (i, (x, y)) in a.iter().zip(b).enumerate() {
            assert!((x - y).abs() <= tol * (1.0 + y.abs()), "index {i}: {x} vs {y}");
        }
    }

    /// Shapes that exercise stride 1 and 2, grouping (small maps) and a ragged last group.
    const SHAPES: [([usize; 4], [usize; 4], usize); 4] = [
        ([3, 2, 9, 11], [4, 2, 3, 3], 1),
        ([5, 3, 12, 12], [6, 3, 5, 5], 2),
        ([70, 2, 5, 5], [3, 2, 3, 3], 2),
        ([2, 1, 4, 4], [1, 1, 4, 4], 1),
    ];

    #[test]
    fn forward_matches_the_definition() {
        for (xd, wd, stride) in SHAPES {
            let s = ConvShape::new(xd, wd, stride);
            let (x, w, b) = (values(xd.iter().product(), 1), values(wd.iter().product(), 2), values(wd[0], 3));
            close(&forward(&s, &x, &w, &b), &naive(&s, &x, &w, &b), 1e-4);
        }
    }

    /// Gradients of L = sum(y * r) against the adjoint identities: for the input,
    /// <dL/dx, v> = <conv(v, w, 0), r>; for the weight, dL/dw[o] = sum over positions of r * patch.
    #[test]
    fn gradients_match_the_definition() {
        for (xd, wd, stride) in SHAPES {
            let s = ConvShape::new(xd, wd, stride);
            let (x, w) = (values(xd.iter().product(), 4), values(wd.iter().product(), 5));
            let r = values(s.batch * s.output_len(), 6);
            let zero = vec![0f32; wd[0]];
            // Input gradient: exact for every unit direction e_p, checked through the naive conv.
            let gx = backward_input(&s, &w, &r);
            for p in (0..x.len()).step_by(7) {
                let mut e = vec![0f32; x.len()];
                e[p] = 1.0;
                let want: f32 = naive(&s, &e, &w, &zero).iter().zip(&r).map(|(a, b)| a * b).sum();
                assert!((gx[p] - want).abs() < 1e-3 * (1.0 + want.abs()), "dx[{p}] {} vs {want}", gx[p]);
            }
            // Weight gradient: the same with unit weights.
            let (gw, gb) = backward_params(&s, &x, &r);
            for q in 0..w.len() {
                let mut e = vec![0f32; w.len()];
                e[q] = 1.0;
                let want: f32 = naive(&s, &x, &e, &zero).iter().zip(&r).map(|(a, b)| a * b).sum();
                assert!((gw[q] - want).abs() < 1e-3 * (1.0 + want.abs()), "dw[{q}] {} vs {want}", gw[q]);
            }
            for (co, g) in gb.iter().enumerate() {
                let want: f32 = r.chunks(s.positions()).skip(co).step_by(s.c_out).flatten().sum();
                assert!((g - want).abs() < 1e-3 * (1.0 + want.abs()), "db[{co}] {g} vs {want}");
            }
        }
    }

    /// im2col and col2im by the definition: one strided read or add at a time, in the
    /// `(c, i, j, y, x)` order the kernels keep.
    fn im2col_reference(s: &ConvShape, x: &[f32]) -> Vec<f32> {
        let (k, l) = (s.kernel, s.positions());
        let mut cols = vec![0f32; s.patch_len() * l];
        for c in 0..s.c_in {
            for i in 0..k {
                for j in 0..k {
                    for y in 0..s.out_h {
                        for t in 0..s.out_w {
                            cols[((c * k + i) * k + j) * l + y * s.out_w + t] =
                                x[(c * s.height + y * s.stride + i) * s.width + t * s.stride + j];
                        }
                    }
                }
            }
        }
        cols
    }

    fn col2im_reference(s: &ConvShape, cols: &[f32]) -> Vec<f32> {
        let (k, l) = (s.kernel, s.positions());
        let mut gx = vec![0f32; s.input_len()];
        for c in 0..s.c_in {
            for i in 0..k {
                for j in 0..k {
                    for y in 0..s.out_h {
                        for t in 0..s.out_w {
                            gx[(c * s.height + y * s.stride + i) * s.width + t * s.stride + j] +=
                                cols[((c * k + i) * k + j) * l + y * s.out_w + t];
                        }
                    }
                }
            }
        }
        gx
    }

    /// The phase layout changes where values are read from and summed, not which values or in
    /// what order: bit for bit the definition, for strides 1 to 4 and widths that are and are
    /// not multiples of the stride, and rows narrower than the stride.
    #[test]
    fn im2col_and_col2im_are_the_definition_bit_for_bit() {
        for (xd, wd, stride) in [
            ([1, 2, 9, 11], [1, 2, 3, 3], 1),
            ([1, 3, 12, 12], [1, 3, 5, 5], 2),
            ([1, 2, 13, 10], [1, 2, 3, 3], 2),
            ([1, 2, 14, 17], [1, 2, 4, 4], 3),
            ([1, 1, 9, 9], [1, 1, 1, 1], 4),
            ([1, 2, 1, 1], [1, 2, 1, 1], 3),
            ([1, 1, 4, 2], [1, 1, 1, 1], 3),
        ] {
            let s = ConvShape::new(xd, wd, stride);
            let x = values(s.input_len(), 7);
            let mut cols = vec![f32::NAN; s.patch_len() * s.positions()];
            im2col(&s, &x, &mut cols, s.positions(), 0, &mut phase_scratch(&s));
            let want = im2col_reference(&s, &x);
            assert!(cols.iter().zip(&want).all(|(a, b)| a.to_bits() == b.to_bits()), "im2col {s:?}");
            // Values of mixed magnitudes, so that the order of the additions shows in the bits.
            let g: Vec<f32> =
                values(cols.len(), 8).iter().enumerate().map(|(i, v)| v * 10f32.powi(i as i32 % 7 - 3)).collect();
            let mut gx = vec![0f32; s.input_len()];
            col2im(&s, &g, s.positions(), 0, &mut gx, &mut phase_scratch(&s));
            let want = col2im_reference(&s, &g);
            assert!(gx.iter().zip(&want).all(|(a, b)| a.to_bits() == b.to_bits()), "col2im {s:?}");
        }
    }

    /// A group's patch matrix filled one channel per task (the items' phases split first) holds
    /// the same bits as item after item, at strides 1 to 3.
    #[test]
    fn a_spread_group_patch_matrix_is_item_after_item() {
        for (xd, wd, stride) in
            [([5, 3, 6, 7], [2, 3, 3, 3], 1), ([7, 4, 9, 9], [2, 4, 3, 3], 2), ([3, 2, 11, 10], [1, 2, 2, 2], 3)]
        {
            let s = ConvShape::new(xd, wd, stride);
            let x = values(s.batch * s.input_len(), 9);
            let n = s.batch * s.positions();
            let mut want = vec![f32::NAN; s.patch_len() * n];
            for (g, item) in x.chunks_exact(s.input_len()).enumerate() {
                im2col(&s, item, &mut want, n, g * s.positions(), &mut phase_scratch(&s));
            }
            let mut got = vec![f32::NAN; s.patch_len() * n];
            rayon::ThreadPoolBuilder::new().num_threads(3).build().unwrap().install(|| {
                im2col_group(&s, &x, &mut got, n, true, &mut phase_scratch(&s));
            });
            assert!(got.iter().zip(&want).all(|(a, b)| a.to_bits() == b.to_bits()), "{s:?}");
        }
    }

    #[test]
    #[should_panic(expected = "does not fit")]
    fn a_kernel_larger_than_the_map_is_refused() {
        ConvShape::new([1, 1, 2, 2], [1, 1, 3, 3], 1);
    }

    /// Values whose products and sums round (unlike [`values`]' multiples of 1/500).
    fn rough_values(n: usize, seed: u64) -> Vec<f32> {
        let mut state = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (0..n)
            .map(|_| {
                state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                ((state >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
            })
            .collect()
    }

    #[test]
    fn one_group_split_by_gemm_over_threads_gives_the_bits_of_one_thread() {
        // conv4's last layer at 64 px, smaller: 2 x 2 outputs, so the whole batch is one group
        // and gemm splits each call over the threads; inner dimensions above gemm's 512-long
        // blocks (576 patch entries), below them (C_out 48), and a call small enough for gemm's
        // small-matrix path (C_out 16, batch 6).
        // And at stride 1, where the items are read in place.
        for (x, w, stride) in
            [([40, 64, 6, 6], [48, 64, 3, 3], 2), ([6, 64, 5, 5], [16, 64, 3, 3], 2), ([40, 8, 4, 4], [16, 8, 3, 3], 1)]
        {
            let s = ConvShape::new(x, w, stride);
            assert_eq!(s.batch.div_ceil(s.group()), 1, "{s:?} should be one group");
            let (xv, wv, bv) = (
                rough_values(s.batch * s.input_len(), 1),
                rough_values(s.c_out * s.patch_len(), 2),
                rough_values(s.c_out, 3),
            );
            let gy = rough_values(s.batch * s.output_len(), 4);
            let run = |threads| {
                rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(|| {
                    assert_eq!(matches!(gemm_parallelism(1), Parallelism::Rayon(_)), threads > 1);
                    (forward(&s, &xv, &wv, &bv), backward_input(&s, &wv, &gy), backward_params(&s, &xv, &gy))
                })
            };
            let one = run(1);
            for threads in [2, 3, 4] {
                let many = run(threads);
                let bits = |v: &[f32]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&one.0), bits(&many.0), "forward, {threads} threads");
                assert_eq!(bits(&one.1), bits(&many.1), "input gradient, {threads} threads");
                assert_eq!(bits(&one.2.0), bits(&many.2.0), "weight gradient, {threads} threads");
                assert_eq!(bits(&one.2.1), bits(&many.2.1), "bias gradient, {threads} threads");
            }
            close(&one.0, &naive(&s, &xv, &wv, &bv), 1e-3);
        }
    }
}
