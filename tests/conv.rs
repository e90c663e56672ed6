//! The encoders' conv layer (`mmrl::engine::conv`) against burn's own `conv2d` on random shapes:
//! the same outputs and the same gradients for the input, the weight and the bias, through
//! burn's autodiff (loss = sum(y * r) with a random r), on the autodiff and the plain CPU device;
//! and the layer's fused `relu(conv(x))` node against burn's `relu` on the layer's own conv, bit
//! for bit (values and the three gradients).

use burn::backend::Flex;
use burn::tensor::activation::relu;
use burn::tensor::module::conv2d as burn_conv2d;
use burn::tensor::ops::ConvOptions;
use burn::tensor::{Device, Tensor, TensorData};
use mmrl::engine::conv::{conv2d, conv2d_relu};
use mmrl::engine::device::cpu;
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[derive(Clone, Debug)]
struct Case {
    batch: usize,
    c_in: usize,
    c_out: usize,
    kernel: usize,
    stride: usize,
    height: usize,
    width: usize,
    seed: u64,
}

fn cases() -> impl Strategy<Value = Case> {
    // Channel counts of whole 8-lane registers and maps of 16+ positions reach the direct kernels.
    let c_in = prop_oneof![1usize..=6, Just(8usize), Just(16)];
    let c_out = prop_oneof![1usize..=8, Just(16usize), Just(24)];
    (1usize..=40, c_in, c_out, 1usize..=5, 1usize..=3, 0usize..=14, 0usize..=14, any::<u64>()).prop_map(
        |(batch, c_in, c_out, kernel, stride, dh, dw, seed)| Case {
            batch,
            c_in,
            c_out,
            kernel,
            stride,
            height: kernel + dh,
            width: kernel + dw,
            seed,
        },
    )
}

fn random<const D: usize>(shape: [usize; D], rng: &mut ChaCha8Rng, device: &Device) -> Tensor<D> {
    let values: Vec<f32> = (0..shape.iter().product()).map(|_| rng.gen_range(-1.0..1.0)).collect();
    Tensor::from_data(TensorData::new(values, shape), device)
}

fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().try_to_vec::<f32>().unwrap()
}

fn assert_close(what: &str, ours: Vec<f32>, burn: Vec<f32>) {
    assert_eq!(ours.len(), burn.len(), "{what}: lengths");
    let scale = burn.iter().fold(1f32, |m, v| m.max(v.abs()));
    for (i, (a, b)) in ours.iter().zip(&burn).enumerate() {
        assert!((a - b).abs() <= 1e-4 * scale, "{what}[{i}]: ours {a}, burn {b} (scale {scale})");
    }
}

impl Case {
    fn out_side(&self, side: usize) -> usize {
        (side - self.kernel) / self.stride + 1
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(40))]

    #[test]
    fn outputs_and_gradients_equal_burns_conv2d(case in cases()) {
        let device = cpu();
        let mut rng = ChaCha8Rng::seed_from_u64(case.seed);
        let x = random([case.batch, case.c_in, case.height, case.width], &mut rng, &device).require_grad();
        let w = random([case.c_out, case.c_in, case.kernel, case.kernel], &mut rng, &device).require_grad();
        let b = random([case.c_out], &mut rng, &device).require_grad();
        let r = random([case.batch, case.c_out, case.out_side(case.height), case.out_side(case.width)], &mut rng, &device);
        let options = ConvOptions::new([case.stride, case.stride], [0, 0], [1, 1], 1);

        let ours = conv2d(x.clone(), w.clone(), b.clone(), case.stride);
        let theirs = burn_conv2d(x.clone(), w.clone(), Some(b.clone()), options);
        prop_assert_eq!(ours.dims(), theirs.dims());
        assert_close("y", values(ours.clone()), values(theirs.clone()));

        let g_ours = (ours * r.clone()).sum().backward();
        let g_theirs = (theirs * r).sum().backward();
        assert_close("dx", values(x.grad(&g_ours).unwrap()), values(x.grad(&g_theirs).unwrap()));
        assert_close("dw", values(w.grad(&g_ours).unwrap()), values(w.grad(&g_theirs).unwrap()));
        assert_close("db", values(b.grad(&g_ours).unwrap()), values(b.grad(&g_theirs).unwrap()));
    }
}

fn bits(v: Vec<f32>) -> Vec<u32> {
    v.into_iter().map(f32::to_bits).collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(40))]

    #[test]
    fn the_fused_relu_is_burns_relu_bit_for_bit(case in cases(), zeros in 0usize..3) {
        let device = cpu();
        let mut rng = ChaCha8Rng::seed_from_u64(case.seed);
        let mut x = random([case.batch, case.c_in, case.height, case.width], &mut rng, &device);
        let w = random([case.c_out, case.c_in, case.kernel, case.kernel], &mut rng, &device).require_grad();
        let mut b = random([case.c_out], &mut rng, &device);
        if zeros > 0 {
            // Outputs of exactly +0 and -0 (a zero input and a zero / negative-zero bias), where a
            // mask that tested `>= 0` or kept the sign of zero would differ.
            x = x.zeros_like();
            b = if zeros == 1 { b.zeros_like() } else { b.zeros_like().neg() };
        }
        let (x, b) = (x.require_grad(), b.require_grad());
        let r = random([case.batch, case.c_out, case.out_side(case.height), case.out_side(case.width)], &mut rng, &device);

        let fused = conv2d_relu(x.clone(), w.clone(), b.clone(), case.stride);
        let separate = relu(conv2d(x.clone(), w.clone(), b.clone(), case.stride));
        prop_assert_eq!(bits(values(fused.clone())), bits(values(separate.clone())));

        let g_fused = (fused * r.clone()).sum().backward();
        let g_separate = (separate * r).sum().backward();
        prop_assert_eq!(bits(values(x.grad(&g_fused).unwrap())), bits(values(x.grad(&g_separate).unwrap())));
        prop_assert_eq!(bits(values(w.grad(&g_fused).unwrap())), bits(values(w.grad(&g_separate).unwrap())));
        prop_assert_eq!(bits(values(b.grad(&g_fused).unwrap())), bits(values(b.grad(&g_separate).unwrap())));
    }
}

#[test]
fn the_fused_relu_passes_nan_and_works_without_autodiff() {
    let device = Device::flex();
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let x = random([3, 2, 8, 8], &mut rng, &device);
    let w = random([4, 2, 3, 3], &mut rng, &device);
    let b = Tensor::<1>::from_data(TensorData::new(vec![0.0f32, f32::NAN, -0.0, 0.5], [4]), &device);
    let fused = values(conv2d_relu(x.clone(), w.clone(), b.clone(), 1));
    let separate = values(relu(conv2d(x, w, b, 1)));
    assert_eq!(bits(fused.clone()), bits(separate));
    assert!(fused.iter().any(|v| v.is_nan()) && fused.iter().all(|v| v.is_nan() || *v >= 0.0));
    assert!(fused.iter().all(|v| v.to_bits() != (-0.0f32).to_bits()), "no negative zero survives");
}

#[test]
fn only_the_inputs_that_require_grad_get_one() {
    let device = cpu();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let obs = random([4, 3, 12, 12], &mut rng, &device); // an observation: no gradient
    let w = random([5, 3, 3, 3], &mut rng, &device).require_grad();
    let b = random([5], &mut rng, &device).require_grad();
    let grads = conv2d(obs.clone(), w.clone(), b.clone(), 2).sum().backward();
    assert!(obs.grad(&grads).is_none());
    let gw = values(w.grad(&grads).expect("weight gradient"));
    assert!(gw.iter().any(|v| *v != 0.0));
    // d sum(y) / d b = the number of output positions, per channel.
    assert_close("db", values(b.grad(&grads).unwrap()), vec![4.0 * 25.0; 5]);
}

#[test]
fn the_plain_cpu_device_gives_burns_values() {
    let device = Device::flex();
    assert!(Tensor::<1>::zeros([1], &device).try_into_primitive::<Flex>().is_ok(), "a plain flex tensor");
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let x = random([6, 2, 9, 7], &mut rng, &device);
    let w = random([3, 2, 3, 3], &mut rng, &device);
    let b = random([3], &mut rng, &device);
    let ours = conv2d(x.clone(), w.clone(), b.clone(), 1);
    let theirs = burn_conv2d(x, w, Some(b), ConvOptions::new([1, 1], [0, 0], [1, 1], 1));
    assert_close("y", values(ours), values(theirs));
}

#[test]
fn the_same_inputs_give_bit_identical_gradients() {
    let device = cpu();
    let run = || {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let x = random([37, 4, 20, 20], &mut rng, &device).require_grad();
        let w = random([8, 4, 3, 3], &mut rng, &device).require_grad();
        let b = random([8], &mut rng, &device).require_grad();
        let g = conv2d(x.clone(), w.clone(), b, 2).powf_scalar(2.0).sum().backward();
        (values(x.grad(&g).unwrap()), values(w.grad(&g).unwrap()))
    };
    assert_eq!(run(), run());
}
