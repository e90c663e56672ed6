//! GELU forward + backward on Transfuser's MLP activations (batch 128 x 128 tokens x 512): burn
//! flex's `gelu` (libm `erff` per element) against mmrl's node (`mmrl::engine::gelu`).

use burn::tensor::activation::gelu as burn_gelu;
use burn::tensor::{Distribution, Tensor};
use criterion::{Criterion, criterion_group, criterion_main};
use mmrl::engine::device::cpu;
use mmrl::engine::gelu::gelu;

type GeluFn = fn(Tensor<3>) -> Tensor<3>;

fn benches(c: &mut Criterion) {
    let device = cpu();
    let x = Tensor::<3>::random([128, 128, 512], Distribution::Normal(0.0, 1.0), &device).require_grad();
    for (which, f) in [("burn", burn_gelu as GeluFn), ("mmrl", gelu as GeluFn)] {
        c.bench_function(&format!("gelu forward+backward 128x128x512 {which}"), |b| {
            b.iter(|| {
                let grads = f(x.clone()).sum().backward();
                x.grad(&grads).unwrap().into_data()
            })
        });
    }
}

criterion_group! {
    name = gelu_bench;
    config = Criterion::default().sample_size(20);
    targets = benches
}
criterion_main!(gelu_bench);
