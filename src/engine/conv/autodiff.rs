//! The convolution as one node of burn's autodiff graph on the flex CPU backend: the forward and
//! the backward step both call the CPU kernels, [`super::direct`] for the passes it serves and
//! [`super::kernels`] (im2col + gemm) for the rest. With [`Activation::Relu`] the node also
//! applies burn's ReLU to its fresh output in place and masks the incoming gradient by the same
//! test, so the encoders' `relu(conv(x))` is one node, one output buffer and no serial pass of
//! burn's element-wise ops, with burn's values.

use super::direct;
use super::kernels::{self, ConvShape};
use crate::engine::flex::{TrackedTensor, contiguous, flex_tensor, values, writable};
use burn::backend::Flex;
use burn::backend::TensorMetadata;
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::NoCheckpointing;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::flex::FlexTensor;
use rayon::prelude::*;

/// What follows the convolution inside its node.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Activation {
    /// Nothing: the node's output is `conv(x) + bias`.
    None,
    /// burn flex's ReLU: `v` where `v > 0` or `v` is NaN, else `+0.0`; its gradient passes where
    /// the same test holds on the output (burn tests the input, which agrees everywhere).
    Relu,
}

/// Values per rayon task of the ReLU passes.
const CHUNK: usize = 1 << 14;

/// burn flex's ReLU test (`relu` and `relu_backward` in its `activation.rs`).
#[inline(always)]
fn passes(v: f32) -> bool {
    v.is_nan() || v > 0.0
}

/// `y = relu(y)` in place, in parallel. Every value is written (a select, not a branch), so the
/// loop vectorises and the signs' pattern costs no mispredicted branches.
fn relu_in_place(y: &mut [f32]) {
    y.par_chunks_mut(CHUNK).for_each(|chunk| {
        for v in chunk {
            *v = if passes(*v) { *v } else { 0.0 };
        }
    });
}

/// `gy` masked by the ReLU's output `y`: `gy` where `y` passes, else `+0.0` (in `gy`'s buffer
/// where the gradient holds it alone).
fn relu_gradient(gy: FlexTensor, y: &FlexTensor) -> FlexTensor {
    let mut gy = writable(gy);
    let y = values(y);
    gy.storage_mut::<f32>()[..y.len()].par_chunks_mut(CHUNK).zip(y.par_chunks(CHUNK)).for_each(|(g, y)| {
        for (g, y) in g.iter_mut().zip(y) {
            *g = if passes(*y) { *g } else { 0.0 };
        }
    });
    gy
}

/// The forward pass on flex tensors, then `activation`: `[B, C, H, W]` x `[C_out, C, k, k]` +
/// `[C_out]` -> `[B, C_out, oh, ow]`.
pub fn forward_flex(
    x: &FlexTensor,
    weight: &FlexTensor,
    bias: &FlexTensor,
    stride: usize,
    activation: Activation,
) -> FlexTensor {
    let shape = conv_shape(x, weight, stride);
    let (x, weight, bias) = (contiguous(x), contiguous(weight), contiguous(bias));
    let mut y = if direct::serves(&shape).forward_and_weight {
        direct::forward(&shape, values(&x), values(&weight), values(&bias))
    } else {
        kernels::forward(&shape, values(&x), values(&weight), values(&bias))
    };
    if activation == Activation::Relu {
        relu_in_place(&mut y);
    }
    flex_tensor(y, [shape.batch, shape.c_out, shape.out_h, shape.out_w])
}

fn conv_shape(x: &FlexTensor, weight: &FlexTensor, stride: usize) -> ConvShape {
    let dims = |t: &FlexTensor| -> [usize; 4] {
        let shape = t.shape();
        assert_eq!(shape.num_dims(), 4, "conv2d takes rank-4 input and weight");
        shape.dims::<4>()
    };
    ConvShape::new(dims(x), dims(weight), stride)
}

/// What the backward step needs: the input and the weight, and the output after a ReLU
/// (shared storage, not copies).
#[derive(Clone, Debug)]
pub struct ConvState {
    x: FlexTensor,
    weight: FlexTensor,
    relu_output: Option<FlexTensor>,
    shape: ConvShape,
}

/// The backward step of [`conv2d_tracked`].
#[derive(Debug)]
struct ConvBackward;

impl Backward<Flex, 3> for ConvBackward {
    type State = ConvState;

    fn backward(self, ops: Ops<Self::State, 3>, grads: &mut Gradients, _checkpointer: &mut Checkpointer) {
        let [node_x, node_weight, node_bias] = ops.parents;
        let ConvState { x, weight, relu_output, shape } = ops.state;
        // The consumed gradient is dropped at the end of this statement, so a contiguous one is
        // held here alone and the ReLU mask can write it in place.
        let gy = contiguous(&grads.consume::<Flex>(&ops.node));
        let gy = match &relu_output {
            Some(y) => relu_gradient(gy, y),
            None => gy,
        };
        let served = direct::serves(&shape);
        if let Some(node) = node_x {
            let weight = contiguous(&weight);
            let gx = if served.input {
                direct::backward_input(&shape, values(&weight), values(&gy))
            } else {
                kernels::backward_input(&shape, values(&weight), values(&gy))
            };
            grads.register::<Flex>(node.id, flex_tensor(gx, [shape.batch, shape.c_in, shape.height, shape.width]));
        }
        if node_weight.is_some() || node_bias.is_some() {
            let x = contiguous(&x);
            let (gw, gb) = if served.forward_and_weight {
                direct::backward_params(&shape, values(&x), values(&gy))
            } else {
                kernels::backward_params(&shape, values(&x), values(&gy))
            };
            if let Some(node) = node_weight {
                grads.register::<Flex>(node.id, flex_tensor(gw, [shape.c_out, shape.c_in, shape.kernel, shape.kernel]));
            }
            if let Some(node) = node_bias {
                grads.register::<Flex>(node.id, flex_tensor(gb, [shape.c_out]));
            }
        }
    }
}

/// The convolution (then `activation`) as a graph node: forward now, gradients for whichever
/// inputs require them. Shapes as [`forward_flex`].
pub fn conv2d_tracked(
    x: TrackedTensor,
    weight: TrackedTensor,
    bias: TrackedTensor,
    stride: usize,
    activation: Activation,
) -> TrackedTensor {
    let shape = conv_shape(x.primitive(), weight.primitive(), stride);
    let y = forward_flex(x.primitive(), weight.primitive(), bias.primitive(), stride, activation);
    match ConvBackward.prepare::<NoCheckpointing>([x.node(), weight.node(), bias.node()]).compute_bound().stateful() {
        OpsKind::Tracked(prep) => {
            let relu_output = (activation == Activation::Relu).then(|| y.clone());
            let state = ConvState { x: x.primitive().clone(), weight: weight.primitive().clone(), relu_output, shape };
            prep.finish(state, y)
        }
        OpsKind::UnTracked(prep) => prep.finish(y),
    }
}
