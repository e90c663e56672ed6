//! Run-time device choice. The CPU backend (burn's pure-Rust `flex`) is always built; the wgpu
//! backend (Vulkan / Metal / DX12) only with the `wgpu` cargo feature, the CUDA backend only
//! with `cuda`. On both GPU backends the conv layer and GELU run burn's ops
//! ([`super::kernel_choice`]; `tests/fallback.rs` checks they train what the CPU kernels do).

use burn::tensor::Device;
use std::fmt;
use std::str::FromStr;

/// A device named on the command line (`--device cpu|cuda`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum DeviceChoice {
    /// burn's `flex` CPU backend (rayon + SIMD).
    #[default]
    Cpu,
    /// burn's CUDA backend, GPU 0; needs the `cuda` cargo feature.
    Cuda,
    /// burn's wgpu backend on the default adapter (wgpu's choice: a discrete GPU first;
    /// `CUBECL_WGPU_DEFAULT_DEVICE` overrides); needs the `wgpu` cargo feature.
    Wgpu,
}

/// Why a device could not be had.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum DeviceError {
    /// The name is not one of the known devices.
    #[error("unknown device `{0}`: expected one of `cpu`, `wgpu`, `cuda`")]
    Unknown(String),
    /// CUDA was asked for but this binary was built without it.
    #[error(
        "device `cuda` is not available: this mmrl binary was built without CUDA support; \
         rebuild with `cargo build --release --features cuda` on a machine with the CUDA toolkit, \
         or use `--device cpu`"
    )]
    CudaNotBuilt,
    /// wgpu was asked for but this binary was built without it.
    #[error(
        "device `wgpu` is not available: this mmrl binary was built without the wgpu backend; \
         rebuild with `cargo build --release --features wgpu` (it needs a Vulkan, Metal or DX12 \
         driver at run time), or use `--device cpu`"
    )]
    WgpuNotBuilt,
}

impl FromStr for DeviceChoice {
    type Err = DeviceError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "cpu" => Ok(Self::Cpu),
            "cuda" => Ok(Self::Cuda),
            "wgpu" => Ok(Self::Wgpu),
            other => Err(DeviceError::Unknown(other.to_string())),
        }
    }
}

impl fmt::Display for DeviceChoice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Cpu => "cpu",
            Self::Cuda => "cuda",
            Self::Wgpu => "wgpu",
        })
    }
}

impl DeviceChoice {
    /// The burn device with autodiff enabled (tensors created on it can be differentiated).
    pub fn autodiff_device(self) -> Result<Device, DeviceError> {
        match self {
            Self::Cpu => Ok(Device::flex().autodiff()),
            Self::Cuda => cuda_device().map(Device::autodiff),
            Self::Wgpu => wgpu_device().map(Device::autodiff),
        }
    }

    /// Whether this binary can provide the device.
    pub fn is_available(self) -> bool {
        self.autodiff_device().is_ok()
    }
}

#[cfg(feature = "cuda")]
fn cuda_device() -> Result<Device, DeviceError> {
    Ok(Device::cuda(0))
}

#[cfg(not(feature = "cuda"))]
fn cuda_device() -> Result<Device, DeviceError> {
    Err(DeviceError::CudaNotBuilt)
}

#[cfg(feature = "wgpu")]
fn wgpu_device() -> Result<Device, DeviceError> {
    Ok(Device::wgpu(burn::tensor::DeviceKind::DefaultDevice))
}

#[cfg(not(feature = "wgpu"))]
fn wgpu_device() -> Result<Device, DeviceError> {
    Err(DeviceError::WgpuNotBuilt)
}

/// The default device for tests, benches and library users: the CPU with autodiff.
pub fn cpu() -> Device {
    Device::flex().autodiff()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_known_names_and_rejects_others() {
        assert_eq!("cpu".parse::<DeviceChoice>(), Ok(DeviceChoice::Cpu));
        assert_eq!("cuda".parse::<DeviceChoice>(), Ok(DeviceChoice::Cuda));
        assert_eq!("wgpu".parse::<DeviceChoice>(), Ok(DeviceChoice::Wgpu));
        let err = "tpu".parse::<DeviceChoice>().unwrap_err();
        assert!(err.to_string().contains("`cpu`, `wgpu`, `cuda`"), "{err}");
    }

    #[cfg(not(feature = "wgpu"))]
    #[test]
    fn wgpu_without_the_feature_is_a_clear_error() {
        let err = DeviceChoice::Wgpu.autodiff_device().unwrap_err();
        assert_eq!(err, DeviceError::WgpuNotBuilt);
        assert!(err.to_string().contains("--features wgpu"));
    }

    #[cfg(not(feature = "cuda"))]
    #[test]
    fn cuda_without_the_feature_is_a_clear_error() {
        let err = DeviceChoice::Cuda.autodiff_device().unwrap_err();
        assert_eq!(err, DeviceError::CudaNotBuilt);
        assert!(err.to_string().contains("--features cuda"));
    }
}
