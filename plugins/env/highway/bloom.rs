//! Bloom: Unreal's sum-of-Gaussians ("SOG", CARLA 0.9.13's `BloomMethod`) on the HDR scene
//! colour, added before exposure and tonemapping.
//!
//! Unreal blurs the scene colour (threshold -1: all of it, CARLA's setting) with six Gaussians
//! of sizes `Bloom{1..6}Size x BloomSizeScale` percent of the image width and adds
//! `intensity x sum_i tint_i x blur_i`. The sizes (0.3, 1, 2, 10, 30, 64; scale 4) and tints
//! (0.3465, 0.138, 0.1176, 0.066, 0.066, 0.061) are Unreal 4.26's post-process defaults, which
//! CARLA does not override; the intensity is CARLA's 0.675.
//!
//! mmrl's approximations (not sourced): a size is read as the kernel's extent (3 sigma); the
//! smallest kernel (1.2 % of the width, under 2 px at 128 px) is taken as the identity; the
//! other five are three box passes each on a quarter-resolution copy, each continuing from the
//! last (Gaussians compose: sigma_b^2 = sigma_a^2 + step^2), upsampled bilinearly.
//!
//! Shapes: planar `[3, height, width]` in and out.

use super::fast_math::wide_kernel;

/// Unreal 4.26's default Bloom1..6 sizes, in percent of the image width.
const SIZES: [f32; 6] = [0.3, 1.0, 2.0, 10.0, 30.0, 64.0];
/// Unreal's default `BloomSizeScale`.
const SIZE_SCALE: f32 = 4.0;
/// Unreal 4.26's default Bloom1..6 tints (grey).
const TINTS: [f32; 6] = [0.3465, 0.138, 0.1176, 0.066, 0.066, 0.061];
/// The low-resolution buffer's downsampling factor.
const DOWN: usize = 4;

/// Scratch buffers of the bloom pass.
#[derive(Default)]
pub struct Bloom {
    low: Vec<f32>,
    sum: Vec<f32>,
    tmp: Vec<f32>,
    transposed: Vec<f32>,
    /// Per output column: the low-resolution columns it lies between and its weight.
    columns: Vec<(usize, usize, f32)>,
    /// The low-resolution rows widened to the full width, `[lh, width]`.
    wide: Vec<f32>,
    /// One row of running sums (scratch of the downsampling and the box passes).
    acc: Vec<f32>,
}

/// The sigmas (in low-resolution pixels) of Bloom2..6 on an image `width` pixels wide.
fn sigmas(width: usize) -> [f32; 5] {
    std::array::from_fn(|i| SIZES[i + 1] * SIZE_SCALE / 100.0 * width as f32 / 3.0 / DOWN as f32)
}

/// The box radius whose three passes have about variance `sigma^2` (three passes of width w
/// have variance 3 (w^2 - 1) / 12).
fn box_radius(sigma: f32) -> usize {
    (((4.0 * sigma * sigma + 1.0).sqrt() - 1.0) / 2.0).round().max(0.0) as usize
}

impl Bloom {
    /// `out = planes + intensity x bloom(planes)`, planar `[3, height, width]`.
    pub fn apply(&mut self, planes: &[f32], (width, height): (usize, usize), intensity: f32, out: &mut [f32]) {
        let n = width * height;
        let (lw, lh) = (width.div_ceil(DOWN), height.div_ceil(DOWN));
        let ln = lw * lh;
        self.low.resize(ln, 0.0);
        self.tmp.resize(ln, 0.0);
        self.transposed.resize(ln, 0.0);
        self.sum.resize(3 * ln, 0.0);
        self.sum.fill(0.0);
        let sigmas = sigmas(width);
        for k in 0..3 {
            downsample(&planes[k * n..(k + 1) * n], (width, height), lw, &mut self.acc, &mut self.low);
            // Gaussians cascade: blurring by sigma_a then by sqrt(sigma_b^2 - sigma_a^2) is
            // blurring by sigma_b, so each kernel continues from the last one's result.
            let mut done = 0.0f32;
            for (sigma, tint) in sigmas.iter().zip(&TINTS[1..]) {
                let step = (sigma * sigma - done * done).max(0.0).sqrt();
                done = *sigma;
                let radius = box_radius(step);
                if radius > 0 {
                    // Three column passes, then (transposed) three row passes: box filters
                    // along the two axes commute, and a column pass runs along rows in memory.
                    for _ in 0..3 {
                        box_columns(&self.low, lw, radius, &mut self.acc, &mut self.tmp);
                        std::mem::swap(&mut self.low, &mut self.tmp);
                    }
                    transpose(&self.low, lw, &mut self.transposed);
                    for _ in 0..3 {
                        box_columns(&self.transposed, lh, radius, &mut self.acc, &mut self.tmp);
                        std::mem::swap(&mut self.transposed, &mut self.tmp);
                    }
                    transpose(&self.transposed, lh, &mut self.low);
                }
                for (s, b) in self.sum[k * ln..(k + 1) * ln].iter_mut().zip(&self.low) {
                    *s += tint * b;
                }
            }
        }
        self.columns.clear();
        self.columns.extend((0..width).map(|col| {
            let x = ((col as f32 + 0.5) / DOWN as f32 - 0.5).clamp(0.0, (lw - 1) as f32);
            let x0 = x as usize;
            (x0, (x0 + 1).min(lw - 1), x - x0 as f32)
        }));
        // Each low-resolution row widened to the full width once (scaled by the intensity);
        // output rows are then a vertical blend of two of them.
        self.wide.resize(lh * width, 0.0);
        let identity = 1.0 + intensity * TINTS[0];
        for k in 0..3 {
            let low = &self.sum[k * ln..(k + 1) * ln];
            for (line, wide) in low.chunks_exact(lw).zip(self.wide.chunks_exact_mut(width)) {
                for (w, &(x0, x1, fx)) in wide.iter_mut().zip(&self.columns) {
                    *w = intensity * (line[x0] + (line[x1] - line[x0]) * fx);
                }
            }
            let (src, dst) = (&planes[k * n..(k + 1) * n], &mut out[k * n..(k + 1) * n]);
            for row in 0..height {
                let y = ((row as f32 + 0.5) / DOWN as f32 - 0.5).clamp(0.0, (lh - 1) as f32);
                let (y0, fy) = (y as usize, y - (y as usize) as f32);
                let y1 = (y0 + 1).min(lh - 1);
                let (top, bottom) =
                    (&self.wide[y0 * width..(y0 + 1) * width], &self.wide[y1 * width..(y1 + 1) * width]);
                let line = row * width..(row + 1) * width;
                blend_row(&src[line.clone()], (top, bottom), fy, identity, &mut dst[line]);
            }
        }
    }
}

wide_kernel! {
    /// One output row: `src x identity` plus the blend of two widened bloom rows at `fy`.
    fn blend_row(src: &[f32], rows: (&[f32], &[f32]), fy: f32, identity: f32, dst: &mut [f32]) {
        let (top, bottom) = rows;
        for (((d, &s), &t), &b) in dst.iter_mut().zip(src).zip(top).zip(bottom) {
            *d = s * identity + t + (b - t) * fy;
        }
    }
}

/// Mean of each `DOWN x DOWN` block (partial blocks at the edges average what they hold):
/// rows summed in groups first (along memory) into `acc`, then each group's columns.
fn downsample(plane: &[f32], (width, height): (usize, usize), lw: usize, acc: &mut Vec<f32>, out: &mut [f32]) {
    acc.resize(width, 0.0);
    for (q_row, rows) in plane.chunks(DOWN * width).enumerate() {
        acc.fill(0.0);
        for line in rows.chunks_exact(width) {
            add_row(line, acc);
        }
        let rows_in = (height - q_row * DOWN).min(DOWN);
        for (c, block) in acc.chunks(DOWN).enumerate() {
            out[q_row * lw + c] = block.iter().sum::<f32>() / (rows_in * block.len()) as f32;
        }
    }
}

wide_kernel! {
    /// `acc += line`, element-wise.
    fn add_row(line: &[f32], acc: &mut [f32]) {
        for (a, &v) in acc.iter_mut().zip(line) {
            *a += v;
        }
    }
}

/// `plane` (rows of `width`) transposed into `out` (rows of `plane.len() / width`).
fn transpose(plane: &[f32], width: usize, out: &mut [f32]) {
    let height = plane.len() / width;
    for (row, line) in plane.chunks_exact(width).enumerate() {
        for (col, &v) in line.iter().enumerate() {
            out[col * height + row] = v;
        }
    }
}

/// Box mean of width `2 radius + 1` along columns, edges clamped: running sums of whole rows
/// (in `acc`), so the inner loop runs along a row.
fn box_columns(plane: &[f32], width: usize, radius: usize, acc: &mut Vec<f32>, out: &mut [f32]) {
    wide_kernel! {
        fn run(plane: &[f32], width: usize, radius: usize, acc: &mut Vec<f32>, out: &mut [f32]) {
            box_columns_body(plane, width, radius, acc, out)
        }
    }
    run(plane, width, radius, acc, out);
}

#[inline(always)]
fn box_columns_body(plane: &[f32], width: usize, radius: usize, acc: &mut Vec<f32>, out: &mut [f32]) {
    let height = plane.len() / width;
    let scale = 1.0 / (2 * radius + 1) as f32;
    let r = radius as isize;
    let line = |i: isize| {
        let y = i.clamp(0, height as isize - 1) as usize;
        &plane[y * width..(y + 1) * width]
    };
    acc.clear();
    acc.resize(width, 0.0);
    for i in -r..=r {
        for (a, v) in acc.iter_mut().zip(line(i)) {
            *a += v;
        }
    }
    for (row, dst) in out.chunks_exact_mut(width).enumerate() {
        let y = row as isize;
        let (enter, leave) = (line(y + r + 1), line(y - r));
        for (((d, a), e), l) in dst.iter_mut().zip(acc.iter_mut()).zip(enter).zip(leave) {
            *d = *a * scale;
            *a += e - l;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_uniform_image_gains_the_summed_tints() {
        let (w, h) = (16, 12);
        let planes = vec![2.0f32; 3 * w * h];
        let mut out = vec![0.0; 3 * w * h];
        Bloom::default().apply(&planes, (w, h), 0.5, &mut out);
        let gain = 1.0 + 0.5 * TINTS.iter().sum::<f32>();
        assert!(out.iter().all(|&v| (v - 2.0 * gain).abs() < 1e-4), "{:?}", &out[..4]);
    }

    #[test]
    fn a_bright_point_glows_around_and_zero_intensity_is_the_identity() {
        let (w, h) = (32, 32);
        let mut planes = vec![0.0f32; 3 * w * h];
        planes[16 * w + 16] = 1000.0;
        let mut out = vec![0.0; 3 * w * h];
        Bloom::default().apply(&planes, (w, h), 0.675, &mut out);
        // The glow reaches pixels the point does not cover, falling off with distance.
        assert!(out[16 * w + 20] > out[16 * w + 28] && out[16 * w + 28] > 0.0);
        let total_in: f32 = planes.iter().sum();
        let total_out: f32 = out.iter().sum();
        assert!(total_out > total_in, "bloom adds light");
        Bloom::default().apply(&planes, (w, h), 0.0, &mut out);
        assert_eq!(out, planes);
    }
}
