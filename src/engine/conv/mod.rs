//! The encoders' convolution layer.
//!
//! On the CPU (burn's flex backend, with or without autodiff) the forward pass and both gradients
//! are direct AVX2 kernels ([`direct`]) where they serve the shape (the encoders' small maps) and
//! im2col + gemm ([`kernels`], its buffers reused per thread by [`scratch`]) otherwise, their
//! output buffers zero-filled on every thread ([`zeroed`]), one
//! autodiff node per layer ([`autodiff`]). burn flex's own conv2d computes the weight gradient as
//! a convolution whose kernel is the whole output map and the input gradient as a transposed
//! convolution; on conv4's layers at 128 px these ran at 10-30 GFLOP/s here, the gemm route at
//! several times that (docs/guides/speed.md). On any other
//! backend (wgpu, CUDA) or dtype, and under [`crate::engine::kernel_choice::with_burn_ops`], the
//! layer calls burn's `conv2d`, so results there are burn's.

pub mod autodiff;
pub mod direct;
pub mod kernels;
pub mod scratch;
pub mod zeroed;

use crate::engine::flex::{TrackedTensor, all_f32};
use crate::engine::kernel_choice::burn_ops_forced;
use autodiff::{Activation, conv2d_tracked, forward_flex};
use burn::backend::flex::FlexTensor;
use burn::backend::{Autodiff, Flex};
use burn::module::{Module, Param};
use burn::tensor::activation::relu;
use burn::tensor::module::conv2d as burn_conv2d;
use burn::tensor::ops::ConvOptions;
use burn::tensor::{Device, Tensor};

/// An unpadded, strided 2-D convolution with bias: the parameters `weight` `[C_out, C, k, k]`
/// and `bias` `[C_out]` (the same names as burn's `Conv2d`, so checkpoints match).
#[derive(Module, Debug)]
pub struct Conv2dLayer {
    /// Kernel `[C_out, C, k, k]`.
    pub weight: Param<Tensor<4>>,
    /// Bias `[C_out]`.
    pub bias: Param<Tensor<1>>,
    #[module(skip)]
    stride: usize,
}

impl Conv2dLayer {
    /// A layer from its parameters.
    pub fn new(weight: Param<Tensor<4>>, bias: Param<Tensor<1>>, stride: usize) -> Self {
        assert!(stride > 0, "conv2d: stride must be positive");
        Self { weight, bias, stride }
    }

    /// The stride.
    pub fn stride(&self) -> usize {
        self.stride
    }

    /// `[B, C, H, W] -> [B, C_out, (H - k) / stride + 1, (W - k) / stride + 1]`.
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        conv2d(x, self.weight.val(), self.bias.val(), self.stride)
    }

    /// `relu(conv(x) + bias)`, the encoders' layer: on the CPU one graph node whose ReLU runs in
    /// place on the fresh output and masks the gradient (burn's ReLU values, no separate pass or
    /// buffer); elsewhere `relu(self.forward(x))` itself.
    /// `[B, C, H, W] -> [B, C_out, (H - k) / stride + 1, (W - k) / stride + 1]`.
    pub fn forward_relu(&self, x: Tensor<4>) -> Tensor<4> {
        conv2d_then(x, self.weight.val(), self.bias.val(), self.stride, Activation::Relu)
    }

    /// The device the parameters live on.
    pub fn device(&self) -> Device {
        self.weight.val().device()
    }
}

/// `conv(x, weight) + bias`, unpadded: `[B, C, H, W]` x `[C_out, C, k, k]` + `[C_out]` ->
/// `[B, C_out, oh, ow]`.
pub fn conv2d(x: Tensor<4>, weight: Tensor<4>, bias: Tensor<1>, stride: usize) -> Tensor<4> {
    conv2d_then(x, weight, bias, stride, Activation::None)
}

/// `relu(conv(x, weight) + bias)`, shapes as [`conv2d`]: one node on the CPU
/// ([`Conv2dLayer::forward_relu`]).
pub fn conv2d_relu(x: Tensor<4>, weight: Tensor<4>, bias: Tensor<1>, stride: usize) -> Tensor<4> {
    conv2d_then(x, weight, bias, stride, Activation::Relu)
}

/// The convolution, then `activation`, on this backend's path: the layer's kernels on flex
/// `f32` (with or without autodiff), burn's `conv2d` (and `relu`) elsewhere.
fn conv2d_then(x: Tensor<4>, weight: Tensor<4>, bias: Tensor<1>, stride: usize, activation: Activation) -> Tensor<4> {
    let burns = |x: Tensor<4>, weight: Tensor<4>, bias: Tensor<1>| {
        let y = burn_conv2d(x, weight, Some(bias), ConvOptions::new([stride, stride], [0, 0], [1, 1], 1));
        if activation == Activation::Relu { relu(y) } else { y }
    };
    if burn_ops_forced() {
        return burns(x, weight, bias);
    }
    if let (Ok(xt), Ok(wt), Ok(bt)) = (
        x.clone().try_into_primitive::<Autodiff<Flex>>(),
        weight.clone().try_into_primitive::<Autodiff<Flex>>(),
        bias.clone().try_into_primitive::<Autodiff<Flex>>(),
    ) && all_f32(&[xt.primitive(), wt.primitive(), bt.primitive()])
    {
        let y: TrackedTensor = conv2d_tracked(xt, wt, bt, stride, activation);
        return Tensor::from_primitive::<Autodiff<Flex>>(y);
    }
    if let (Ok(xt), Ok(wt), Ok(bt)) = (
        x.clone().try_into_primitive::<Flex>(),
        weight.clone().try_into_primitive::<Flex>(),
        bias.clone().try_into_primitive::<Flex>(),
    ) && all_f32(&[&xt, &wt, &bt])
    {
        let y: FlexTensor = forward_flex(&xt, &wt, &bt, stride, activation);
        return Tensor::from_primitive::<Flex>(y);
    }
    burns(x, weight, bias)
}
