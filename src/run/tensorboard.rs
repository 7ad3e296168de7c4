//! TensorBoard event files, written by hand: `events.out.tfevents.<seconds>.iterdiayn` in the run
//! directory, so that `tensorboard --logdir runs` shows every run and seed side by side.
//!
//! The format is TensorFlow's: a sequence of TFRecords (a little-endian u64 length, its masked
//! CRC-32C, the bytes, their masked CRC-32C), each an `Event` protocol buffer. Only the fields
//! used here are encoded: `Event { wall_time = 1 (double), step = 2 (int64), file_version = 3,
//! summary = 5, session_log = 6 }`, `Summary { value = 1 }`, `Summary.Value { tag = 1,
//! simple_value = 2 (float) }` and `SessionLog { status = 1 }`. The tests read the files with
//! TensorBoard's own reader.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// An open event file.
pub struct EventWriter {
    path: PathBuf,
    out: BufWriter<File>,
}

impl EventWriter {
    /// A new event file in `dir`, opened with its version record. `resumed_at`: the run goes
    /// on from this step, and TensorBoard drops what earlier files logged from there on (a
    /// `SessionLog` START), so a resumed run's curves hold each step once.
    pub fn create(dir: &Path, resumed_at: Option<u64>) -> Result<Self> {
        let now = wall_time();
        // One file per start; a resume within the same second gets the next free name.
        let mut stamp = now as u64;
        let path = loop {
            let p = dir.join(format!("events.out.tfevents.{stamp}.iterdiayn"));
            if !p.exists() {
                break p;
            }
            stamp += 1;
        };
        let file = crate::files::create(&path).map_err(Error::io("create", &path))?;
        let mut w = Self { path, out: BufWriter::new(file) };
        let mut version = event(now, 0);
        string_field(&mut version, 3, "brain.Event:2");
        w.record(&version)?;
        if let Some(step) = resumed_at {
            let mut start = event(now, step);
            // SessionLog { status: START (1) }.
            let session = [0x08, 0x01];
            bytes_field(&mut start, 6, &session);
            w.record(&start)?;
        }
        Ok(w)
    }

    /// One event of scalars `(tag, value)` at `step`.
    pub fn scalars(&mut self, step: u64, values: &[(&str, f64)]) -> Result<()> {
        let mut summary = Vec::new();
        for (tag, value) in values {
            let mut v = Vec::new();
            string_field(&mut v, 1, tag);
            v.push(0x15); // field 2, fixed32
            v.extend_from_slice(&(*value as f32).to_le_bytes());
            bytes_field(&mut summary, 1, &v);
        }
        let mut e = event(wall_time(), step);
        bytes_field(&mut e, 5, &summary);
        self.record(&e)
    }

    /// Push what was written to disk.
    pub fn flush(&mut self) -> Result<()> {
        self.out.flush().map_err(Error::io("write", &self.path))
    }

    fn record(&mut self, data: &[u8]) -> Result<()> {
        let len = (data.len() as u64).to_le_bytes();
        let mut framed = Vec::with_capacity(data.len() + 16);
        framed.extend_from_slice(&len);
        framed.extend_from_slice(&masked_crc(&len).to_le_bytes());
        framed.extend_from_slice(data);
        framed.extend_from_slice(&masked_crc(data).to_le_bytes());
        self.out.write_all(&framed).map_err(Error::io("write", &self.path))
    }
}

fn wall_time() -> f64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64())
}

/// An `Event` with its time and step.
fn event(wall_time: f64, step: u64) -> Vec<u8> {
    let mut e = vec![0x09]; // field 1, fixed64
    e.extend_from_slice(&wall_time.to_le_bytes());
    e.push(0x10); // field 2, varint
    varint(&mut e, step);
    e
}

fn varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

fn bytes_field(out: &mut Vec<u8>, field: u8, bytes: &[u8]) {
    out.push(field << 3 | 2);
    varint(out, bytes.len() as u64);
    out.extend_from_slice(bytes);
}

fn string_field(out: &mut Vec<u8>, field: u8, s: &str) {
    bytes_field(out, field, s.as_bytes());
}

/// CRC-32C (Castagnoli), reflected, as TFRecord uses it.
fn crc32c(bytes: &[u8]) -> u32 {
    const TABLE: [u32; 256] = {
        let mut t = [0u32; 256];
        let mut i = 0;
        while i < 256 {
            let mut c = i as u32;
            let mut k = 0;
            while k < 8 {
                c = if c & 1 == 1 { (c >> 1) ^ 0x82F6_3B78 } else { c >> 1 };
                k += 1;
            }
            t[i] = c;
            i += 1;
        }
        t
    };
    !bytes.iter().fold(!0u32, |c, &b| TABLE[((c ^ b as u32) & 0xFF) as usize] ^ (c >> 8))
}

/// TFRecord's mask over a CRC, so that CRCs of CRCs do not collide.
fn masked_crc(bytes: &[u8]) -> u32 {
    let c = crc32c(bytes);
    c.rotate_right(15).wrapping_add(0xA282_EAD8)
}

/// The TensorBoard tag of each `log.jsonl` key: CleanRL's name where CleanRL has one.
pub const LOG_TAGS: &[(&str, &str)] = &[
    ("losses/critic", "losses/qf_loss"),
    ("losses/actor", "losses/actor_loss"),
    ("losses/discriminator", "losses/discriminator_loss"),
    ("charts/alpha", "losses/alpha"),
    ("charts/pseudo_reward", "charts/pseudo_reward"),
    ("charts/sps", "charts/SPS"),
    ("charts/n_skills", "charts/n_skills"),
    ("updates", "charts/updates"),
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32c_matches_its_published_check_values() {
        // RFC 3720, B.4: 32 bytes of zeros, of ones, and ascending.
        assert_eq!(crc32c(&[0u8; 32]), 0x8A91_36AA);
        assert_eq!(crc32c(&[0xFFu8; 32]), 0x62A8_AB43);
        assert_eq!(crc32c(&(0u8..32).collect::<Vec<_>>()), 0x46DD_794E);
        assert_eq!(crc32c(b"123456789"), 0xE306_9283);
    }

    #[test]
    fn varints_are_protobufs() {
        let mut v = Vec::new();
        varint(&mut v, 300);
        assert_eq!(v, [0xAC, 0x02]);
    }
}
