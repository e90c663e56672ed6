//! conv4's four layers at the paper's scale (batch 128, a 9-channel 128 x 128 RGB stack): burn's
//! own `conv2d` against mmrl's conv layer (`mmrl::engine::conv`, im2col + gemm), forward alone
//! and forward + backward, plus a 2048^2 matmul as the machine's fp32 reference in the same run.
//! The backward computes what training needs: weight and bias gradients everywhere, the input
//! gradient from the second layer on (the first layer's input is an observation).
//! FLOPs are printed per layer: GFLOP/s = GFLOP / median (x 3 for forward + backward, x 2 for
//! the first layer's backward-less input).

use burn::tensor::module::conv2d as burn_conv2d;
use burn::tensor::ops::ConvOptions;
use burn::tensor::{Distribution, Tensor};
use criterion::{Criterion, criterion_group, criterion_main};
use mmrl::engine::conv::conv2d;
use mmrl::engine::conv::kernels::ConvShape;
use mmrl::engine::device::cpu;
use mmrl::engine::layers::conv_output_size;
use mmrl::plugins::encoder::conv4::LAYERS;

type ConvFn = fn(Tensor<4>, Tensor<4>, Tensor<1>, usize) -> Tensor<4>;

fn burns(x: Tensor<4>, w: Tensor<4>, b: Tensor<1>, stride: usize) -> Tensor<4> {
    burn_conv2d(x, w, Some(b), ConvOptions::new([stride, stride], [0, 0], [1, 1], 1))
}

fn benches(c: &mut Criterion) {
    let device = cpu();
    let n = 2048;
    let a = Tensor::<2>::random([n, n], Distribution::Normal(0.0, 1.0), &device);
    let m = Tensor::<2>::random([n, n], Distribution::Normal(0.0, 1.0), &device);
    c.bench_function("matmul 2048x2048 fp32 (peak reference, 17.2 GFLOP)", |bench| {
        bench.iter(|| a.clone().matmul(m.clone()).into_data())
    });
    let (batch, mut channels, mut side) = (128, 9, 128);
    for (i, layer) in LAYERS.iter().enumerate() {
        let shape = ConvShape::new(
            [batch, channels, side, side],
            [layer.channels, channels, layer.kernel, layer.kernel],
            layer.stride,
        );
        let name = format!(
            "conv{} {channels}->{} {k}x{k}/{s} at {side}px",
            i + 1,
            layer.channels,
            k = layer.kernel,
            s = layer.stride
        );
        println!("{name}: {:.1} GFLOP forward", shape.flop() / 1e9);
        let x = Tensor::<4>::random([batch, channels, side, side], Distribution::Normal(0.0, 1.0), &device);
        let x = if i == 0 { x } else { x.require_grad() };
        let w = Tensor::<4>::random(
            [layer.channels, channels, layer.kernel, layer.kernel],
            Distribution::Normal(0.0, 0.1),
            &device,
        )
        .require_grad();
        let b = Tensor::<1>::zeros([layer.channels], &device).require_grad();
        for (which, conv) in [("burn", burns as ConvFn), ("mmrl", conv2d as ConvFn)] {
            c.bench_function(&format!("{name} forward {which}"), |bench| {
                bench
                    .iter(|| conv(x.clone().detach(), w.clone().detach(), b.clone().detach(), layer.stride).into_data())
            });
            c.bench_function(&format!("{name} forward+backward {which}"), |bench| {
                bench.iter(|| {
                    let grads = conv(x.clone(), w.clone(), b.clone(), layer.stride).sum().backward();
                    w.grad(&grads).unwrap().into_data()
                })
            });
        }
        channels = layer.channels;
        side = conv_output_size(side, layer.kernel, layer.stride).unwrap();
    }
}

criterion_group! {
    name = conv;
    config = Criterion::default().sample_size(10).warm_up_time(std::time::Duration::from_millis(1));
    targets = benches
}
criterion_main!(conv);
