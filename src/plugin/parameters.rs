//! Parameter counts of the standard layers, for the config traits' `parameter_count` (the memory
//! estimate counts every parameter a run builds before anything is allocated).
//!
//! A count is the number of f32 values a layer holds (weights and biases), one copy: the
//! estimate multiplies by what each copy costs (a trained network's weight, gradient and Adam's
//! two moments; a target copy's weight alone). Every function saturates instead of overflowing,
//! so an impossible size gives a huge count (and a refusal), never a wrap.

/// `Linear(d_in -> d_out)` with a bias: `(d_in + 1) * d_out`.
pub fn linear(d_in: usize, d_out: usize) -> u64 {
    (d_in as u64).saturating_add(1).saturating_mul(d_out as u64)
}

/// A `kernel x kernel` convolution `c_in -> c_out` with a bias: `c_in * c_out * k^2 + c_out`.
pub fn conv(c_in: usize, c_out: usize, kernel: usize) -> u64 {
    (c_in as u64)
        .saturating_mul(c_out as u64)
        .saturating_mul((kernel as u64).saturating_mul(kernel as u64))
        .saturating_add(c_out as u64)
}

/// `LayerNorm(d)`: a scale and a shift, `2 d`.
pub fn layer_norm(d: usize) -> u64 {
    (d as u64).saturating_mul(2)
}

/// An MLP `d_in -> hidden[0] -> ... -> d_out` of biased linear layers.
pub fn mlp(d_in: usize, hidden: &[usize], d_out: usize) -> u64 {
    let mut dims = vec![d_in];
    dims.extend_from_slice(hidden);
    dims.push(d_out);
    dims.windows(2).map(|w| linear(w[0], w[1])).fold(0, u64::saturating_add)
}

/// A latent head (flatten a `[C, H, W]` map -> Linear -> LayerNorm), the projection every
/// built-in encoder ends in.
pub fn latent_head(map: [usize; 3], latent: usize) -> u64 {
    let flat = map.iter().fold(1usize, |a, &d| a.saturating_mul(d));
    linear(flat, latent).saturating_add(layer_norm(latent))
}

/// The sum of `counts`, saturating.
pub fn total(counts: impl IntoIterator<Item = u64>) -> u64 {
    counts.into_iter().fold(0, u64::saturating_add)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_follow_the_layer_shapes() {
        assert_eq!(linear(3, 2), 8);
        assert_eq!(conv(3, 4, 3), 3 * 4 * 9 + 4);
        assert_eq!(layer_norm(5), 10);
        assert_eq!(mlp(4, &[8], 1), 5 * 8 + 9);
        assert_eq!(mlp(4, &[], 2), 10);
        assert_eq!(latent_head([2, 3, 3], 4), 19 * 4 + 8);
    }

    #[test]
    fn impossible_sizes_saturate_instead_of_wrapping() {
        assert_eq!(linear(usize::MAX, usize::MAX), u64::MAX);
        assert_eq!(latent_head([usize::MAX, 2, 2], 2), u64::MAX);
        assert_eq!(total([u64::MAX, 5]), u64::MAX);
    }
}
