//! N highways stepped together on Rust threads with the GIL released, following gymnasium 1.x's
//! vector API and its default autoreset mode (`NEXT_STEP`): the step after a sub-env's episode
//! ends resets it (reward 0, not terminated, not truncated, its info masked out) and ignores its
//! action. Sub-env `i` is exactly the single env it would be alone: seeded `seed + i`, its later
//! episodes drawn from its own generator.

use crate::arrays::{Batch, Layout};
use crate::episode::{Episodes, StepError, check_action};
use crate::settings::Settings;
use crate::{build, describe, lock, step_error, value_error};
use mmrl_env::{Observation, Transition};
use numpy::{PyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::Mutex;

/// The most sub-envs one vector env holds.
pub const MAX_ENVS: usize = 1024;

/// One sub-env and whether its next step is an autoreset.
struct Slot {
    episodes: Episodes,
    reset_next: bool,
}

/// What one sub-env did in a step.
enum Outcome {
    Reset(Observation),
    Step(Transition),
}

/// N highways: `reset(seeds) -> obs`, `step(actions) -> (obs, rewards, terminations,
/// truncations, infos)`, every array with a leading `[N]`.
#[pyclass(module = "mmrl_highway._native")]
pub struct NativeVectorEnv {
    slots: Mutex<Vec<Slot>>,
    settings: Settings,
    threads: usize,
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
        let mut slots = Vec::with_capacity(num_envs);
        let mut settings = None;
        for _ in 0..num_envs {
            let (s, env) = build(request, config)?;
            slots.push(Slot { episodes: Episodes::new(env, false), reset_next: false });
            settings = Some(s);
        }
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let threads = if threads == 0 { cores } else { threads }.min(num_envs);
        Ok(Self { slots: Mutex::new(slots), settings: settings.expect("num_envs >= 1"), threads })
    }

    /// `(name, kind, dtype, shape, low, high)` per modality, of one sub-env.
    fn spaces(&self) -> Vec<(String, String, String, Vec<usize>, f64, f64)> {
        describe(&self.settings.modalities)
    }

    /// How many sub-envs.
    #[getter]
    fn num_envs(&self) -> PyResult<usize> {
        Ok(lock(&self.slots)?.len())
    }

    /// The threads a step runs on.
    #[getter]
    fn threads(&self) -> usize {
        self.threads
    }

    /// Reset every sub-env: `seeds[i]` for sub-env `i` (`None`: its generator's next seed).
    #[pyo3(signature = (seeds=None))]
    fn reset<'py>(&self, py: Python<'py>, seeds: Option<Vec<Option<u64>>>) -> PyResult<Bound<'py, PyDict>> {
        let outcomes = py.detach(|| -> PyResult<Vec<Outcome>> {
            let mut slots = lock(&self.slots)?;
            if let Some(s) = &seeds
                && s.len() != slots.len()
            {
                return Err(value_error(format!("{} seeds for {} envs", s.len(), slots.len())));
            }
            let seeds = seeds.clone().unwrap_or_else(|| vec![None; slots.len()]);
            Ok(parallel(&mut slots, self.threads, |i, slot| {
                slot.reset_next = false;
                Outcome::Reset(slot.episodes.reset(seeds[i]))
            }))
        })?;
        let (obs, ..) = self.batch(py, outcomes)?;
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
        let outcomes = py.detach(|| -> PyResult<Vec<Outcome>> {
            let mut slots = lock(&self.slots)?;
            if shape != [slots.len(), 2] {
                return Err(value_error(format!("actions must be [{}, 2], got {shape:?}", slots.len())));
            }
            for (i, row) in actions.chunks(2).enumerate() {
                if let Err(StepError::BadAction(m)) = check_action(row) {
                    return Err(value_error(format!("env {i}: {m}")));
                }
            }
            let outcomes = parallel(&mut slots, self.threads, |i, slot| {
                if slot.reset_next {
                    slot.reset_next = false;
                    return Ok(Outcome::Reset(slot.episodes.reset(None)));
                }
                let t = slot.episodes.step(&actions[2 * i..2 * i + 2])?;
                slot.reset_next = t.terminated || t.truncated;
                Ok(Outcome::Step(t))
            });
            outcomes.into_iter().map(|o| o.map_err(step_error)).collect()
        })?;
        let (obs, rewards, terminations, truncations, infos) = self.batch(py, outcomes)?;
        Ok((obs, rewards, terminations, truncations, infos))
    }
}

impl NativeVectorEnv {
    /// The outcomes as gymnasium's batched arrays and its vector info (`info[key]` values with
    /// the mask `info["_" + key]`).
    #[allow(clippy::type_complexity)]
    fn batch<'py>(
        &self,
        py: Python<'py>,
        outcomes: Vec<Outcome>,
    ) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyDict>)>
    {
        let n = outcomes.len();
        let specs = &self.settings.modalities;
        let layouts: Vec<Layout> = specs.iter().map(Layout::of).collect();
        let mut batches: Vec<Batch> = layouts.iter().map(|l| Batch::new(*l)).collect();
        let (mut rewards, mut terminations, mut truncations) = (vec![0.0f64; n], vec![false; n], vec![false; n]);
        let mut info: std::collections::BTreeMap<String, (Vec<f64>, Vec<bool>)> = Default::default();
        for (i, outcome) in outcomes.iter().enumerate() {
            let frames = match outcome {
                Outcome::Reset(obs) => &obs.frames,
                Outcome::Step(t) => {
                    rewards[i] = t.reward as f64;
                    terminations[i] = t.terminated;
                    truncations[i] = t.truncated;
                    for (k, v) in &t.info {
                        let entry = info.entry(k.clone()).or_insert_with(|| (vec![0.0; n], vec![false; n]));
                        entry.0[i] = *v;
                        entry.1[i] = true;
                    }
                    &t.observation.frames
                }
            };
            for ((batch, layout), frame) in batches.iter_mut().zip(&layouts).zip(frames) {
                batch.push(*layout, frame);
            }
        }
        let obs = PyDict::new(py);
        for ((spec, layout), batch) in specs.iter().zip(&layouts).zip(batches) {
            obs.set_item(&spec.name, batch.into_array(py, *layout, n)?)?;
        }
        let infos = PyDict::new(py);
        for (k, (values, mask)) in info {
            infos.set_item(&k, PyArray1::from_vec(py, values))?;
            infos.set_item(format!("_{k}"), PyArray1::from_vec(py, mask))?;
        }
        Ok((
            obs,
            PyArray1::from_vec(py, rewards).into_any(),
            PyArray1::from_vec(py, terminations).into_any(),
            PyArray1::from_vec(py, truncations).into_any(),
            infos,
        ))
    }
}

/// `f(i, slot)` for every slot, on up to `threads` scoped threads (contiguous chunks), results
/// in slot order.
fn parallel<R: Send>(slots: &mut [Slot], threads: usize, f: impl Fn(usize, &mut Slot) -> R + Sync) -> Vec<R> {
    if threads <= 1 || slots.len() <= 1 {
        return slots.iter_mut().enumerate().map(|(i, s)| f(i, s)).collect();
    }
    let chunk = slots.len().div_ceil(threads);
    let f = &f;
    std::thread::scope(|scope| {
        let handles: Vec<_> = slots
            .chunks_mut(chunk)
            .enumerate()
            .map(|(c, part)| {
                scope.spawn(move || part.iter_mut().enumerate().map(|(j, s)| f(c * chunk + j, s)).collect::<Vec<R>>())
            })
            .collect();
        handles.into_iter().flat_map(|h| h.join().expect("a sub-env panicked")).collect()
    })
}
