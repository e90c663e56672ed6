//! A ring of frames of one modality, in its storage format.

use crate::plugin::FrameStorage;

/// `slots` frames of `len` values each, addressed by a global frame number (slot = number % slots).
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct FrameRing {
    storage: FrameStorage,
    len: usize,
    slots: usize,
    dense: Vec<u8>,
    sparse: Vec<Vec<(u32, f32)>>,
}

impl FrameRing {
    /// A ring of `slots` frames of `len` values.
    pub fn new(storage: FrameStorage, len: usize, slots: usize) -> Self {
        let (dense, sparse) = match storage {
            FrameStorage::Sparse => (Vec::new(), vec![Vec::new(); slots]),
            s => (vec![0u8; len * slots * s.bytes()], Vec::new()),
        };
        Self { storage, len, slots, dense, sparse }
    }

    /// Values per frame.
    pub fn frame_len(&self) -> usize {
        self.len
    }

    /// Store `frame` (`len` values) as global frame `number`.
    pub fn put(&mut self, number: u64, frame: &[f32]) {
        assert_eq!(frame.len(), self.len, "frame size");
        let slot = (number % self.slots as u64) as usize;
        let b = self.storage.bytes();
        match self.storage {
            FrameStorage::Sparse => {
                let s = &mut self.sparse[slot];
                s.clear();
                s.extend(frame.iter().enumerate().filter(|(_, v)| **v != 0.0).map(|(i, &v)| (i as u32, v)));
            }
            FrameStorage::U8 => {
                let out = &mut self.dense[slot * self.len..(slot + 1) * self.len];
                for (o, &v) in out.iter_mut().zip(frame) {
                    *o = v.round().clamp(0.0, 255.0) as u8;
                }
            }
            FrameStorage::U16 => {
                let out = &mut self.dense[slot * self.len * b..(slot + 1) * self.len * b];
                for (o, &v) in out.chunks_exact_mut(2).zip(frame) {
                    o.copy_from_slice(&((v * 64.0).round().clamp(0.0, 65535.0) as u16).to_le_bytes());
                }
            }
            FrameStorage::F32 => {
                let out = &mut self.dense[slot * self.len * b..(slot + 1) * self.len * b];
                for (o, &v) in out.chunks_exact_mut(4).zip(frame) {
                    o.copy_from_slice(&v.to_le_bytes());
                }
            }
        }
    }

    /// Decode global frame `number` into `out` (`len` values).
    pub fn get(&self, number: u64, out: &mut [f32]) {
        let slot = (number % self.slots as u64) as usize;
        let b = self.storage.bytes();
        match self.storage {
            FrameStorage::Sparse => {
                out.fill(0.0);
                for &(i, v) in &self.sparse[slot] {
                    out[i as usize] = v;
                }
            }
            FrameStorage::U8 => {
                for (o, &v) in out.iter_mut().zip(&self.dense[slot * self.len..(slot + 1) * self.len]) {
                    *o = f32::from(v);
                }
            }
            FrameStorage::U16 => {
                let src = &self.dense[slot * self.len * b..(slot + 1) * self.len * b];
                for (o, c) in out.iter_mut().zip(src.chunks_exact(2)) {
                    *o = f32::from(u16::from_le_bytes([c[0], c[1]])) / 64.0;
                }
            }
            FrameStorage::F32 => {
                let src = &self.dense[slot * self.len * b..(slot + 1) * self.len * b];
                for (o, c) in out.iter_mut().zip(src.chunks_exact(4)) {
                    *o = f32::from_le_bytes([c[0], c[1], c[2], c[3]]);
                }
            }
        }
    }

    /// Bytes held now (dense: allocated; sparse: live pairs).
    pub fn bytes(&self) -> usize {
        match self.storage {
            FrameStorage::Sparse => self.sparse.iter().map(|s| s.len() * 8).sum(),
            _ => self.dense.len(),
        }
    }

    /// What storing `frame` and reading it back gives (the quantisation the ring applies).
    pub fn round_trip(storage: FrameStorage, frame: &[f32]) -> Vec<f32> {
        let mut ring = Self::new(storage, frame.len(), 1);
        ring.put(0, frame);
        let mut out = vec![0.0; frame.len()];
        ring.get(0, &mut out);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_storage_round_trips_within_its_resolution() {
        let frame = [0.0f32, 1.0, 254.6, 3.25, -2.0, 0.0];
        assert_eq!(FrameRing::round_trip(FrameStorage::U8, &frame), vec![0.0, 1.0, 255.0, 3.0, 0.0, 0.0]);
        assert_eq!(FrameRing::round_trip(FrameStorage::U16, &frame), vec![0.0, 1.0, 254.593_75, 3.25, 0.0, 0.0]);
        assert_eq!(FrameRing::round_trip(FrameStorage::F32, &frame), frame.to_vec());
        assert_eq!(FrameRing::round_trip(FrameStorage::Sparse, &frame), frame.to_vec());
    }

    #[test]
    fn sparse_frames_cost_eight_bytes_per_nonzero() {
        let mut ring = FrameRing::new(FrameStorage::Sparse, 100, 2);
        let mut f = vec![0.0f32; 100];
        f[3] = 1.0;
        f[50] = -1.0;
        ring.put(0, &f);
        ring.put(1, &f);
        assert_eq!(ring.bytes(), 32);
        ring.put(2, &vec![0.0; 100]); // overwrites slot 0
        assert_eq!(ring.bytes(), 16);
    }
}
