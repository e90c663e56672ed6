//! GELU in its erf form, `x * Phi(x) = x / 2 * (1 + erf(x / sqrt 2))`, as one autodiff node on
//! burn flex: the forward pass and the derivative `Phi(x) + x * phi(x)` are one branch-free
//! loop each (the compiler vectorises them), with erf from Abramowitz & Stegun 7.1.26
//! (|error| < 1.5e-7 in exact arithmetic, < 5e-7 evaluated in f32: GELU's relative error is
//! then a few f32 ulps) and a Cephes-style exp (relative error < 3e-7). burn flex's own gelu calls libm's scalar `erff` per element (~7 % of a Transfuser
//! fusion step in a profile). On other backends or dtypes this calls burn's `gelu`.

use super::flex::{all_f32, contiguous, values};
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::NoCheckpointing;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::flex::FlexTensor;
use burn::backend::{Autodiff, Flex, TensorMetadata};
use burn::tensor::{Tensor, TensorData, activation};
use rayon::prelude::*;

/// Elements per rayon task.
const CHUNK: usize = 1 << 14;

/// `e^x` for `x <= 0` (0 below -87): Cephes' expf polynomial after `x = n ln 2 + r`.
#[inline]
fn exp_nonpositive(x: f32) -> f32 {
    let x = x.max(-87.0);
    // Round to nearest by adding and subtracting 1.5 * 2^23 (no libm call, so the loop vectorises).
    let n = (x * std::f32::consts::LOG2_E + 12_582_912.0) - 12_582_912.0;
    let r = x - n * 0.693_359_4 + n * 2.121_944_4e-4;
    let p = ((((1.987_569_1e-4 * r + 1.398_199_9e-3) * r + 8.333_452e-3) * r + 4.166_579_6e-2) * r + 1.666_666_5e-1)
        * r
        + 0.5;
    let e = p * r * r + r + 1.0;
    e * f32::from_bits(((n as i32 + 127) as u32) << 23)
}

/// erf(x), Abramowitz & Stegun 7.1.26.
#[inline]
fn erf(x: f32) -> f32 {
    let a = x.abs();
    let t = 1.0 / (1.0 + 0.327_591_1 * a);
    let poly = t * (0.254_829_6 + t * (-0.284_496_72 + t * (1.421_413_8 + t * (-1.453_152 + t * 1.061_405_4))));
    (1.0 - poly * exp_nonpositive(-a * a)).copysign(x)
}

/// Phi(x), the standard normal CDF.
#[inline]
fn phi_cdf(x: f32) -> f32 {
    0.5 * (1.0 + erf(x * std::f32::consts::FRAC_1_SQRT_2))
}

/// `x * Phi(x)` element-wise.
pub fn forward(x: &[f32]) -> Vec<f32> {
    let mut y = vec![0f32; x.len()];
    y.par_chunks_mut(CHUNK).zip(x.par_chunks(CHUNK)).for_each(|(y, x)| {
        for (y, &x) in y.iter_mut().zip(x) {
            *y = x * phi_cdf(x);
        }
    });
    y
}

/// `g * (Phi(x) + x * phi(x))` element-wise: the input gradient from the output gradient `g`.
pub fn backward(x: &[f32], g: &[f32]) -> Vec<f32> {
    assert_eq!(x.len(), g.len(), "gelu: input and gradient lengths differ");
    let inv_sqrt_2pi = 0.5 * std::f32::consts::FRAC_2_SQRT_PI * std::f32::consts::FRAC_1_SQRT_2;
    let mut out = vec![0f32; x.len()];
    out.par_chunks_mut(CHUNK).zip(x.par_chunks(CHUNK).zip(g.par_chunks(CHUNK))).for_each(|(o, (x, g))| {
        for ((o, &x), &g) in o.iter_mut().zip(x).zip(g) {
            *o = g * (phi_cdf(x) + x * inv_sqrt_2pi * exp_nonpositive(-0.5 * x * x));
        }
    });
    out
}

fn forward_flex(x: &FlexTensor) -> FlexTensor {
    let shape = x.shape();
    let x = contiguous(x);
    let y = forward(values(&x));
    FlexTensor::from_data(TensorData::new(y, shape))
}

#[derive(Debug)]
struct GeluBackward;

impl Backward<Flex, 1> for GeluBackward {
    type State = FlexTensor;

    fn backward(self, ops: Ops<Self::State, 1>, grads: &mut Gradients, _checkpointer: &mut Checkpointer) {
        let [node_x] = ops.parents;
        let g = contiguous(&grads.consume::<Flex>(&ops.node));
        if let Some(node) = node_x {
            let x = contiguous(&ops.state);
            let shape = x.shape();
            let gx = backward(values(&x), values(&g));
            grads.register::<Flex>(node.id, FlexTensor::from_data(TensorData::new(gx, shape)));
        }
    }
}

/// GELU (erf form) of `x`, any shape.
pub fn gelu<const D: usize>(x: Tensor<D>) -> Tensor<D> {
    if super::kernel_choice::burn_ops_forced() {
        return activation::gelu(x);
    }
    if let Ok(xt) = x.clone().try_into_primitive::<Autodiff<Flex>>()
        && all_f32(&[xt.primitive()])
    {
        let y = forward_flex(xt.primitive());
        let out = match GeluBackward.prepare::<NoCheckpointing>([xt.node()]).compute_bound().stateful() {
            OpsKind::Tracked(prep) => prep.finish(xt.primitive().clone(), y),
            OpsKind::UnTracked(prep) => prep.finish(y),
        };
        return Tensor::from_primitive::<Autodiff<Flex>>(out);
    }
    if let Ok(xt) = x.clone().try_into_primitive::<Flex>()
        && all_f32(&[&xt])
    {
        return Tensor::from_primitive::<Flex>(forward_flex(&xt));
    }
    activation::gelu(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// erf by its Taylor series (converges fast for |x| <= 3), in f64.
    fn erf_series(x: f64) -> f64 {
        let (mut term, mut sum) = (x, x);
        for n in 1..200 {
            term *= -x * x / n as f64;
            sum += term / (2 * n + 1) as f64;
        }
        sum * 2.0 / std::f64::consts::PI.sqrt()
    }

    #[test]
    fn erf_and_exp_are_accurate() {
        for i in -300..=300 {
            let x = i as f32 / 100.0;
            let want = erf_series(x as f64) as f32;
            assert!((erf(x) - want).abs() < 5e-7, "erf({x}) = {} vs {want}", erf(x));
        }
        for i in 0..=870 {
            let x = -(i as f32) / 10.0;
            let want = (x as f64).exp();
            let got = exp_nonpositive(x) as f64;
            assert!((got - want).abs() <= 3e-7 * want + 1e-38, "exp({x}) = {got} vs {want}");
        }
        assert_eq!(erf(10.0), 1.0);
        assert_eq!(erf(-10.0), -1.0);
    }

    #[test]
    fn derivative_matches_central_differences() {
        let xs: Vec<f32> = (-60..=60).map(|i| i as f32 / 10.0).collect();
        let g = backward(&xs, &vec![1.0; xs.len()]);
        for (&x, &d) in xs.iter().zip(&g) {
            let h = 1e-3f64;
            let f = |v: f64| v * 0.5 * (1.0 + erf_series(v / std::f64::consts::SQRT_2));
            let want = (f(x as f64 + h) - f(x as f64 - h)) / (2.0 * h);
            assert!((d as f64 - want).abs() < 1e-5, "gelu'({x}) = {d} vs {want}");
        }
    }
}
