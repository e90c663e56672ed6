//! `mmrl::engine::fused_adam::FusedAdam` against burn's own Adam on random tensors: the same
//! parameters and moments, bit for bit, over several steps with random settings, learning rates,
//! shapes and gradient magnitudes.

use burn::optim::{AdamConfig, Optimizer};
use burn::tensor::{Device, Tensor, TensorData};
use mmrl::engine::fused_adam::FusedAdam;
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random(shape: [usize; 2], scale: f32, rng: &mut ChaCha8Rng) -> Tensor<2> {
    let values: Vec<f32> =
        (0..shape[0] * shape[1]).map(|i| if i % 17 == 3 { 0.0 } else { rng.gen_range(-scale..scale) }).collect();
    // The plain flex device: what the optimiser sees (`ModuleOptimizer` steps the inner tensors).
    Tensor::from_data(TensorData::new(values, shape), &Device::flex())
}

fn bits(t: &Tensor<2>) -> Vec<u32> {
    t.to_data().try_to_vec::<f32>().unwrap().into_iter().map(f32::to_bits).collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(40))]

    #[test]
    fn every_step_equals_burns_adam_bit_for_bit(
        rows in 1usize..9, cols in 1usize..90, steps in 1usize..6,
        beta_1 in 0.5f32..0.99, beta_2 in 0.9f32..0.9999, epsilon in 1e-10f32..1e-4,
        scale in 1e-6f32..1e3, seed in any::<u64>()
    ) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let fused = FusedAdam::new(beta_1, beta_2, epsilon);
        let burn = AdamConfig::new().with_beta_1(beta_1).with_beta_2(beta_2).with_epsilon(epsilon).build();
        let start = random([rows, cols], 1.0, &mut rng);
        let (mut p_fused, mut p_burn) = (start.clone(), start);
        let (mut s_fused, mut s_burn) = (None, None);
        for step in 0..steps {
            let grad = random([rows, cols], scale, &mut rng);
            let lr = rng.gen_range(1e-5..1e-1);
            (p_fused, s_fused) = fused.step(lr, p_fused, grad.clone(), s_fused);
            (p_burn, s_burn) = burn.step(lr, p_burn, grad, s_burn);
            prop_assert_eq!(bits(&p_fused), bits(&p_burn), "parameters after step {}", step);
            let (a, b) = (&s_fused.as_ref().unwrap().momentum, &s_burn.as_ref().unwrap().momentum);
            prop_assert_eq!(a.time, b.time);
            prop_assert_eq!(bits(&a.moment_1), bits(&b.moment_1), "first moment after step {}", step);
            prop_assert_eq!(bits(&a.moment_2), bits(&b.moment_2), "second moment after step {}", step);
        }
    }
}
