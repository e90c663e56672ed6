//! Named parameters to and from safetensors files.
//!
//! Names are hierarchical (`critic.value.q1.layers.0.weight`) so checkpoints of different
//! variants can be compared and loaded by name. Files are written atomically: a temporary file in
//! the same directory, synced, then renamed over the target, so a killed run never leaves a
//! half-written checkpoint.

use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

/// One float parameter on the host: name, shape, row-major values.
#[derive(Clone, Debug, PartialEq)]
pub struct NamedTensor {
    /// Hierarchical name, dot-separated.
    pub name: String,
    /// Dimensions.
    pub shape: Vec<usize>,
    /// Row-major values.
    pub values: Vec<f32>,
}

/// What can go wrong reading or writing a checkpoint.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// The file could not be read or written.
    #[error("checkpoint {path}: {error}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        error: std::io::Error,
    },
    /// The file is not what it should be (truncated, corrupt, wrong format).
    #[error("checkpoint {path} is corrupt (truncated, damaged or not the expected format): {reason}")]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What the parser said.
        reason: String,
    },
    /// The checkpoint is sound but belongs to another run (another config or seed).
    #[error("checkpoint {path} belongs to another run: {reason}")]
    Foreign {
        /// The file.
        path: PathBuf,
        /// How it differs.
        reason: String,
    },
    /// A tensor in the file is not f32.
    #[error("checkpoint tensor `{name}` has dtype {dtype}, expected F32")]
    Dtype {
        /// The tensor.
        name: String,
        /// Its dtype.
        dtype: String,
    },
    /// The network has a parameter the checkpoint lacks.
    #[error("checkpoint has no parameter `{0}` (was it written by a different config?)")]
    Missing(String),
    /// The checkpoint has parameters the network lacks.
    #[error("checkpoint has parameters the network does not: {0:?}")]
    Unexpected(Vec<String>),
    /// Same name, different shape.
    #[error("checkpoint parameter `{name}` has shape {found:?}, the network expects {expected:?}")]
    ShapeMismatch {
        /// The parameter.
        name: String,
        /// The network's shape.
        expected: Vec<usize>,
        /// The file's shape.
        found: Vec<usize>,
    },
    /// Two parameters share a name.
    #[error("duplicate parameter name `{0}`")]
    Duplicate(String),
}

/// Write `tensors` to `path` as safetensors, atomically (temp file + fsync + rename).
pub fn save_safetensors(path: &Path, tensors: &[NamedTensor]) -> Result<(), CheckpointError> {
    let io = |error| CheckpointError::Io { path: path.to_path_buf(), error };
    let mut bytes: BTreeMap<&str, (Vec<u8>, &[usize])> = BTreeMap::new();
    for t in tensors {
        assert_eq!(t.values.len(), t.shape.iter().product::<usize>(), "{}: shape/values", t.name);
        let raw: Vec<u8> = t.values.iter().flat_map(|v| v.to_le_bytes()).collect();
        if bytes.insert(&t.name, (raw, &t.shape)).is_some() {
            return Err(CheckpointError::Duplicate(t.name.clone()));
        }
    }
    let views: Vec<(&str, TensorView<'_>)> = bytes
        .iter()
        .map(|(name, (raw, shape))| {
            let view = TensorView::new(Dtype::F32, shape.to_vec(), raw).expect("sizes checked");
            (*name, view)
        })
        .collect();
    let data = safetensors::serialize(views, &None)
        .map_err(|e| CheckpointError::Corrupt { path: path.to_path_buf(), reason: e.to_string() })?;
    write_atomically(path, &data).map_err(io)
}

/// Write `data` to a path the user named (`--trace`, `--gif`): through an existing non-regular
/// file (a device such as /dev/stdout or /dev/full, a FIFO) as it is, into a symlink's target
/// (the link stays), and atomically (a temporary sibling and a rename) otherwise. OS errors come
/// back as they are; the caller names the path.
pub fn write_to_user_path(path: &Path, data: &[u8]) -> std::io::Result<()> {
    match std::fs::metadata(path) {
        Ok(meta) if !meta.is_file() && !meta.is_dir() => {
            let mut f = std::fs::OpenOptions::new().write(true).open(path)?;
            f.write_all(data)?;
            f.flush()
        }
        _ => match std::fs::symlink_metadata(path) {
            Ok(link) if link.file_type().is_symlink() => {
                let target = std::fs::read_link(path)?;
                let target =
                    if target.is_absolute() { target } else { path.parent().unwrap_or(Path::new(".")).join(target) };
                write_to_user_path(&target, data)
            }
            _ => write_atomically(path, data),
        },
    }
}

/// Write `data` to `path` via a temporary sibling file and a rename.
pub fn write_atomically(path: &Path, data: &[u8]) -> std::io::Result<()> {
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)?;
    let file_name = path.file_name().map(|s| s.to_string_lossy()).unwrap_or_default();
    let tmp = dir.join(format!(".{file_name}.tmp-{}", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(data)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Read every tensor of a safetensors file (f32 only), sorted by name.
pub fn load_safetensors(path: &Path) -> Result<Vec<NamedTensor>, CheckpointError> {
    let data = std::fs::read(path).map_err(|error| CheckpointError::Io { path: path.to_path_buf(), error })?;
    parse_safetensors(path, &data)
}

/// Every tensor of safetensors bytes read from `path` (named in errors), sorted by name.
pub fn parse_safetensors(path: &Path, data: &[u8]) -> Result<Vec<NamedTensor>, CheckpointError> {
    let st = SafeTensors::deserialize(data)
        .map_err(|e| CheckpointError::Corrupt { path: path.to_path_buf(), reason: e.to_string() })?;
    let mut out: Vec<NamedTensor> = st
        .tensors()
        .into_iter()
        .map(|(name, view)| {
            if view.dtype() != Dtype::F32 {
                return Err(CheckpointError::Dtype { name, dtype: format!("{:?}", view.dtype()) });
            }
            let values = view.data().chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
            Ok(NamedTensor { name, shape: view.shape().to_vec(), values })
        })
        .collect::<Result<_, _>>()?;
    out.sort_by(|a, b| a.name.cmp(&b.name));
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::device::cpu;
    use crate::engine::init::InitRng;
    use crate::engine::layers::MlpConfig;
    use crate::engine::net::{AdamSettings, Net, Trainable};
    use std::collections::HashMap;

    #[test]
    fn save_then_load_is_bit_identical() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("ckpt").join("critic.safetensors");
        let net = Net::new(MlpConfig::new(7, &[32, 32], 3).init(&mut InitRng::new(9), &cpu()), AdamSettings::default());
        let params = net.named_params("critic");
        save_safetensors(&path, &params).unwrap();
        let loaded = load_safetensors(&path).unwrap();
        let mut sorted = params.clone();
        sorted.sort_by(|a, b| a.name.cmp(&b.name));
        assert_eq!(loaded.len(), sorted.len());
        for (a, b) in loaded.iter().zip(&sorted) {
            assert_eq!(a.name, b.name);
            assert_eq!(a.shape, b.shape);
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&a.values), bits(&b.values));
        }
        // And into a differently initialised network of the same shape.
        let mut other =
            Net::new(MlpConfig::new(7, &[32, 32], 3).init(&mut InitRng::new(10), &cpu()), AdamSettings::default());
        let store: HashMap<_, _> = loaded.into_iter().map(|t| (t.name.clone(), t)).collect();
        assert_eq!(other.load_params("critic", &store).unwrap(), 6);
        assert_eq!(other.named_params("critic"), params);
        // No temporary file is left behind.
        let leftovers: Vec<_> = std::fs::read_dir(path.parent().unwrap()).unwrap().collect();
        assert_eq!(leftovers.len(), 1);
    }

    #[test]
    fn corrupt_file_is_a_clear_error() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bad.safetensors");
        std::fs::write(&path, b"\x10\x00\x00\x00\x00\x00\x00\x00{not json").unwrap();
        let err = load_safetensors(&path).unwrap_err();
        assert!(matches!(err, CheckpointError::Corrupt { .. }), "{err}");
        assert!(err.to_string().contains("bad.safetensors"));
        let err = load_safetensors(&dir.path().join("absent")).unwrap_err();
        assert!(matches!(err, CheckpointError::Io { .. }));
    }
}
