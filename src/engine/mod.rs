//! The engine layer: everything plugins need from burn, in one place.
//!
//! - [`device`]: run-time device choice (`cpu`, `cuda`) with clear errors.
//! - [`init`]: seeded initialisers (orthogonal, delta-orthogonal) so runs are reproducible.
//! - [`conv`]: the encoders' conv layer (im2col + gemm on the CPU, forward and gradients).
//! - [`flex`]: contiguous f32 views of burn flex tensors for the CPU kernels.
//! - [`fused_adam`]: burn's Adam as one loop per parameter tensor on the CPU, the same bits and
//!   the same optimiser records.
//! - [`gelu`]: GELU (erf form) as one vectorised autodiff node on the CPU.
//! - [`layers`]: Linear / Conv2d / LayerNorm constructors with the paper's init, activations, MLP.
//! - [`net`]: [`Net`], the one wrapper that makes any burn module trainable behind `Box<dyn ...>`
//!   (own Adam, soft update toward an online twin, named parameters).
//! - [`checkpoint`]: named parameters to and from safetensors files, atomically.
//! - [`kernel_choice`]: mmrl's flex kernels or burn's ops for conv / GELU (the GPU path, forced
//!   on the CPU by tests).
//! - [`soft_mix`]: a target network's soft update in one pass per parameter on the CPU, same bits.
//! - [`heap`]: [`heap::keep_freed_memory`], glibc's `malloc` told at start-up to keep freed
//!   memory for the next update (no page faults for the same tensors again), the same bits.
//! - [`pool`]: [`pool::on_pool`], running a piece of work on one of rayon's threads so its
//!   parallel loops are not handed over one by one.

pub mod checkpoint;
pub mod conv;
pub mod device;
pub mod flex;
pub mod fused_adam;
pub mod gelu;
pub mod heap;
pub mod init;
pub mod kernel_choice;
pub mod layers;
pub mod net;
pub mod pool;
pub mod soft_mix;

pub use checkpoint::{CheckpointError, NamedTensor, load_safetensors, save_safetensors};
pub use device::{DeviceChoice, DeviceError};
pub use init::InitRng;
pub use layers::{Activation, LinearInit, Mlp, MlpConfig, conv2d, layer_norm, linear, linear_with, stable_softmax};
pub use net::{AdamSettings, Net, OptimizerSlot, Trainable};
