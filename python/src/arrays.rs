//! Frames as numpy arrays, in gymnasium's layouts: RGB `uint8 [H, W, 3]` (converted: the env
//! renders `f32 [3, H, W]`), events `float32 [C, H, W]`, depth `float32 [H, W, 1]` metres and
//! state `float32 [D]` (all three handed to numpy as they are, without a copy). A vector env's
//! arrays have a leading `[N]`.

use mmrl_env::{FrameShape, ModalitySpec};
use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// How one modality's frame is laid out for Python.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Layout {
    /// `uint8 [H, W, 3]` from `f32 [3, H, W]` in 0..=255 (rounded and clamped, as replay stores it).
    Rgb {
        /// Rows.
        height: usize,
        /// Columns.
        width: usize,
    },
    /// `float32` of this shape, the frame's own row-major order.
    Float {
        /// Up to three dimensions.
        shape: [usize; 3],
        /// How many of them are used.
        rank: usize,
    },
}

impl Layout {
    /// The layout of `spec`'s frames.
    pub fn of(spec: &ModalitySpec) -> Self {
        match (spec.kind.as_str(), &spec.frame) {
            ("rgb", FrameShape::Image { height, width, .. }) => Self::Rgb { height: *height, width: *width },
            ("depth", FrameShape::Image { height, width, .. }) => Self::Float { shape: [*height, *width, 1], rank: 3 },
            (_, FrameShape::Image { channels, height, width }) => {
                Self::Float { shape: [*channels, *height, *width], rank: 3 }
            }
            (_, FrameShape::Vector { dim }) => Self::Float { shape: [*dim, 0, 0], rank: 1 },
        }
    }

    /// The array's shape.
    pub fn shape(&self) -> Vec<usize> {
        match *self {
            Self::Rgb { height, width } => vec![height, width, 3],
            Self::Float { shape, rank } => shape[..rank].to_vec(),
        }
    }

    /// numpy's name of the dtype.
    pub fn dtype(&self) -> &'static str {
        match self {
            Self::Rgb { .. } => "uint8",
            Self::Float { .. } => "float32",
        }
    }

    /// The space's bounds: RGB 0..=255, polarity counts and depth >= 0, the rest unbounded.
    pub fn bounds(&self, spec: &ModalitySpec) -> (f64, f64) {
        let polarity = spec.options.get("representation").map(String::as_str) == Some("polarity");
        match (self, spec.kind.as_str()) {
            (Self::Rgb { .. }, _) => (0.0, 255.0),
            (_, "depth") => (0.0, f64::INFINITY),
            (_, "events") if polarity => (0.0, f64::INFINITY),
            _ => (f64::NEG_INFINITY, f64::INFINITY),
        }
    }
}

/// Append `frame` (the env's `f32 [3, H, W]`) to `out` as `uint8 [H, W, 3]`.
pub fn push_rgb(frame: &[f32], height: usize, width: usize, out: &mut Vec<u8>) {
    let n = height * width;
    out.reserve(3 * n);
    for p in 0..n {
        for c in 0..3 {
            out.push(frame[c * n + p].round().clamp(0.0, 255.0) as u8);
        }
    }
}

/// One frame as a numpy array (no copy for the `float32` layouts: numpy owns the Vec).
pub fn frame_array<'py>(py: Python<'py>, layout: Layout, frame: Vec<f32>) -> PyResult<Bound<'py, PyAny>> {
    match layout {
        Layout::Rgb { height, width } => {
            let mut bytes = Vec::new();
            push_rgb(&frame, height, width, &mut bytes);
            Ok(PyArray1::from_vec(py, bytes).reshape([height, width, 3])?.into_any())
        }
        Layout::Float { shape, rank } => {
            let flat = PyArray1::from_vec(py, frame);
            Ok(match rank {
                1 => flat.into_any(),
                _ => flat.reshape(shape)?.into_any(),
            })
        }
    }
}

/// The observation dict `{name: array}` of one env.
pub fn observation<'py>(
    py: Python<'py>,
    specs: &[ModalitySpec],
    frames: Vec<Vec<f32>>,
) -> PyResult<Bound<'py, PyDict>> {
    let dict = PyDict::new(py);
    for (spec, frame) in specs.iter().zip(frames) {
        dict.set_item(&spec.name, frame_array(py, Layout::of(spec), frame)?)?;
    }
    Ok(dict)
}

/// One modality's frames of N envs, batched.
pub enum Batch {
    /// `uint8 [N, H, W, 3]`.
    Bytes(Vec<u8>),
    /// `float32 [N, ...]`.
    Floats(Vec<f32>),
}

impl Batch {
    /// An empty batch for `n` frames of `layout`.
    pub fn with_capacity(layout: Layout, n: usize) -> Self {
        let len = n * layout.shape().iter().product::<usize>();
        match layout {
            Layout::Rgb { .. } => Self::Bytes(Vec::with_capacity(len)),
            Layout::Float { .. } => Self::Floats(Vec::with_capacity(len)),
        }
    }

    /// Append the frames of `other` (a batch of the same layout).
    pub fn append(&mut self, other: Batch) {
        match (self, other) {
            (Self::Bytes(a), Self::Bytes(b)) => a.extend_from_slice(&b),
            (Self::Floats(a), Self::Floats(b)) => a.extend_from_slice(&b),
            _ => unreachable!("batches of one modality share a layout"),
        }
    }

    /// Append one env's frame.
    pub fn push(&mut self, layout: Layout, frame: &[f32]) {
        match (self, layout) {
            (Self::Bytes(out), Layout::Rgb { height, width }) => push_rgb(frame, height, width, out),
            (Self::Floats(out), Layout::Float { .. }) => out.extend_from_slice(frame),
            _ => unreachable!("a batch is made for its layout"),
        }
    }

    /// As a numpy array `[n, ...]`.
    pub fn into_array<'py>(self, py: Python<'py>, layout: Layout, n: usize) -> PyResult<Bound<'py, PyAny>> {
        let mut shape = vec![n];
        shape.extend(layout.shape());
        Ok(match self {
            Self::Bytes(v) => PyArray1::from_vec(py, v).reshape(shape)?.into_any(),
            Self::Floats(v) => PyArray1::from_vec(py, v).reshape(shape)?.into_any(),
        })
    }
}
