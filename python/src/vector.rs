//! N highways stepped together on Rust threads with the GIL released, following gymnasium 1.x's
//! vector API and its default autoreset mode (`NEXT_STEP`): the step after a sub-env's episode
//! ends resets it (reward 0, not terminated, not truncated, its info masked out) and ignores its
//! action. Sub-env `i` is exactly the single env it would be alone: seeded `seed + i`, its later
//! episodes drawn from its own generator.

use crate::arrays::Layout;
use crate::episode::{Episodes, StepError, check_action};
use crate::settings::Settings;
use crate::workers::{Pool, PoolError, Results, Slot};
use crate::{build, describe, lock, resolve, step_error, value_error};
use numpy::{PyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::Mutex;

/// The most sub-envs one vector env holds.
pub const MAX_ENVS: usize = 1024;

/// N highways: `reset(seeds) -> obs`, `step(actions) -> (obs, rewards, terminations,
/// truncations, infos)`, every array with a leading `[N]`.
#[pyclass(module = "mmrl_highway._native")]
pub struct NativeVectorEnv {
    /// `None` once closed.
    pool: Mutex<Option<Pool>>,
    settings: Settings,
    num_envs: usize,
    threads: usize,
}

fn pool_error(e: PoolError) -> PyErr {
    match e {
        PoolError::Step(e) => step_error(e),
        PoolError::Died => PyRuntimeError::new_err("a sub-env panicked; make a new vector env"),
    }
}

fn closed() -> PyErr {
    PyRuntimeError::new_err("the vector env is closed")
}

#[pymethods]
impl NativeVectorEnv {
    /// `num_envs` highways from one request; stepped on `threads` threads (0: one per core, at
    /// most one per env).
    #[new]
    #[pyo3(signature = (request, config=None, num_envs=1, threads=0))]
    fn new(request: &str, config: Option<&str>, num_envs: usize, threads: usize) -> PyResult<Self> {
        if !(1..=MAX_ENVS).contains(&num_envs) {
            return Err(value_error(format!("num_envs must be in 1..={MAX_ENVS}, got {num_envs}")));
        }
        let settings: Settings = resolve(request, config, num_envs)?;
        let mut slots = Vec::with_capacity(num_envs);
        for _ in 0..num_envs {
            slots.push(Slot { episodes: Episodes::new(build(&settings)?, false), reset_next: false });
        }
        let layouts = settings.modalities.iter().map(Layout::of).collect();
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let threads = if threads == 0 { cores } else { threads }.min(num_envs);
        Ok(Self { pool: Mutex::new(Some(Pool::new(slots, threads, layouts))), settings, num_envs, threads })
    }

    /// `(name, kind, dtype, shape, low, high)` per modality, of one sub-env.
    fn spaces(&self) -> Vec<(String, String, String, Vec<usize>, f64, f64)> {
        describe(&self.settings.modalities)
    }

    /// How many sub-envs.
    #[getter]
    fn num_envs(&self) -> usize {
        self.num_envs
    }

    /// Stop and join the worker threads and free the sub-envs; later calls raise.
    fn close(&self, py: Python<'_>) -> PyResult<()> {
        let pool = lock(&self.pool)?.take();
        py.detach(|| drop(pool));
        Ok(())
    }

    /// The threads a step runs on.
    #[getter]
    fn threads(&self) -> usize {
        self.threads
    }

    /// Reset every sub-env: `seeds[i]` for sub-env `i` (`None`: its generator's next seed).
    #[pyo3(signature = (seeds=None))]
    fn reset<'py>(&self, py: Python<'py>, seeds: Option<Vec<Option<u64>>>) -> PyResult<Bound<'py, PyDict>> {
        let n = self.num_envs;
        let seeds = match seeds {
            Some(s) if s.len() != n => return Err(value_error(format!("{} seeds for {n} envs", s.len()))),
            Some(s) => s,
            None => vec![None; n],
        };
        let results = py.detach(|| -> PyResult<Results> {
            let pool = lock(&self.pool)?;
            pool.as_ref().ok_or_else(closed)?.reset(&seeds).map_err(pool_error)
        })?;
        let (obs, ..) = self.arrays(py, results)?;
        Ok(obs)
    }

    /// Step every sub-env with its row of `actions` (`float32 [N, 2]`).
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &self,
        py: Python<'py>,
        actions: PyReadonlyArray2<'py, f32>,
    ) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyDict>)>
    {
        let shape = actions.shape().to_vec();
        let actions: Vec<f32> = actions.as_array().iter().copied().collect();
        if shape != [self.num_envs, 2] {
            return Err(value_error(format!("actions must be [{}, 2], got {shape:?}", self.num_envs)));
        }
        for (i, row) in actions.chunks(2).enumerate() {
            if let Err(StepError::BadAction(m)) = check_action(row) {
                return Err(value_error(format!("env {i}: {m}")));
            }
        }
        let results = py.detach(|| -> PyResult<Results> {
            let pool = lock(&self.pool)?;
            pool.as_ref().ok_or_else(closed)?.step(&actions).map_err(pool_error)
        })?;
        let (obs, rewards, terminations, truncations, infos) = self.arrays(py, results)?;
        Ok((obs, rewards, terminations, truncations, infos))
    }
}

impl NativeVectorEnv {
    /// Every sub-env's results as gymnasium's batched arrays and its vector info (`info[key]`
    /// values with the mask `info["_" + key]`).
    #[allow(clippy::type_complexity)]
    fn arrays<'py>(
        &self,
        py: Python<'py>,
        block: Results,
    ) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyDict>)>
    {
        let n = block.rewards.len();
        let obs = PyDict::new(py);
        for (spec, batch) in self.settings.modalities.iter().zip(block.frames) {
            obs.set_item(&spec.name, batch.into_array(py, Layout::of(spec), n)?)?;
        }
        let mut info: std::collections::BTreeMap<String, (Vec<f64>, Vec<bool>)> = Default::default();
        for (i, step_info) in block.infos.iter().enumerate() {
            for (k, v) in step_info.iter().flatten() {
                let entry = info.entry(k.clone()).or_insert_with(|| (vec![0.0; n], vec![false; n]));
                entry.0[i] = *v;
                entry.1[i] = true;
            }
        }
        let infos = PyDict::new(py);
        for (k, (values, mask)) in info {
            infos.set_item(&k, PyArray1::from_vec(py, values))?;
            infos.set_item(format!("_{k}"), PyArray1::from_vec(py, mask))?;
        }
        Ok((
            obs,
            PyArray1::from_vec(py, block.rewards).into_any(),
            PyArray1::from_vec(py, block.terminated).into_any(),
            PyArray1::from_vec(py, block.truncated).into_any(),
            infos,
        ))
    }
}
