//! `[sac.augment]`: random shift keeps a sample's image modalities aligned, leaves vectors
//! alone, draws separate offsets for observations and next observations, is the identity with
//! a zero pad or when off, stays out of resolved configs by default, and trains end to end.

use mmrl::config::parse_study;
use mmrl::plugin::{FrameShape, FrameStorage, ModalitySpec};
use mmrl::replay::augment::augment;
use mmrl::replay::{AugmentConfig, AugmentKind, Batch};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::Path;

mod common;
use common::tiny_pixels;

fn image(name: &str, channels: usize) -> ModalitySpec {
    ModalitySpec {
        name: name.into(),
        kind: "rgb".into(),
        frame: FrameShape::Image { channels, height: 8, width: 8 },
        stack: 1,
        storage: FrameStorage::U8,
        options: Default::default(),
    }
}

/// A batch of 4 samples: two image modalities (3 and 1 channels) whose every channel holds the
/// same per-sample pattern, and a 2-value vector.
fn batch() -> (Vec<ModalitySpec>, Batch) {
    let mut vector = image("state", 0);
    vector.kind = "state".into();
    vector.frame = FrameShape::Vector { dim: 2 };
    let specs = vec![image("rgb", 3), image("depth", 1), vector];
    let pattern = |i: usize| (0..64).map(move |p| (p * 7 + i * 13) as f32);
    let planes = |i: usize, c: usize| (0..c).flat_map(move |_| pattern(i));
    let stacks = || {
        vec![
            (0..4).flat_map(|i| planes(i, 3)).collect::<Vec<f32>>(),
            (0..4).flat_map(|i| planes(i, 1)).collect(),
            (0..8).map(|v| v as f32).collect(),
        ]
    };
    let b = Batch {
        size: 4,
        obs: stacks(),
        next_obs: stacks(),
        actions: vec![0.0; 8],
        rewards: vec![0.0; 4],
        not_terminated: vec![1.0; 4],
        truncated: vec![0.0; 4],
    };
    (specs, b)
}

#[test]
fn random_shift_keeps_modalities_aligned_and_vectors_untouched() {
    let (specs, original) = batch();
    let mut b = original.clone();
    let cfg = AugmentConfig { kind: AugmentKind::RandomShift, pad: 2 };
    augment(&mut b, &specs, &cfg, &mut ChaCha8Rng::seed_from_u64(9));
    for stacks in [&b.obs, &b.next_obs] {
        for i in 0..4 {
            let depth = &stacks[1][i * 64..(i + 1) * 64];
            for k in 0..3 {
                assert_eq!(&stacks[0][(i * 3 + k) * 64..(i * 3 + k + 1) * 64], depth, "sample {i} channel {k}");
            }
        }
        assert_eq!(stacks[2], original.obs[2], "the vector modality is untouched");
    }
    assert_ne!(b.obs[0], original.obs[0], "something moved");
    assert_ne!(b.obs[0], b.next_obs[0], "observations and next observations draw their own offsets");
    // The same generator state gives the same batch.
    let mut again = original.clone();
    augment(&mut again, &specs, &cfg, &mut ChaCha8Rng::seed_from_u64(9));
    assert_eq!(again.obs, b.obs);
    // A zero pad, and `none`, leave the batch as it was.
    for cfg in [AugmentConfig { kind: AugmentKind::RandomShift, pad: 0 }, AugmentConfig::default()] {
        let mut same = original.clone();
        augment(&mut same, &specs, &cfg, &mut ChaCha8Rng::seed_from_u64(9));
        assert_eq!((same.obs, same.next_obs), (original.obs.clone(), original.next_obs.clone()));
    }
}

#[test]
fn augment_is_configured_from_toml_and_absent_from_default_configs() {
    let study = |extra_sac: &str| tiny_pixels("kind = \"concat\"", "kind = \"gve\"\nhidden = [16]", extra_sac);
    let plain = parse_study(Path::new("a.toml"), &study("")).unwrap();
    assert!(!plain.variants[0].to_toml().contains("augment"), "default configs keep their hash");
    let shifted = parse_study(Path::new("a.toml"), &study("augment = { kind = \"random-shift\", pad = 2 }")).unwrap();
    assert_eq!(shifted.variants[0].config.sac.augment, AugmentConfig { kind: AugmentKind::RandomShift, pad: 2 });
    assert!(shifted.variants[0].to_toml().contains("random-shift"));
    let err = parse_study(Path::new("a.toml"), &study("augment = { kind = \"random-shift\", pad = 40 }"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("augment.pad") && err.contains("at most 16"), "{err}");
    let err = parse_study(Path::new("a.toml"), &study("augment = { kind = \"mixup\" }")).unwrap_err().to_string();
    assert!(err.contains("random-shift"), "{err}");
    // It trains end to end.
    let dir = tempfile::tempdir().unwrap();
    let summary = mmrl::experiment::train(
        &shifted,
        &shifted.variants[0],
        "default",
        0,
        &mmrl::experiment::TrainOptions::quiet(dir.path()),
    )
    .unwrap();
    assert!(summary.final_eval.mean_return.is_finite() && summary.updates > 0);
}
