//! Layer constructors with the paper's initialisation, activations and an MLP builder.

use super::conv::Conv2dLayer;
use super::init::{InitRng, RELU_GAIN, delta_orthogonal, orthogonal};
use burn::module::{Module, Param, ParamId};
use burn::nn::{LayerNorm, LayerNormConfig, Linear, LinearConfig};
use burn::tensor::{Device, Tensor, TensorData, activation};
use serde::{Deserialize, Serialize};

/// A float parameter from row-major values.
fn param<const D: usize>(values: Vec<f32>, shape: [usize; D], device: &Device) -> Param<Tensor<D>> {
    Param::initialized(ParamId::new(), Tensor::<D>::from_data(TensorData::new(values, shape), device).require_grad())
}

/// How a linear layer's parameters are drawn, named in TOML as `orthogonal` or `pytorch`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LinearInit {
    /// SAC-AE's `weight_init`: orthogonal weight (gain 1), zero bias.
    #[default]
    Orthogonal,
    /// PyTorch's `nn.Linear` default: weight and bias uniform in `+-1 / sqrt(d_in)`
    /// (Kaiming-uniform with a = sqrt(5)).
    Pytorch,
}

/// `Linear(d_in -> d_out)` with an orthogonal weight (gain 1) and zero bias.
///
/// Forward: `[.., d_in] -> [.., d_out]`.
pub fn linear(d_in: usize, d_out: usize, rng: &mut InitRng, device: &Device) -> Linear {
    linear_with(LinearInit::Orthogonal, d_in, d_out, rng, device)
}

/// `Linear(d_in -> d_out)` initialised by `init`.
///
/// Forward: `[.., d_in] -> [.., d_out]`.
pub fn linear_with(init: LinearInit, d_in: usize, d_out: usize, rng: &mut InitRng, device: &Device) -> Linear {
    let (w, bias) = match init {
        LinearInit::Orthogonal => (orthogonal(d_out, d_in, 1.0, rng), vec![0.0; d_out]),
        LinearInit::Pytorch => {
            let bound = 1.0 / (d_in as f64).sqrt();
            let mut draw = |n: usize| -> Vec<f32> { (0..n).map(|_| rng.uniform(-bound, bound) as f32).collect() };
            let w = draw(d_out * d_in);
            (w, draw(d_out))
        }
    }; // w in PyTorch's layout [out, in]
    let mut t = vec![0f32; d_in * d_out]; // burn's row layout [in, out]
    for o in 0..d_out {
        for i in 0..d_in {
            t[i * d_out + o] = w[o * d_in + i];
        }
    }
    let mut layer = LinearConfig::new(d_in, d_out).init(device);
    layer.weight = param(t, [d_in, d_out], device);
    layer.bias = Some(param(bias, [d_out], device));
    layer
}

/// `Conv2d(c_in -> c_out, k x k, stride, no padding)` with a delta-orthogonal kernel (ReLU gain)
/// and zero bias.
///
/// Forward: `[B, c_in, H, W] -> [B, c_out, (H - k) / stride + 1, (W - k) / stride + 1]`.
pub fn conv2d(
    c_in: usize,
    c_out: usize,
    kernel: usize,
    stride: usize,
    rng: &mut InitRng,
    device: &Device,
) -> Conv2dLayer {
    let w = delta_orthogonal(c_out, c_in, [kernel, kernel], RELU_GAIN, rng);
    Conv2dLayer::new(param(w, [c_out, c_in, kernel, kernel], device), param(vec![0.0; c_out], [c_out], device), stride)
}

/// The output side of an unpadded convolution, or `None` when the map vanishes.
pub fn conv_output_size(input: usize, kernel: usize, stride: usize) -> Option<usize> {
    (input >= kernel).then(|| (input - kernel) / stride + 1)
}

/// `LayerNorm(d)` with unit scale and zero shift (PyTorch's defaults, epsilon 1e-5).
///
/// Forward: `[.., d] -> [.., d]`.
pub fn layer_norm(d: usize, device: &Device) -> LayerNorm {
    LayerNormConfig::new(d).init(device)
}

/// A parameter-free activation, named in TOML as `relu`, `elu` or `gelu`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Activation {
    /// max(x, 0).
    #[default]
    Relu,
    /// x for x > 0, exp(x) - 1 otherwise (alpha 1).
    Elu,
    /// GELU in its erf form (`engine::gelu`).
    Gelu,
}

impl Activation {
    /// Apply element-wise; any shape.
    pub fn apply<const D: usize>(self, x: Tensor<D>) -> Tensor<D> {
        match self {
            Self::Relu => activation::relu(x),
            Self::Elu => activation::elu(x, 1.0),
            Self::Gelu => super::gelu::gelu(x),
        }
    }
}

/// Softmax along `DIM` that subtracts the (detached) maximum first, so logits of any magnitude
/// give finite weights. Any shape; the result sums to 1 along `DIM`.
pub fn stable_softmax<const D: usize>(x: Tensor<D>, dim: usize) -> Tensor<D> {
    let shifted = x.clone() - x.max_dim(dim).detach();
    let e = shifted.exp();
    e.clone() / e.sum_dim(dim)
}

/// Sizes of an [`Mlp`]: `input -> hidden[0] -> ... -> output`.
#[derive(Clone, Debug, PartialEq)]
pub struct MlpConfig {
    /// Input width.
    pub input: usize,
    /// Hidden widths, each followed by the activation.
    pub hidden: Vec<usize>,
    /// Output width (no activation after it).
    pub output: usize,
    /// Activation between layers.
    pub activation: Activation,
    /// How every layer is initialised (orthogonal unless changed).
    pub linear_init: LinearInit,
}

impl MlpConfig {
    /// `input -> hidden.. -> output` with ReLU.
    pub fn new(input: usize, hidden: &[usize], output: usize) -> Self {
        Self {
            input,
            hidden: hidden.to_vec(),
            output,
            activation: Activation::Relu,
            linear_init: LinearInit::Orthogonal,
        }
    }

    /// The same sizes with another initialisation.
    pub fn with_init(mut self, init: LinearInit) -> Self {
        self.linear_init = init;
        self
    }

    /// The same sizes with another activation.
    pub fn with_activation(mut self, activation: Activation) -> Self {
        self.activation = activation;
        self
    }

    /// Build with weights drawn from `rng` per `linear_init`.
    pub fn init(&self, rng: &mut InitRng, device: &Device) -> Mlp {
        let mut dims = vec![self.input];
        dims.extend(&self.hidden);
        dims.push(self.output);
        let layers = dims.windows(2).map(|w| linear_with(self.linear_init, w[0], w[1], rng, device)).collect();
        Mlp { layers, activation: self.activation }
    }
}

/// A multi-layer perceptron: linear layers with an activation between them (not after the last).
#[derive(Module, Debug)]
pub struct Mlp {
    /// The linear layers, in order.
    pub layers: Vec<Linear>,
    /// The activation between layers.
    #[module(skip)]
    pub activation: Activation,
}

impl Mlp {
    /// Forward: `[B, input] -> [B, output]`.
    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        let last = self.layers.len() - 1;
        self.layers.iter().enumerate().fold(x, |h, (i, layer)| {
            let h = layer.forward(h);
            if i < last { self.activation.apply(h) } else { h }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::device::cpu;

    #[test]
    fn linear_weight_is_orthogonal_in_torch_layout() {
        let device = cpu();
        let layer = linear(20, 8, &mut InitRng::new(0), &device);
        // burn stores [in, out]; W_torch = weight^T, so W_torch W_torch^T = weight^T weight.
        let w = layer.weight.val();
        let g = w.clone().transpose().matmul(w).into_data().try_to_vec::<f32>().unwrap();
        for i in 0..8 {
            for j in 0..8 {
                let expect = if i == j { 1.0 } else { 0.0 };
                assert!((g[i * 8 + j] - expect).abs() < 1e-5);
            }
        }
        let bias = layer.bias.unwrap().val().into_data().try_to_vec::<f32>().unwrap();
        assert!(bias.iter().all(|&b| b == 0.0));
    }

    #[test]
    fn pytorch_init_draws_weights_and_biases_uniformly_within_one_over_sqrt_fan_in() {
        let device = cpu();
        let (d_in, d_out) = (64, 48);
        let layer = linear_with(LinearInit::Pytorch, d_in, d_out, &mut InitRng::new(3), &device);
        let bound = 1.0 / (d_in as f32).sqrt();
        let w = layer.weight.val().into_data().try_to_vec::<f32>().unwrap();
        let b = layer.bias.unwrap().val().into_data().try_to_vec::<f32>().unwrap();
        assert_eq!((w.len(), b.len()), (d_in * d_out, d_out));
        for values in [&w, &b] {
            assert!(values.iter().all(|v| v.abs() <= bound), "a value outside +-{bound}");
            // The range is used to its ends (not a narrower law inside it).
            let widest = values.iter().fold(0f32, |m, v| m.max(v.abs()));
            assert!(widest > 0.9 * bound, "widest {widest} of {bound}");
        }
        // Uniform on [-c, c]: mean 0, variance c^2 / 3 (3072 draws: within a few standard errors).
        let n = w.len() as f32;
        let mean = w.iter().sum::<f32>() / n;
        let var = w.iter().map(|v| (v - mean) * (v - mean)).sum::<f32>() / n;
        assert!(mean.abs() < 4.0 * bound / (3.0 * n).sqrt(), "mean {mean}");
        assert!((var / (bound * bound / 3.0) - 1.0).abs() < 0.1, "variance {var} vs {}", bound * bound / 3.0);
        // Another draw of the same layer differs; the same seed repeats it.
        let again = linear_with(LinearInit::Pytorch, d_in, d_out, &mut InitRng::new(3), &device);
        assert_eq!(again.weight.val().into_data().try_to_vec::<f32>().unwrap(), w);
        let other = linear_with(LinearInit::Pytorch, d_in, d_out, &mut InitRng::new(4), &device);
        assert_ne!(other.weight.val().into_data().try_to_vec::<f32>().unwrap(), w);
    }

    #[test]
    fn conv_output_sizes_match_the_paper_stack() {
        // 128 -> 62 -> 30 -> 14 -> 6 (5x5 s2, then three 3x3 s2).
        let s = conv_output_size(128, 5, 2).unwrap();
        assert_eq!(s, 62);
        let s = conv_output_size(s, 3, 2).unwrap();
        let s = conv_output_size(s, 3, 2).unwrap();
        assert_eq!(conv_output_size(s, 3, 2), Some(6));
        assert_eq!(conv_output_size(2, 3, 2), None);
    }

    #[test]
    fn stable_softmax_survives_huge_logits() {
        let device = cpu();
        let x = Tensor::<2>::from_data(TensorData::new(vec![1e4f32, -1e4, 0.0, 1e4], [2, 2]), &device);
        let y = stable_softmax(x, 1).into_data().try_to_vec::<f32>().unwrap();
        assert_eq!(y[0], 1.0);
        assert_eq!(y[1], 0.0);
        assert!(y.iter().all(|v| v.is_finite()));
        assert!((y[2] + y[3] - 1.0).abs() < 1e-6);
    }

    #[test]
    fn mlp_shapes_and_activation_placement() {
        let device = cpu();
        let mlp = MlpConfig::new(5, &[16, 16], 3).init(&mut InitRng::new(2), &device);
        let y = mlp.forward(Tensor::ones([4, 5], &device));
        assert_eq!(y.dims(), [4, 3]);
        // No activation after the output: with random weights some outputs are negative.
        let mlp = MlpConfig::new(5, &[], 64).init(&mut InitRng::new(3), &device);
        let y = mlp.forward(Tensor::ones([1, 5], &device)).into_data().try_to_vec::<f32>().unwrap();
        assert!(y.iter().any(|&v| v < 0.0));
    }
}
