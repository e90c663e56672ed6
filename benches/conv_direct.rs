//! The encoders' conv layers at the mini studies' scale (SAC-AE's four 3x3 layers of 32 filters,
//! RGB stack of 9 channels at 32 px, batch 32) and conv4's at 64 px (batch 128): the im2col + gemm
//! kernels (`mmrl::engine::conv::kernels`) against the direct ones (`mmrl::engine::conv::direct`),
//! each pass on its own, on the calling thread's rayon pool; on a CPU with AVX-512F the direct
//! passes also on their AVX2 tiles (`narrow`, the same bits), so both tile widths are measured in
//! one run. GFLOP per pass are printed.

use criterion::{Criterion, criterion_group, criterion_main};
use mmrl::engine::conv::direct;
use mmrl::engine::conv::kernels::{self, ConvShape};

fn values(n: usize, seed: u32) -> Vec<f32> {
    (0..n).map(|i| ((i as u32).wrapping_mul(2654435761).wrapping_add(seed) % 1000) as f32 / 500.0 - 1.0).collect()
}

/// (name, batch, input channels, side, [(C_out, k, stride)]).
type Stack = (&'static str, usize, usize, usize, &'static [(usize, usize, usize)]);

const STACKS: [Stack; 2] = [
    ("sac-ae 32px b32", 32, 9, 32, &[(32, 3, 2), (32, 3, 1), (32, 3, 1), (32, 3, 1)]),
    ("conv4 64px b128", 128, 9, 64, &[(64, 5, 2), (128, 3, 2), (256, 3, 2), (256, 3, 2)]),
];

fn benches(c: &mut Criterion) {
    for (stack, batch, mut channels, mut side, layers) in STACKS {
        for (i, &(c_out, k, stride)) in layers.iter().enumerate() {
            let s = ConvShape::new([batch, channels, side, side], [c_out, channels, k, k], stride);
            let name = format!("{stack} conv{} {channels}->{c_out} {k}x{k}/{stride} at {side}px", i + 1);
            println!("{name}: {:.3} GFLOP per pass", s.flop() / 1e9);
            let x = values(batch * s.input_len(), 1);
            let w = values(c_out * s.patch_len(), 2);
            let b = values(c_out, 3);
            let gy = values(batch * s.output_len(), 4);
            let served = direct::serves(&s);
            c.bench_function(&format!("{name} forward im2col"), |z| z.iter(|| kernels::forward(&s, &x, &w, &b)));
            let wide = direct::wide_tiles();
            if served.forward_and_weight {
                c.bench_function(&format!("{name} forward direct"), |z| z.iter(|| direct::forward(&s, &x, &w, &b)));
                if wide {
                    c.bench_function(&format!("{name} forward direct narrow"), |z| {
                        z.iter(|| direct::with_narrow_tiles(|| direct::forward(&s, &x, &w, &b)))
                    });
                }
            }
            c.bench_function(&format!("{name} weight-grad im2col"), |z| {
                z.iter(|| kernels::backward_params(&s, &x, &gy))
            });
            if served.forward_and_weight {
                c.bench_function(&format!("{name} weight-grad direct"), |z| {
                    z.iter(|| direct::backward_params(&s, &x, &gy))
                });
                if wide {
                    c.bench_function(&format!("{name} weight-grad direct narrow"), |z| {
                        z.iter(|| direct::with_narrow_tiles(|| direct::backward_params(&s, &x, &gy)))
                    });
                }
            }
            if i > 0 {
                c.bench_function(&format!("{name} input-grad im2col"), |z| {
                    z.iter(|| kernels::backward_input(&s, &w, &gy))
                });
                if served.input {
                    c.bench_function(&format!("{name} input-grad direct"), |z| {
                        z.iter(|| direct::backward_input(&s, &w, &gy))
                    });
                }
            }
            channels = c_out;
            side = s.out_h;
        }
    }
}

criterion_group! {
    name = conv_direct;
    config = Criterion::default().sample_size(20).warm_up_time(std::time::Duration::from_millis(300)).measurement_time(std::time::Duration::from_secs(2));
    targets = benches
}
criterion_main!(conv_direct);
