//! mmrl's GELU node (`mmrl::engine::gelu`) against burn's `gelu` on random tensors: the same
//! values and the same input gradient through burn's autodiff, on the autodiff and the plain
//! CPU device.

use burn::tensor::activation::gelu as burn_gelu;
use burn::tensor::{Device, Tensor, TensorData};
use mmrl::engine::device::cpu;
use mmrl::engine::gelu::gelu;
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random(shape: [usize; 3], scale: f32, seed: u64, device: &Device) -> Tensor<3> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let values: Vec<f32> = (0..shape.iter().product()).map(|_| rng.gen_range(-scale..scale)).collect();
    Tensor::from_data(TensorData::new(values, shape), device)
}

fn values(t: Tensor<3>) -> Vec<f32> {
    t.into_data().try_to_vec::<f32>().unwrap()
}

fn assert_close(what: &str, ours: Vec<f32>, burn: Vec<f32>) {
    for (i, (a, b)) in ours.iter().zip(&burn).enumerate() {
        assert!((a - b).abs() <= 2e-6 * (1.0 + b.abs()), "{what}[{i}]: ours {a}, burn {b}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(20))]

    #[test]
    fn values_and_gradients_equal_burns_gelu(
        a in 1usize..5, b in 1usize..40, c in 1usize..70, scale in 0.1f32..12.0, seed in any::<u64>()
    ) {
        let device = cpu();
        let x = random([a, b, c], scale, seed, &device).require_grad();
        let r = random([a, b, c], 1.0, seed ^ 1, &device);
        let ours = gelu(x.clone());
        let theirs = burn_gelu(x.clone());
        assert_close("y", values(ours.clone()), values(theirs.clone()));
        let g_ours = (ours * r.clone()).sum().backward();
        let g_theirs = (theirs * r).sum().backward();
        assert_close("dx", values(x.grad(&g_ours).unwrap()), values(x.grad(&g_theirs).unwrap()));
    }
}

#[test]
fn the_plain_cpu_device_gives_burns_values() {
    let device = Device::flex();
    let x = random([2, 3, 50], 6.0, 9, &device);
    assert_close("y", values(gelu(x.clone())), values(burn_gelu(x)));
}
