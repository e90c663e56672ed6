//! One training step (forward + backward + Adam) of each pixel encoder with a GVE critic on top,
//! the unit the SAC update is made of. `sac-ae` at 32 x 9 x 84 x 84 is the configuration of the
//! reference point in `performance.md` (PyTorch CPU 55-58 ms, burn flex 239 ms there).

use burn::tensor::{Distribution, Tensor};
use criterion::{Criterion, criterion_group, criterion_main};
use mmrl::plugin::{BuildContext, EncoderConfig, FrameStorage, ModalitySpec, ValueConfig, ValueInput, ValueSpec};
use mmrl::plugins::encoder::{conv4::Conv4Config, sac_ae::SacAeConfig};
use mmrl::plugins::value::gve::GveConfig;

fn image(side: usize) -> ModalitySpec {
    mmrl::plugins::modality::image::spec("rgb", "rgb", 3, (side, side, 3), FrameStorage::U8)
}

fn bench_encoder(c: &mut Criterion, label: &str, cfg: &dyn EncoderConfig, side: usize, batch: usize) {
    let ctx = BuildContext::cpu(0);
    let m = image(side);
    let mut enc = cfg.build(&m, &ctx).unwrap();
    let spec = enc.spec().clone();
    let vspec = ValueSpec { global: spec.latent, locals: vec![("rgb".into(), spec.latent)], action: 2 };
    let mut value = GveConfig::default().build(&vspec, &ctx).unwrap();
    let obs = Tensor::<4>::random([batch, 9, side, side], Distribution::Uniform(0.0, 1.0), &ctx.device);
    let action = Tensor::<2>::random([batch, 2], Distribution::Uniform(-1.0, 1.0), &ctx.device);
    let target = Tensor::<2>::zeros([batch, 1], &ctx.device);
    c.bench_function(label, |b| {
        b.iter(|| {
            let z = enc.project(enc.features(obs.clone()));
            let out = value.estimate(&ValueInput { global: z.clone(), locals: vec![z], action: action.clone() });
            let loss =
                (out.q1 - target.clone()).powi_scalar(2).mean() + (out.q2 - target.clone()).powi_scalar(2).mean();
            let mut grads = loss.backward();
            enc.step(&mut grads, 1e-3);
            value.step(&mut grads, 1e-3);
        })
    });
}

fn encoders(c: &mut Criterion) {
    bench_encoder(
        c,
        "sac-ae + gve step, 32 x 9 x 84 x 84",
        &SacAeConfig { filters: 32, latent: 50, tanh: true },
        84,
        32,
    );
    bench_encoder(c, "conv4 + gve step, 32 x 9 x 64 x 64", &Conv4Config::default(), 64, 32);
    bench_encoder(c, "conv4 + gve step, 32 x 9 x 128 x 128", &Conv4Config::default(), 128, 32);
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = encoders
}
criterion_main!(benches);
