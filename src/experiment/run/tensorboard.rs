//! TensorBoard event files, written directly (TFRecord framing with masked CRC-32C around
//! hand-encoded `Event` protobufs), so `tensorboard --logdir runs` shows every metric. No
//! protobuf compiler is needed to build mmrl. The file is regenerated from the metrics log at
//! each flush, so it always agrees with `metrics.csv`, also after a resume.

use crate::engine::checkpoint::write_atomically;
use std::path::Path;

/// The file name TensorBoard discovers (it looks for `tfevents`).
pub const EVENTS_FILE: &str = "events.out.tfevents.0.mmrl";

/// CRC-32C (Castagnoli), bitwise.
pub fn crc32c(data: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &b in data {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 != 0 { (crc >> 1) ^ 0x82f6_3b78 } else { crc >> 1 };
        }
    }
    !crc
}

/// TFRecord's masked CRC.
pub fn masked_crc(data: &[u8]) -> u32 {
    let c = crc32c(data);
    c.rotate_right(15).wrapping_add(0xa282_ead8)
}

fn varint(mut v: u64, out: &mut Vec<u8>) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

fn field_bytes(field: u32, bytes: &[u8], out: &mut Vec<u8>) {
    varint(u64::from(field << 3 | 2), out);
    varint(bytes.len() as u64, out);
    out.extend_from_slice(bytes);
}

/// `Event { wall_time: 1, step: 2, file_version: 3 | summary: 5 }` as protobuf bytes.
fn event(step: i64, what: Result<&str, (&str, f32)>) -> Vec<u8> {
    let mut e = Vec::new();
    e.push(1 << 3 | 1); // wall_time, fixed64
    e.extend_from_slice(&(step as f64).to_le_bytes());
    e.push(2 << 3); // step, varint
    varint(step as u64, &mut e);
    match what {
        Ok(version) => field_bytes(3, version.as_bytes(), &mut e),
        Err((tag, value)) => {
            let mut v = Vec::new();
            field_bytes(1, tag.as_bytes(), &mut v); // Summary.Value.tag
            v.push(2 << 3 | 5); // simple_value, fixed32
            v.extend_from_slice(&value.to_le_bytes());
            let mut summary = Vec::new();
            field_bytes(1, &v, &mut summary); // Summary.value
            field_bytes(5, &summary, &mut e);
        }
    }
    e
}

fn record(data: &[u8], out: &mut Vec<u8>) {
    let len = (data.len() as u64).to_le_bytes();
    out.extend_from_slice(&len);
    out.extend_from_slice(&masked_crc(&len).to_le_bytes());
    out.extend_from_slice(data);
    out.extend_from_slice(&masked_crc(data).to_le_bytes());
}

/// The bytes of an event file holding `scalars` (step, tag, value).
pub fn encode<'a>(scalars: impl Iterator<Item = (usize, &'a str, f64)>) -> Vec<u8> {
    let mut out = Vec::new();
    record(&event(0, Ok("brain.Event:2")), &mut out);
    for (step, tag, value) in scalars {
        record(&event(step as i64, Err((tag, value as f32))), &mut out);
    }
    out
}

/// Write `dir/EVENTS_FILE` from a long-format metrics CSV (`step,metric,value`).
pub fn write_from_csv(dir: &Path, csv: &str) -> std::io::Result<()> {
    let rows = csv.lines().skip(1).filter_map(|l| {
        let mut p = l.splitn(3, ',');
        Some((p.next()?.parse().ok()?, p.next()?, p.next()?.parse().ok()?))
    });
    write_atomically(&dir.join(EVENTS_FILE), &encode(rows))
}

/// Read back the records of an event file, checking every CRC (for tests and tools).
pub fn read_records(bytes: &[u8]) -> Option<Vec<Vec<u8>>> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        let len_bytes = bytes.get(i..i + 8)?;
        let len = u64::from_le_bytes(len_bytes.try_into().ok()?) as usize;
        let crc = u32::from_le_bytes(bytes.get(i + 8..i + 12)?.try_into().ok()?);
        if crc != masked_crc(len_bytes) {
            return None;
        }
        let data = bytes.get(i + 12..i + 12 + len)?;
        let crc = u32::from_le_bytes(bytes.get(i + 12 + len..i + 16 + len)?.try_into().ok()?);
        if crc != masked_crc(data) {
            return None;
        }
        out.push(data.to_vec());
        i += 16 + len;
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32c_matches_the_standard_check_value() {
        assert_eq!(crc32c(b"123456789"), 0xe306_9283);
    }

    #[test]
    fn records_round_trip_and_carry_tag_and_value() {
        let bytes = encode([(10, "losses/qf_loss", 0.5), (20, "charts/episodic_return", -3.0)].into_iter());
        let records = read_records(&bytes).unwrap();
        assert_eq!(records.len(), 3);
        assert!(records[0].windows(13).any(|w| w == b"brain.Event:2"));
        assert!(records[1].windows(14).any(|w| w == b"losses/qf_loss"));
        assert!(records[1].windows(4).any(|w| w == 0.5f32.to_le_bytes()));
        let mut damaged = bytes.clone();
        let n = damaged.len();
        damaged[n - 6] ^= 1;
        assert!(read_records(&damaged).is_none());
    }
}
