//! Probe for the forward pass in bands of output rows (forward-bands.patch), 2026-12-24, Zen 3 VM:
//! `kernels::forward` (and `backward_params`, which the patch leaves alone) on three conv4 shapes
//! whose items are groups of their own. Built as `examples/probe_bands.rs` twice, with the patch
//! and with `ConvShape::bands` returning 1, and run alternately (forward-bands-probe.txt).
use mmrl::engine::conv::kernels::{ConvShape, backward_params, forward};
use std::time::Instant;
fn main() {
    let shapes = [([128, 15, 64, 64], [32, 15, 5, 5], 2), ([128, 9, 128, 128], [32, 9, 5, 5], 2), ([128, 32, 62, 62], [32, 32, 3, 3], 2)];
    for (x, w, st) in shapes {
        let s = ConvShape::new(x, w, st);
        let xv: Vec<f32> = (0..s.batch * s.input_len()).map(|i| ((i * 7919) % 1000) as f32 / 1000.0).collect();
        let wv: Vec<f32> = (0..s.c_out * s.patch_len()).map(|i| ((i * 31) % 100) as f32 / 1000.0).collect();
        let bv = vec![0.1f32; s.c_out];
        let mut best = f64::MAX;
        let mut tot = 0.0;
        for _ in 0..15 {
            let t = Instant::now();
            let y = forward(&s, &xv, &wv, &bv);
            std::hint::black_box(&y);
            let e = t.elapsed().as_secs_f64();
            best = best.min(e);
            tot += e;
        }
        let gy: Vec<f32> = (0..s.batch * s.output_len()).map(|i| ((i * 13) % 100) as f32 / 1000.0).collect();
        let t = Instant::now();
        for _ in 0..5 { std::hint::black_box(backward_params(&s, &xv, &gy)); }
        println!("{x:?} forward min {:.2} ms mean {:.2} ms; backward_params mean {:.2} ms", best * 1e3, tot / 15.0 * 1e3, t.elapsed().as_secs_f64() / 5.0 * 1e3);
    }
}
