//! The per-pass timing behind passes.txt: the minimum of N calls of each im2col-route pass of
//! conv4 at 64 px (batch 128, the events' 15-channel first layer), on the calling thread's rayon
//! pool. Built as a scratch example (`examples/ab_conv.rs`, not kept in the tree) against each
//! build's library: `cargo build --release --example ab_conv`, then `RAYON_NUM_THREADS=1 ab_conv 12`.
use mmrl::engine::conv::kernels::{self, ConvShape};
use std::time::Instant;

fn values(n: usize, seed: u32) -> Vec<f32> {
    (0..n).map(|i| ((i as u32).wrapping_mul(2654435761).wrapping_add(seed) % 1000) as f32 / 500.0 - 1.0).collect()
}

fn min_ms(n: usize, mut f: impl FnMut()) -> f64 {
    (0..n)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64() * 1e3
        })
        .fold(f64::INFINITY, f64::min)
}

fn main() {
    let n: usize = std::env::args().nth(1).map(|a| a.parse().unwrap()).unwrap_or(20);
    let layers = [(64, 5, 2), (128, 3, 2), (256, 3, 2), (256, 3, 2)];
    let (mut channels, mut side) = (15, 64);
    for (i, &(c_out, k, stride)) in layers.iter().enumerate() {
        let s = ConvShape::new([128, channels, side, side], [c_out, channels, k, k], stride);
        let x = values(128 * s.input_len(), 1);
        let w = values(c_out * s.patch_len(), 2);
        let b = values(c_out, 3);
        let gy = values(128 * s.output_len(), 4);
        let f = min_ms(n, || {
            std::hint::black_box(kernels::forward(&s, &x, &w, &b));
        });
        let g = min_ms(n, || {
            std::hint::black_box(kernels::backward_params(&s, &x, &gy));
        });
        let h = if i > 0 {
            min_ms(n, || {
                std::hint::black_box(kernels::backward_input(&s, &w, &gy));
            })
        } else {
            0.0
        };
        println!("conv{} fwd {f:.2} wgrad {g:.2} igrad {h:.2}", i + 1);
        channels = c_out;
        side = s.out_h;
    }
}
