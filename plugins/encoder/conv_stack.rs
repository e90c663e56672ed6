//! The piece the convolutional encoders share: an unpadded conv stack with ReLU after every
//! layer, ending in the API's [`LatentHead`] (flatten -> FC -> LayerNorm).

use crate::engine::conv::Conv2dLayer;
use crate::engine::conv2d;
use crate::engine::layers::conv_output_size;
use crate::plugin::parameters;
use crate::plugin::{BuildContext, EncodedSpec, EncoderModule, FrameShape, InvalidConfig, LatentHead, ModalitySpec};
use burn::module::Module;
use burn::tensor::Tensor;

/// One conv layer of a stack: output channels, kernel side, stride.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ConvLayer {
    /// Output channels.
    pub channels: usize,
    /// Square kernel side.
    pub kernel: usize,
    /// Stride.
    pub stride: usize,
}

/// The map `[C, h, w]` a stack produces from `modality`, or an error when it vanishes.
pub fn stack_output(plugin: &str, layers: &[ConvLayer], modality: &ModalitySpec) -> Result<[usize; 3], InvalidConfig> {
    let FrameShape::Image { height, width, .. } = modality.frame else {
        return Err(InvalidConfig::new(
            "",
            format!("`{plugin}` encodes image modalities; `{}` is a vector (use kind = \"mlp\")", modality.name),
        ));
    };
    let (mut h, mut w) = (height, width);
    for (i, l) in layers.iter().enumerate() {
        match (conv_output_size(h, l.kernel, l.stride), conv_output_size(w, l.kernel, l.stride)) {
            (Some(nh), Some(nw)) => (h, w) = (nh, nw),
            _ => {
                return Err(InvalidConfig::new(
                    "",
                    format!(
                        "`{plugin}` cannot encode `{}` at {height}x{width}: the map is {h}x{w} before conv {} \
                         ({k}x{k}, stride {s}) and vanishes; use a larger resolution",
                        modality.name,
                        i + 1,
                        k = l.kernel,
                        s = l.stride
                    ),
                ));
            }
        }
    }
    Ok([layers.last().map_or(modality.observation_shape()[0], |l| l.channels), h, w])
}

/// The parameters of a conv stack of `layers` over `modality`'s observation (one copy).
pub fn trunk_parameters(layers: &[ConvLayer], modality: &ModalitySpec) -> u64 {
    let mut c_in = modality.observation_shape()[0];
    parameters::total(layers.iter().map(|l| {
        let n = parameters::conv(c_in, l.channels, l.kernel);
        c_in = l.channels;
        n
    }))
}

/// A conv stack plus its critic head.
#[derive(Module, Debug)]
pub struct ConvEncoder {
    convs: Vec<Conv2dLayer>,
    head: LatentHead,
    #[module(skip)]
    spec: EncodedSpec,
}

impl ConvEncoder {
    /// Build the stack for `modality` (sizes already checked by [`stack_output`]); `tanh`: the
    /// head ends in a tanh.
    pub fn new(
        layers: &[ConvLayer],
        spec: EncodedSpec,
        tanh: bool,
        modality: &ModalitySpec,
        ctx: &BuildContext,
    ) -> Self {
        let mut rng = ctx.rng.fork("trunk");
        let mut c_in = modality.observation_shape()[0];
        let convs = layers
            .iter()
            .map(|l| {
                let conv = conv2d(c_in, l.channels, l.kernel, l.stride, &mut rng, &ctx.device);
                c_in = l.channels;
                conv
            })
            .collect();
        let head = LatentHead::new(spec.map, spec.latent, tanh, &mut ctx.rng.fork("head"), &ctx.device);
        Self { convs, head, spec }
    }
}

impl EncoderModule for ConvEncoder {
    fn spec(&self) -> &EncodedSpec {
        &self.spec
    }
    fn features(&self, obs: Tensor<4>) -> Tensor<4> {
        self.convs.iter().fold(obs, |x, conv| conv.forward_relu(x))
    }
    fn project(&self, map: Tensor<4>) -> Tensor<2> {
        self.head.forward(map)
    }
    /// Conv layers with ReLU only.
    fn features_itemwise(&self) -> bool {
        true
    }
}
