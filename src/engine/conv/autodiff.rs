//! The convolution as one node of burn's autodiff graph on the flex CPU backend: the forward and
//! the backward step both call the CPU kernels, [`super::direct`] for the passes it serves and
//! [`super::kernels`] (im2col + gemm) for the rest.

use super::direct;
use super::kernels::{self, ConvShape};
use crate::engine::flex::{TrackedTensor, contiguous, flex_tensor, values};
use burn::backend::Flex;
use burn::backend::TensorMetadata;
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::NoCheckpointing;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::flex::FlexTensor;

/// The forward pass on flex tensors: `[B, C, H, W]` x `[C_out, C, k, k]` + `[C_out]` ->
/// `[B, C_out, oh, ow]`.
pub fn forward_flex(x: &FlexTensor, weight: &FlexTensor, bias: &FlexTensor, stride: usize) -> FlexTensor {
    let shape = conv_shape(x, weight, stride);
    let (x, weight, bias) = (contiguous(x), contiguous(weight), contiguous(bias));
    let y = if direct::serves(&shape).forward_and_weight {
        direct::forward(&shape, values(&x), values(&weight), values(&bias))
    } else {
        kernels::forward(&shape, values(&x), values(&weight), values(&bias))
    };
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

/// What the backward step needs: the input and the weight (shared storage, not copies).
#[derive(Clone, Debug)]
pub struct ConvState {
    x: FlexTensor,
    weight: FlexTensor,
    shape: ConvShape,
}

/// The backward step of [`conv2d_tracked`].
#[derive(Debug)]
struct ConvBackward;

impl Backward<Flex, 3> for ConvBackward {
    type State = ConvState;

    fn backward(self, ops: Ops<Self::State, 3>, grads: &mut Gradients, _checkpointer: &mut Checkpointer) {
        let [node_x, node_weight, node_bias] = ops.parents;
        let gy = contiguous(&grads.consume::<Flex>(&ops.node));
        let ConvState { x, weight, shape } = ops.state;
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

/// The convolution as a graph node: forward now, gradients for whichever inputs require them.
pub fn conv2d_tracked(x: TrackedTensor, weight: TrackedTensor, bias: TrackedTensor, stride: usize) -> TrackedTensor {
    let shape = conv_shape(x.primitive(), weight.primitive(), stride);
    let y = forward_flex(x.primitive(), weight.primitive(), bias.primitive(), stride);
    match ConvBackward.prepare::<NoCheckpointing>([x.node(), weight.node(), bias.node()]).compute_bound().stateful() {
        OpsKind::Tracked(prep) => {
            let state = ConvState { x: x.primitive().clone(), weight: weight.primitive().clone(), shape };
            prep.finish(state, y)
        }
        OpsKind::UnTracked(prep) => prep.finish(y),
    }
}
