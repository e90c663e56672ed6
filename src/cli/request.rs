//! A study command's request, checked once before any run starts: the study file loaded and
//! runnable in this build, and the command line's overrides (`--steps`, `--out`, `--device`,
//! `--max-memory`) validated against it. `mmrl train`, `mmrl run` and `mmrl run --until-decided`
//! build one and work from it only, so no override is checked in two places or after a run has
//! begun.

use super::args::Placement;
use super::study::{check_memory, check_steps, load_runnable};
use crate::config::Study;
use crate::engine::DeviceChoice;
use crate::experiment::TrainOptions;
use anyhow::{Result, bail};
use burn::tensor::Device;
use std::path::{Path, PathBuf};

/// A study and its overrides after every check.
pub(super) struct StudyRequest {
    /// The study, loaded and runnable in this build.
    pub study: Study,
    /// `--steps`: the step budget override, which passed the file's own budget check for every
    /// variant (`SacConfig::check_budget`).
    pub steps: Option<usize>,
    /// Where the run directories go: `--out`, else the study's `output` (a directory or not yet
    /// there, never a file).
    pub out_root: PathBuf,
    /// `--device` as given (child processes receive it unchanged).
    pub device_name: String,
    /// The autodiff device it names, available in this binary.
    pub device: Device,
    /// Whether `--out` was given.
    pub out_given: bool,
}

impl StudyRequest {
    /// Load `file` and check `placement` against it: the device is available, the study is
    /// runnable here, `--steps` passes the budget check, every variant's memory estimate fits the
    /// budget (`--max-memory` or the machine's), and the output root is not a file.
    pub(super) fn check(file: &Path, placement: &Placement) -> Result<Self> {
        let Placement { steps, out, device, max_memory } = placement;
        let device_name = device.clone();
        let device = device.parse::<DeviceChoice>()?.autodiff_device()?;
        let study = load_runnable(file)?;
        check_steps(&study, *steps)?;
        check_memory(&study, *max_memory)?;
        let out_root = out.clone().unwrap_or_else(|| PathBuf::from(&study.settings.output));
        if out_root.exists() && !out_root.is_dir() {
            let what = if out.is_some() { "--out" } else { "study.output" };
            bail!("{what} {}: not a directory (give the runs' root, e.g. runs)", out_root.display());
        }
        Ok(Self { study, steps: *steps, out_root, device_name, device, out_given: out.is_some() })
    }

    /// The steps every run of the request takes.
    pub(super) fn steps_per_run(&self) -> usize {
        self.steps.unwrap_or(self.study.settings.steps)
    }

    /// The directory of the study's runs (`<out root>/<study name>`).
    pub(super) fn study_dir(&self) -> PathBuf {
        self.out_root.join(&self.study.settings.name)
    }

    /// Training options for one run of the request.
    pub(super) fn train_options(&self, resume: bool, progress_file: bool) -> TrainOptions {
        TrainOptions {
            steps: self.steps,
            out_root: self.out_root.clone(),
            device: self.device.clone(),
            progress: true,
            resume,
            progress_file,
        }
    }
}
