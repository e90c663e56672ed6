//! `mmrl_highway._native`: mmrl's driving simulator for Python. The gymnasium classes live in the
//! Python package (`mmrl_highway.env`, `mmrl_highway.vector`); this module is what they drive:
//! [`NativeEnv`] (one highway), [`vector::NativeVectorEnv`] (N highways stepped on Rust
//! threads with the GIL released), the condition names, a GIF writer and the reference rollout
//! the tests compare against.
//!
//! - `settings`: keywords and TOML text to a checked config (the study files' names and checks).
//! - `episode`: one highway with gymnasium's reset / seed rules.
//! - `arrays`: frames as numpy arrays in gymnasium's layouts.
//! - `vector`: the vector env.
//! - `workers`: the vector env's threads, each owning a block of sub-envs.

#![warn(missing_docs)]

pub mod arrays;
pub mod episode;
pub mod settings;
pub mod vector;
pub mod workers;

use episode::{Episodes, StepError};
use mmrl_env::picture::{encode_gif, picture, side_by_side};
use mmrl_env::{EnvConfig, ModalitySpec, Transition};
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use settings::Settings;
use std::sync::{Mutex, MutexGuard};

/// A settings or build error as Python's `ValueError`.
pub(crate) fn value_error(message: impl Into<String>) -> PyErr {
    PyValueError::new_err(message.into())
}

/// Resolve the request, refusing it when `envs` highways of it would not fit in memory.
pub(crate) fn resolve(request: &str, config: Option<&str>, envs: usize) -> PyResult<Settings> {
    let settings = settings::resolve(request, config).map_err(value_error)?;
    settings::check_memory(&settings, envs).map_err(value_error)?;
    Ok(settings)
}

/// Build one highway of resolved `settings`.
pub(crate) fn build(settings: &Settings) -> PyResult<mmrl_highway::Highway> {
    settings
        .config
        .build_highway(&settings.modalities, &settings.condition)
        .map_err(|e| value_error(settings::place_build_error(e)))
}

/// `(name, kind, dtype, shape, low, high)` of every modality: what the Python side makes the
/// observation space's `Box`es from.
pub(crate) fn describe(specs: &[ModalitySpec]) -> Vec<(String, String, String, Vec<usize>, f64, f64)> {
    specs
        .iter()
        .map(|m| {
            let layout = arrays::Layout::of(m);
            let (low, high) = layout.bounds(m);
            (m.name.clone(), m.kind.clone(), layout.dtype().to_string(), layout.shape(), low, high)
        })
        .collect()
}

/// The `[env]` table of `settings` (TOML), with its `kind`, as a study file's `[env]` holds it.
fn env_table(settings: &Settings) -> PyResult<toml::Table> {
    let mut table = toml::Table::try_from(&settings.config).map_err(|e| value_error(e.to_string()))?;
    table.insert("kind".into(), "highway".into());
    Ok(table)
}

/// The step's info as a dict of floats.
pub(crate) fn info_dict<'py>(py: Python<'py>, t: &Transition) -> PyResult<Bound<'py, PyDict>> {
    let info = PyDict::new(py);
    for (k, v) in &t.info {
        info.set_item(k, *v)?;
    }
    Ok(info)
}

pub(crate) fn step_error(e: StepError) -> PyErr {
    match e {
        StepError::NotRunning => {
            PyRuntimeError::new_err("no episode is running: call reset() first (and after an episode ends)")
        }
        StepError::BadAction(m) => value_error(m),
    }
}

pub(crate) fn lock<T>(m: &Mutex<T>) -> PyResult<MutexGuard<'_, T>> {
    m.lock().map_err(|_| PyRuntimeError::new_err("the env panicked in an earlier call; make a new one"))
}

/// One highway: `reset(seed) -> obs`, `step(action) -> (obs, reward, terminated, truncated, info)`.
#[pyclass(module = "mmrl_highway._native")]
pub struct NativeEnv {
    episodes: Mutex<Episodes>,
    settings: Settings,
}

#[pymethods]
impl NativeEnv {
    /// Build from the keywords (`request`, JSON) over an optional TOML text; `keep_last` keeps
    /// the last observation for `render()`.
    #[new]
    #[pyo3(signature = (request, config=None, keep_last=false))]
    fn new(request: &str, config: Option<&str>, keep_last: bool) -> PyResult<Self> {
        let settings = resolve(request, config, 1)?;
        let env = build(&settings)?;
        Ok(Self { episodes: Mutex::new(Episodes::new(env, keep_last)), settings })
    }

    /// `(name, kind, dtype, shape, low, high)` per modality.
    fn spaces(&self) -> Vec<(String, String, String, Vec<usize>, f64, f64)> {
        describe(&self.settings.modalities)
    }

    /// The weather condition.
    #[getter]
    fn condition(&self) -> String {
        self.settings.condition.clone()
    }

    /// Agent steps before truncation.
    #[getter]
    fn episode_steps(&self) -> usize {
        self.settings.spec.episode_length
    }

    /// The `[env]` table with every value the env uses (TOML), as a run's `config.toml` has it.
    fn resolved_config(&self) -> PyResult<String> {
        let mut table = env_table(&self.settings)?;
        self.settings.config.fill_resolved(&mut table);
        let mut file = toml::Table::new();
        file.insert("env".into(), toml::Value::Table(table));
        toml::to_string(&file).map_err(|e| value_error(e.to_string()))
    }

    /// Start an episode (the Rust env's episode of `seed`; without one, the next seed of the env's
    /// own generator).
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(&self, py: Python<'py>, seed: Option<u64>) -> PyResult<Bound<'py, PyDict>> {
        let obs = py.detach(|| lock(&self.episodes).map(|mut e| e.reset(seed)))?;
        arrays::observation(py, &self.settings.modalities, obs.frames)
    }

    /// One step with `action = [steer, throttle_brake]` (float32; clipped to [-1, 1]).
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &self,
        py: Python<'py>,
        action: PyReadonlyArray1<'py, f32>,
    ) -> PyResult<(Bound<'py, PyDict>, f64, bool, bool, Bound<'py, PyDict>)> {
        let action = action.as_slice()?.to_vec();
        let t = py.detach(|| lock(&self.episodes).map(|mut e| e.step(&action)))?.map_err(step_error)?;
        let info = info_dict(py, &t)?;
        let obs = arrays::observation(py, &self.settings.modalities, t.observation.frames)?;
        Ok((obs, t.reward as f64, t.terminated, t.truncated, info))
    }

    /// The image modalities of the last observation side by side (`uint8 [H, W, 3]`), as
    /// `mmrl render` draws them; `None` before the first reset or when not kept.
    fn render<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        let episodes = lock(&self.episodes)?;
        let Some(obs) = episodes.last() else { return Ok(None) };
        let pics: Vec<_> =
            self.settings.modalities.iter().zip(&obs.frames).filter_map(|(m, f)| picture(m, f)).collect();
        if pics.is_empty() {
            return Ok(None);
        }
        let pic = side_by_side(&pics);
        Ok(Some(PyArray1::from_vec(py, pic.rgb).reshape([pic.height, pic.width, 3])?.into_any()))
    }
}

/// The condition names the highway knows without custom weathers: CARLA's presets, the extreme
/// one and `Dynamic`.
#[pyfunction]
fn conditions() -> Vec<String> {
    mmrl_highway::HighwayConfig::default().conditions()
}

/// Write `frames` (`uint8 [H, W, 3]`, all one size) to `path` as a looping GIF at `fps`.
#[pyfunction]
#[pyo3(signature = (frames, path, fps=20.0))]
fn write_gif(frames: Vec<PyReadonlyArray3<'_, u8>>, path: std::path::PathBuf, fps: f64) -> PyResult<()> {
    if !(fps.is_finite() && fps > 0.0) {
        return Err(value_error(format!("fps must be a positive number, got {fps}")));
    }
    let mut pics = Vec::new();
    for (i, f) in frames.iter().enumerate() {
        let shape = f.shape();
        if shape.len() != 3 || shape[2] != 3 {
            return Err(value_error(format!("frames[{i}] must be [H, W, 3], got {shape:?}")));
        }
        let rgb = f.as_array().iter().copied().collect();
        pics.push(mmrl_env::picture::Picture { width: shape[1], height: shape[0], rgb });
    }
    if let Some(i) = pics.iter().position(|p| (p.width, p.height) != (pics[0].width, pics[0].height)) {
        return Err(value_error(format!("frames[{i}] is not the size of frames[0]")));
    }
    let delay = (100.0 / fps).round().clamp(1.0, 65_535.0) as u16;
    let bytes = encode_gif(&pics, delay).map_err(value_error)?;
    let tmp = path.with_extension("gif.partial");
    std::fs::write(&tmp, bytes)
        .and_then(|_| std::fs::rename(&tmp, &path))
        .map_err(|e| PyRuntimeError::new_err(format!("cannot write {}: {e}", path.display())))
}

/// The reference the tests compare the gymnasium env with: the same request built the way mmrl's
/// trainer builds an env (the `[env]` table through the `EnvConfig` registry, a `Box<dyn Env>`),
/// reset with `seed` and stepped with `actions`; per step (reset first) the raw `f32` frames in
/// the env's own layout, the reward and the two end flags.
#[pyfunction]
#[pyo3(signature = (request, config, seed, actions))]
#[allow(clippy::type_complexity)]
fn rust_rollout<'py>(
    py: Python<'py>,
    request: &str,
    config: Option<&str>,
    seed: u64,
    actions: Vec<Vec<f32>>,
) -> PyResult<Vec<(Vec<Bound<'py, PyArray1<f32>>>, f64, bool, bool)>> {
    let settings = resolve(request, config, 1)?;
    let registered: Box<dyn EnvConfig> = toml::Value::Table(env_table(&settings)?)
        .try_into()
        .map_err(|e: toml::de::Error| value_error(e.to_string()))?;
    let mut env = registered
        .build(&settings.modalities, &settings.condition)
        .map_err(|e| value_error(settings::place_build_error(e)))?;
    let mut out = Vec::new();
    let frames = |py, f: Vec<Vec<f32>>| f.into_iter().map(|v| PyArray1::from_vec(py, v)).collect::<Vec<_>>();
    out.push((frames(py, env.reset(seed).frames), 0.0, false, false));
    for a in actions {
        let t = env.step(&a);
        out.push((frames(py, t.observation.frames), t.reward as f64, t.terminated, t.truncated));
        if t.terminated || t.truncated {
            break;
        }
    }
    Ok(out)
}

/// The extension module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<NativeEnv>()?;
    m.add_class::<vector::NativeVectorEnv>()?;
    m.add_function(wrap_pyfunction!(conditions, m)?)?;
    m.add_function(wrap_pyfunction!(write_gif, m)?)?;
    m.add_function(wrap_pyfunction!(rust_rollout, m)?)?;
    m.add("MAX_ENVS", vector::MAX_ENVS)?;
    Ok(())
}
