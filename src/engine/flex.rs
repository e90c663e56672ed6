//! Helpers for kernels that work on burn flex's CPU tensors directly (the conv layer, GELU):
//! contiguous `f32` views in, owned tensors out.

use burn::backend::flex::FlexTensor;
use burn::backend::tensor::FloatTensor;
use burn::backend::{Autodiff, Flex};
use burn::tensor::{DType, TensorData};

/// An autodiff-tracked flex tensor.
pub type TrackedTensor = FloatTensor<Autodiff<Flex>>;

/// `t`'s values, row-major (copied only when `t` is a strided view).
pub fn contiguous(t: &FlexTensor) -> FlexTensor {
    if t.as_slice::<f32>().is_some() { t.clone() } else { t.to_contiguous() }
}

/// The `f32` values of a contiguous tensor made by [`contiguous`].
pub fn values(t: &FlexTensor) -> &[f32] {
    t.as_slice::<f32>().expect("contiguous f32 tensor")
}

/// A flex tensor owning `values` with `shape`.
pub fn flex_tensor<const D: usize>(values: Vec<f32>, shape: [usize; D]) -> FlexTensor {
    FlexTensor::from_data(TensorData::new(values, shape))
}

/// `t` (contiguous `f32`) as a uniquely held tensor at offset 0, so its storage can be written in
/// place: `t` itself where it already is, else a copy of its values.
pub fn writable(t: FlexTensor) -> FlexTensor {
    let n = t.layout().shape().num_elements();
    if t.is_unique() && t.layout().contiguous_offsets() == Some((0, n)) {
        return t;
    }
    let values = t.as_slice::<f32>().expect("contiguous f32 tensor").to_vec();
    FlexTensor::from_data(TensorData::new(values, t.layout().shape().clone()))
}

/// Whether every tensor is `f32` (the kernels' only type).
pub fn all_f32(tensors: &[&FlexTensor]) -> bool {
    tensors.iter().all(|t| t.dtype() == DType::F32)
}
