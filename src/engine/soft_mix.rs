//! [`soft_mix`]: a target network's soft update `target * (1 - tau) + online * tau` for one
//! parameter, in one pass on the CPU.
//!
//! burn's ops take three passes (two scalings, one sum) and allocate the scaled online copy. On
//! flex `f32` tensors this does the same two products and one sum per element, with the same
//! `f32` factors (`(1 - tau) as f32`, `tau as f32`: burn converts each `f64` scalar to the tensor's
//! type), so the result is the same bits; it writes into the target's buffer where no one else
//! holds it (else into a copy). Elsewhere (a GPU backend, [`with_burn_ops`](super::kernel_choice::with_burn_ops))
//! it is burn's expression itself.

use super::flex::{all_f32, writable};
use super::kernel_choice::burn_ops_forced;
use burn::backend::Flex;
use burn::backend::flex::FlexTensor;
use burn::tensor::Tensor;

/// `target * (1 - tau) + online * tau`, on the inner (non-autodiff) backend: `target` of any
/// shape, `online` its values flattened (`[n]`, same order). Returns a tensor of `target`'s shape.
pub fn soft_mix<const D: usize>(target: Tensor<D>, online: Tensor<1>, tau: f64) -> Tensor<D> {
    let shape = target.shape();
    assert_eq!(shape.num_elements(), online.shape().num_elements(), "online and target sizes");
    if !burn_ops_forced()
        && let (Ok(t), Ok(o)) =
            (target.clone().try_into_primitive::<Flex>(), online.clone().try_into_primitive::<Flex>())
        && all_f32(&[&t, &o])
        && [&t, &o].iter().all(|x| x.as_slice::<f32>().is_some())
    {
        drop((target, online));
        return Tensor::from_primitive::<Flex>(mix_flex(t, &o, tau));
    }
    target.mul_scalar(1.0 - tau) + online.reshape(shape).mul_scalar(tau)
}

/// The one pass on flex buffers (both contiguous `f32`), into `target`'s buffer (a copy of it
/// where it is shared: [`writable`]).
fn mix_flex(target: FlexTensor, online: &FlexTensor, tau: f64) -> FlexTensor {
    let (keep, take) = ((1.0 - tau) as f32, tau as f32);
    let o = online.as_slice::<f32>().expect("contiguous f32");
    let mut target = writable(target);
    for (t, &o) in target.storage_mut::<f32>()[..o.len()].iter_mut().zip(o) {
        *t = *t * keep + o * take;
    }
    target
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::kernel_choice::with_burn_ops;
    use burn::tensor::{Device, Distribution};

    fn bits<const D: usize>(t: Tensor<D>) -> Vec<u32> {
        t.into_data().try_to_vec::<f32>().unwrap().into_iter().map(f32::to_bits).collect()
    }

    #[test]
    fn one_pass_gives_burns_bits_in_place_and_when_shared() {
        let device = Device::default();
        for tau in [0.01, 0.005, 0.05, 1.0 / 3.0] {
            let target = Tensor::<2>::random([37, 11], Distribution::Normal(0.0, 1.0), &device);
            let online = Tensor::<2>::random([37, 11], Distribution::Normal(0.0, 1.0), &device).reshape([37 * 11]);
            let burn = with_burn_ops(|| soft_mix(target.clone(), online.clone(), tau));
            let kept = target.clone();
            let shared = soft_mix(target.clone(), online.clone(), tau);
            assert_eq!(bits(shared), bits(burn.clone()), "tau {tau}, target shared");
            assert_eq!(bits(kept.clone()), bits(target.clone()), "the shared target is unchanged");
            drop(kept);
            let in_place = soft_mix(target, online, tau);
            assert_eq!(bits(in_place), bits(burn), "tau {tau}, target unique");
        }
    }

    #[test]
    fn a_strided_target_takes_burns_expression_with_the_same_values() {
        let device = Device::default();
        let target = Tensor::<2>::random([6, 9], Distribution::Normal(0.0, 1.0), &device).transpose();
        let online = Tensor::<1>::random([54], Distribution::Normal(0.0, 1.0), &device);
        let ours = soft_mix(target.clone(), online.clone(), 0.01);
        let burn = target.mul_scalar(1.0 - 0.01) + online.reshape([9, 6]).mul_scalar(0.01);
        assert_eq!(bits(ours), bits(burn));
    }
}
