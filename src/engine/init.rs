//! Seeded parameter initialisers.
//!
//! Every parameter in mmrl is drawn from an [`InitRng`] seeded by the run's seed, never from a
//! global generator, so the same config and seed give the same network on the same machine.
//! Schemes follow the paper's code (SAC-AE's `weight_init`): orthogonal weights for linear
//! layers, delta-orthogonal for convolutions (all taps zero but the centre, which is orthogonal
//! with ReLU gain), zero biases.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// The gain PyTorch's `calculate_gain("relu")` gives: sqrt(2).
pub const RELU_GAIN: f64 = std::f64::consts::SQRT_2;

/// A deterministic random source for parameter initialisation.
#[derive(Clone, Debug)]
pub struct InitRng(ChaCha8Rng);

impl InitRng {
    /// A generator seeded from `seed`.
    pub fn new(seed: u64) -> Self {
        Self(ChaCha8Rng::seed_from_u64(seed))
    }

    /// An independent generator for a named part (e.g. `"critic.encoder.rgb"`), so that adding a
    /// part does not shift the draws of the others.
    pub fn fork(&self, label: &str) -> Self {
        let mut base = self.0.clone();
        let mut h: u64 = base.r#gen();
        for b in label.bytes() {
            h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
        Self::new(h)
    }

    /// One standard-normal draw.
    pub fn normal(&mut self) -> f64 {
        self.0.sample(StandardNormal)
    }

    /// One uniform draw in `[low, high)`.
    pub fn uniform(&mut self, low: f64, high: f64) -> f64 {
        self.0.gen_range(low..high)
    }
}

/// A `rows x cols` matrix (row-major) with orthonormal rows when `rows <= cols` and orthonormal
/// columns otherwise, scaled by `gain` (PyTorch's `orthogonal_`: QR of a Gaussian matrix with the
/// signs fixed so that R has a positive diagonal).
pub fn orthogonal(rows: usize, cols: usize, gain: f64, rng: &mut InitRng) -> Vec<f32> {
    assert!(rows > 0 && cols > 0, "orthogonal init needs a non-empty matrix");
    // Work on a tall matrix (n x k, n >= k) and orthonormalise its k columns.
    let (n, k) = if rows >= cols { (rows, cols) } else { (cols, rows) };
    let mut a: Vec<Vec<f64>> = (0..k).map(|_| (0..n).map(|_| rng.normal()).collect()).collect();
    // Modified Gram-Schmidt, twice for numerical orthogonality. The diagonal of R stays positive.
    for j in 0..k {
        for _pass in 0..2 {
            for i in 0..j {
                let (done, rest) = a.split_at_mut(j);
                let (qi, aj) = (&done[i], &mut rest[0]);
                let dot: f64 = qi.iter().zip(aj.iter()).map(|(x, y)| x * y).sum();
                for (y, x) in aj.iter_mut().zip(qi) {
                    *y -= dot * x;
                }
            }
        }
        let norm = a[j].iter().map(|v| v * v).sum::<f64>().sqrt();
        for v in &mut a[j] {
            *v /= norm;
        }
    }
    let mut out = vec![0f32; rows * cols];
    for r in 0..rows {
        for c in 0..cols {
            // Tall case: column c of Q is a[c], element r. Wide case: row r is a[r], element c.
            let v = if rows >= cols { a[c][r] } else { a[r][c] };
            out[r * cols + c] = (v * gain) as f32;
        }
    }
    out
}

/// A conv kernel `[out, in, kh, kw]` (row-major) that is zero except at the centre tap, where it
/// is an `out x in` orthogonal matrix scaled by `gain` (delta-orthogonal init).
pub fn delta_orthogonal(
    out_channels: usize,
    in_channels: usize,
    kernel: [usize; 2],
    gain: f64,
    rng: &mut InitRng,
) -> Vec<f32> {
    let [kh, kw] = kernel;
    let centre = orthogonal(out_channels, in_channels, gain, rng);
    let mut w = vec![0f32; out_channels * in_channels * kh * kw];
    let (mh, mw) = (kh / 2, kw / 2);
    for o in 0..out_channels {
        for i in 0..in_channels {
            w[((o * in_channels + i) * kh + mh) * kw + mw] = centre[o * in_channels + i];
        }
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gram(m: &[f32], rows: usize, cols: usize) -> Vec<f64> {
        let mut g = vec![0f64; rows * rows];
        for i in 0..rows {
            for j in 0..rows {
                g[i * rows + j] = (0..cols).map(|c| f64::from(m[i * cols + c]) * f64::from(m[j * cols + c])).sum();
            }
        }
        g
    }

    #[test]
    fn orthogonal_rows_give_identity_gram() {
        for (rows, cols) in [(50, 9216), (32, 64), (16, 16), (3, 7)] {
            let w = orthogonal(rows, cols, 1.0, &mut InitRng::new(7));
            let g = gram(&w, rows, cols);
            for i in 0..rows {
                for j in 0..rows {
                    let expect = if i == j { 1.0 } else { 0.0 };
                    assert!((g[i * rows + j] - expect).abs() < 1e-5, "{rows}x{cols} [{i},{j}]");
                }
            }
        }
    }

    #[test]
    fn orthogonal_tall_has_orthonormal_columns() {
        let (rows, cols) = (256, 52);
        let w = orthogonal(rows, cols, 1.0, &mut InitRng::new(3));
        // Transpose and check W^T W = I.
        let mut t = vec![0f32; rows * cols];
        for r in 0..rows {
            for c in 0..cols {
                t[c * rows + r] = w[r * cols + c];
            }
        }
        let g = gram(&t, cols, rows);
        for i in 0..cols {
            assert!((g[i * cols + i] - 1.0).abs() < 1e-5);
            assert!(g[i * cols + (i + 1) % cols].abs() < 1e-5);
        }
    }

    #[test]
    fn delta_orthogonal_is_zero_off_centre() {
        let w = delta_orthogonal(4, 3, [3, 3], RELU_GAIN, &mut InitRng::new(1));
        for o in 0..4 {
            for i in 0..3 {
                for y in 0..3 {
                    for x in 0..3 {
                        let v = w[((o * 3 + i) * 3 + y) * 3 + x];
                        if (y, x) != (1, 1) {
                            assert_eq!(v, 0.0);
                        }
                    }
                }
            }
        }
        // Tall 4x3 centre: each column (input channel) has squared norm gain^2 = 2.
        let column: f64 = (0..4).map(|o| f64::from(w[((o * 3) * 3 + 1) * 3 + 1]).powi(2)).sum();
        assert!((column - 2.0).abs() < 1e-5, "{column}");
    }

    #[test]
    fn same_seed_same_draws_and_forks_differ() {
        let a = orthogonal(5, 8, 1.0, &mut InitRng::new(11));
        let b = orthogonal(5, 8, 1.0, &mut InitRng::new(11));
        assert_eq!(a, b);
        let root = InitRng::new(11);
        let x = root.fork("a").normal();
        let y = root.fork("b").normal();
        assert_ne!(x, y);
        assert_eq!(x, root.fork("a").normal());
    }
}
