//! Forward + backward time of every registered feature fusion and value plugin at the paper's
//! dimensions: 2 modalities, 256 x 6 x 6 maps, 50-d latents, f^g of the fusion's width, |A| = 2,
//! batch 128. New plugins are benchmarked automatically.

use burn::tensor::{Distribution, Tensor};
use criterion::{Criterion, criterion_group, criterion_main};
use mmrl::plugin::registry::{PluginKind, plugins_of};
use mmrl::plugin::{BuildContext, EncodedSpec, FusionConfig, ValueConfig, ValueInput, ValueSpec};

const BATCH: usize = 128;

fn benches(c: &mut Criterion) {
    let ctx = BuildContext::cpu(0);
    let device = &ctx.device;
    let encoded: Vec<EncodedSpec> =
        ["rgb", "events"].iter().map(|n| EncodedSpec { name: n.to_string(), map: [256, 6, 6], latent: 50 }).collect();
    let maps: Vec<Tensor<4>> = (0..2)
        .map(|_| Tensor::random([BATCH, 256, 6, 6], Distribution::Normal(0.0, 1.0), device).require_grad())
        .collect();
    let latents: Vec<Tensor<2>> =
        (0..2).map(|_| Tensor::random([BATCH, 50], Distribution::Normal(0.0, 1.0), device).require_grad()).collect();
    for p in plugins_of(PluginKind::Fusion) {
        let cfg: Box<dyn FusionConfig> = toml::from_str(p.example).unwrap();
        let fusion = cfg.build(&encoded, &ctx).unwrap();
        c.bench_function(&format!("fusion {} fwd+bwd, 2 x 256x6x6, batch {BATCH}", p.name), |b| {
            b.iter(|| fusion.fuse(&maps, &latents).powi_scalar(2).mean().backward())
        });
    }
    let spec = ValueSpec { global: 100, locals: vec![("rgb".into(), 50), ("events".into(), 50)], action: 2 };
    let input = ValueInput {
        global: Tensor::random([BATCH, 100], Distribution::Normal(0.0, 1.0), device).require_grad(),
        locals: latents.clone(),
        action: Tensor::random([BATCH, 2], Distribution::Uniform(-1.0, 1.0), device),
    };
    let target = Tensor::<2>::zeros([BATCH, 1], device);
    for p in plugins_of(PluginKind::Value) {
        let cfg: Box<dyn ValueConfig> = toml::from_str(p.example).unwrap();
        let value = cfg.build(&spec, &ctx).unwrap();
        c.bench_function(&format!("value {} fwd+bwd, f^g 100, 2 x 50, batch {BATCH}", p.name), |b| {
            b.iter(|| {
                let out = value.estimate(&input);
                ((out.q1 - target.clone()).powi_scalar(2).mean() + (out.q2 - target.clone()).powi_scalar(2).mean())
                    .backward()
            })
        });
    }
}

criterion_group! {
    name = fusion;
    config = Criterion::default().sample_size(20);
    targets = benches
}
criterion_main!(fusion);
