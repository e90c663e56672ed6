//! Frames as numpy arrays, in gymnasium's layouts: RGB `uint8 [H, W, 3]` (converted: the env
//! renders `f32 [3, H, W]`), events `float32 [C, H, W]`, depth `float32 [H, W, 1]` metres and
//! state `float32 [D]` (all three handed to numpy as they are, without a copy). A vector env's
//! arrays have a leading `[N]`.

use mmrl_env::picture::rgb_byte;
use mmrl_env::sensor_config::{EventOptions, EventRepresentation};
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
        let polarity = EventOptions::of(spec).representation == EventRepresentation::Polarity;
        match (self, spec.kind.as_str()) {
            (Self::Rgb { .. }, _) => (0.0, 255.0),
            (_, "depth") => (0.0, f64::INFINITY),
            (_, "events") if polarity => (0.0, f64::INFINITY),
            _ => (f64::NEG_INFINITY, f64::INFINITY),
        }
    }
}

/// Write `frame` (`f32 [3, n]`, n pixels) into `out` (`3 n` bytes) as `uint8 [n, 3]`, each value
/// rounded and clamped to 0..=255 (as replay stores it).
pub fn write_rgb(frame: &[f32], n: usize, out: &mut [u8]) {
    let (r, rest) = frame.split_at(n);
    let (g, b) = rest.split_at(n);
    for (((px, r), g), b) in out.chunks_exact_mut(3).zip(r).zip(g).zip(b) {
        px[0] = rgb_byte(*r);
        px[1] = rgb_byte(*g);
        px[2] = rgb_byte(*b);
    }
}

/// One frame as a numpy array (no copy for the `float32` layouts: numpy owns the Vec).
pub fn frame_array<'py>(py: Python<'py>, layout: Layout, frame: Vec<f32>) -> PyResult<Bound<'py, PyAny>> {
    match layout {
        Layout::Rgb { height, width } => {
            let mut bytes = vec![0; 3 * height * width];
            write_rgb(&frame, height * width, &mut bytes);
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

/// One modality's frames of N envs, batched, written in place by the vector env's workers.
pub enum Batch {
    /// `uint8 [N, H, W, 3]`.
    Bytes(Vec<u8>),
    /// `float32 [N, ...]`.
    Floats(Vec<f32>),
}

impl Layout {
    /// Values in one frame of this layout.
    pub fn frame_len(&self) -> usize {
        self.shape().iter().product()
    }
}

impl Batch {
    /// `n` frames of `layout`, zeroed (a large one is fresh zero pages from the OS, first
    /// touched by the worker that writes it).
    pub fn zeroed(layout: Layout, n: usize) -> Self {
        let len = n * layout.frame_len();
        match layout {
            Layout::Rgb { .. } => Self::Bytes(vec![0; len]),
            Layout::Float { .. } => Self::Floats(vec![0.0; len]),
        }
    }

    /// A window onto frames `start..start + count` for one worker.
    ///
    /// # Safety
    /// The batch must outlive every use of the sink and must not be read, moved or resized until
    /// the sink is dropped; windows handed out at the same time must not overlap.
    pub unsafe fn sink(&mut self, layout: Layout, start: usize, count: usize) -> Sink {
        let len = layout.frame_len();
        let range = start * len..(start + count) * len;
        match self {
            Self::Bytes(v) => Sink::Bytes(v[range].as_mut_ptr(), count * len, len),
            Self::Floats(v) => Sink::Floats(v[range].as_mut_ptr(), count * len, len),
        }
    }

    /// As a numpy array `[n, ...]` (numpy owns the buffer: no copy).
    pub fn into_array<'py>(self, py: Python<'py>, layout: Layout, n: usize) -> PyResult<Bound<'py, PyAny>> {
        let mut shape = vec![n];
        shape.extend(layout.shape());
        Ok(match self {
            Self::Bytes(v) => PyArray1::from_vec(py, v).reshape(shape)?.into_any(),
            Self::Floats(v) => PyArray1::from_vec(py, v).reshape(shape)?.into_any(),
        })
    }
}

/// A worker's window onto a [`Batch`]: a pointer, the window's length and one frame's length.
pub enum Sink {
    /// Into a `Bytes` batch.
    Bytes(*mut u8, usize, usize),
    /// Into a `Floats` batch.
    Floats(*mut f32, usize, usize),
}

// SAFETY: a sink is a disjoint window of a buffer that the vector env's calling thread keeps alive
// and untouched until every worker has answered (`Batch::sink`'s contract).
unsafe impl Send for Sink {}

impl Sink {
    /// Write the window's `j`-th frame (the env's `f32` frame) in `layout`.
    pub fn write(&mut self, j: usize, layout: Layout, frame: &[f32]) {
        match (self, layout) {
            (Self::Bytes(ptr, len, frame_len), Layout::Rgb { height, width }) => {
                // SAFETY: the window is `len` valid bytes (`Batch::sink`); no one else touches it.
                let window = unsafe { std::slice::from_raw_parts_mut(*ptr, *len) };
                write_rgb(frame, height * width, &mut window[j * *frame_len..(j + 1) * *frame_len]);
            }
            (Self::Floats(ptr, len, frame_len), Layout::Float { .. }) => {
                // SAFETY: as above, `len` valid floats.
                let window = unsafe { std::slice::from_raw_parts_mut(*ptr, *len) };
                window[j * *frame_len..(j + 1) * *frame_len].copy_from_slice(frame);
            }
            _ => unreachable!("a sink is made for its layout"),
        }
    }
}
