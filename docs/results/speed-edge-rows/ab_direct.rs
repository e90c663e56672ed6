//! Scratch (built as `examples/ab_direct.rs` against each build, not kept in the tree): min of N
//! calls per pass of SAC-AE's 32 px conv stack (batch 32) on the direct kernels, one line per run.
use mmrl::engine::conv::direct;
use mmrl::engine::conv::kernels::ConvShape;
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
    let n: usize = std::env::args().nth(1).map(|a| a.parse().unwrap()).unwrap_or(50);
    let layers = [(9, 32, 2), (32, 15, 1), (32, 13, 1), (32, 11, 1)];
    let mut out = String::new();
    for (i, &(c_in, side, stride)) in layers.iter().enumerate() {
        let s = ConvShape::new([32, c_in, side, side], [32, c_in, 3, 3], stride);
        let x = values(32 * s.input_len(), 1);
        let w = values(32 * s.patch_len(), 2);
        let b = values(32, 3);
        let gy = values(32 * s.output_len(), 4);
        let f = min_ms(n, || {
            std::hint::black_box(direct::forward(&s, &x, &w, &b));
        });
        let g = min_ms(n, || {
            std::hint::black_box(direct::backward_params(&s, &x, &gy));
        });
        let h = if direct::serves(&s).input {
            min_ms(n, || {
                std::hint::black_box(direct::backward_input(&s, &w, &gy));
            })
        } else {
            0.0
        };
        out += &format!("conv{} fwd {f:.3} wgrad {g:.3} igrad {h:.3} | ", i + 1);
    }
    println!("{out}");
}
