//! What a run's future depends on besides its networks, saved with each checkpoint so that
//! `train --resume DIR` continues the run exactly as if it had never stopped.
//!
//! - The networks, their Adam moments and steps, and each copy's actions of its episode in
//!   flight are tensors of `checkpoint.safetensors`; the rest (this [`ResumeState`]) rides in its
//!   metadata, so one file rename moves all of it at once. `checkpoint.json` repeats it for people.
//! - The replay buffer's transitions go to `replay.bin`, appended at each checkpoint with what
//!   was added since the one before (never rewritten whole, except to drop what the ring has
//!   long overwritten).
//! - Every random stream is counter-based, so the counters below place them all.
//! - Each copy's environment state is its episode's seed (from its episode number) and the
//!   actions taken since: replaying them rebuilds MuJoCo's physics, the rapier world or the car
//!   exactly, because every environment here steps deterministically from its reset.

use std::collections::VecDeque;
use std::fs::File;
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::names;
use super::{write_atomic, FileLengths, Round};
use crate::error::{Error, Result};
use crate::replay::ReplayPosition;
use crate::run::snapshot::RunSnapshot;
use crate::schedule::Increment;

/// One run's state at a checkpoint, besides its tensors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResumeState {
    /// The schedule, the episodes in flight and the run's counters.
    pub run: RunSnapshot,
    /// Each copy's episode number; its actions so far are the tensor `envs.actions`.
    pub copy_episodes: Vec<u64>,
    /// Steps each copy has taken in its episode in flight (rows of `envs.actions` in use).
    pub copy_steps: Vec<usize>,
    /// Gradient updates owed to the steps taken (a fraction carried between iterations).
    pub update_budget: f64,
    /// The replay buffer's position.
    pub replay: ReplayPosition,
    /// The run directory's files.
    pub files: FileLengths,
    /// Rounds (and their increments) that ended in the run's last iteration past `--episodes`:
    /// not in `metrics.csv`, and written first when the run is resumed to train further.
    pub pending_rounds: Vec<Round>,
    /// The increments of those rounds.
    pub pending_increments: Vec<Increment>,
}

const MAGIC: &[u8; 8] = b"IDRPLAY1";
const HEADER: u64 = 24;

/// The replay buffer's transitions of one run, `replay.bin`: a 24-byte header (magic, the row
/// width, the index of the first row held) and rows of little-endian f32. Row i of the file is the
/// transition added `first + i`-th since the run started.
pub struct ReplayFile<'a> {
    path: &'a Path,
    width: usize,
}

impl<'a> ReplayFile<'a> {
    /// The file in run directory `dir` for rows of `width` numbers.
    pub fn new(dir: &'a Path, width: usize) -> Self {
        Self { path: dir, width }
    }

    fn file_path(&self) -> std::path::PathBuf {
        self.path.join(names::REPLAY)
    }

    /// The first row's index and the number of whole rows held, if the file exists.
    fn extent(&self, file: &mut File) -> Result<(u64, u64)> {
        let path = self.file_path();
        let len = file.metadata().map_err(Error::io("read", &path))?.len();
        if len < HEADER {
            return Err(Error::Checkpoint(format!(
                "{} is not a usable replay file: it holds {len} bytes, too few for its {HEADER}-byte header",
                path.display()
            )));
        }
        let mut head = [0u8; HEADER as usize];
        file.read_exact(&mut head).map_err(Error::io("read", &path))?;
        let width = u64::from_le_bytes(head[8..16].try_into().expect("eight bytes"));
        if &head[..8] != MAGIC || width != self.width as u64 {
            return Err(Error::Checkpoint(format!(
                "{} is not this run's replay file (rows of {width} values where the run has {})",
                path.display(),
                self.width
            )));
        }
        let first = u64::from_le_bytes(head[16..24].try_into().expect("eight bytes"));
        Ok((first, (len - HEADER) / (4 * self.width as u64)))
    }

    fn row_bytes(rows: &[f32]) -> Vec<u8> {
        rows.iter().flat_map(|x| x.to_le_bytes()).collect()
    }

    fn write_whole(&self, first: u64, rows: &[u8]) -> Result<()> {
        let mut bytes = Vec::with_capacity(HEADER as usize + rows.len());
        bytes.extend_from_slice(MAGIC);
        bytes.extend_from_slice(&(self.width as u64).to_le_bytes());
        bytes.extend_from_slice(&first.to_le_bytes());
        bytes.extend_from_slice(rows);
        write_atomic(&self.file_path(), &bytes)
    }

    /// Save the rows added since the last checkpoint: `rows` are the transitions from index
    /// `from` to `added`; `saved` is the `added` of the last checkpoint, whose rows stay readable
    /// until this checkpoint's state is in place. The file is cut back to `saved` first (rows a
    /// stopped run appended after it); it is rewritten from the oldest row the last checkpoint
    /// needs only when it would grow past twice the ring.
    pub fn save(&self, saved: u64, from: u64, rows: &[f32], capacity: usize) -> Result<()> {
        let path = self.file_path();
        let new = Self::row_bytes(rows);
        let row = 4 * self.width as u64;
        let existing = match crate::files::update(&path) {
            Ok(mut f) => Some((self.extent(&mut f)?, f)),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
            Err(e) => return Err(Error::io("open", &path)(e)),
        };
        let Some(((first, _), mut file)) =
            existing.filter(|((first, held), _)| from == saved && *first <= saved && first + held >= saved)
        else {
            return self.write_whole(from, &new);
        };
        let keep = saved - first;
        if keep + (rows.len() / self.width) as u64 <= 2 * capacity as u64 {
            file.set_len(HEADER + keep * row).map_err(Error::io("write", &path))?;
            file.seek(SeekFrom::End(0)).map_err(Error::io("write", &path))?;
            file.write_all(&new).map_err(Error::io("write", &path))?;
            return file.sync_data().map_err(Error::io("write", &path));
        }
        // What the last checkpoint's ring holds, then the new rows.
        let oldest = saved.saturating_sub(capacity as u64).max(first);
        let mut bytes = vec![0u8; ((saved - oldest) * row) as usize];
        file.seek(SeekFrom::Start(HEADER + (oldest - first) * row)).map_err(Error::io("read", &path))?;
        file.read_exact(&mut bytes).map_err(Error::io("read", &path))?;
        bytes.extend_from_slice(&new);
        self.write_whole(oldest, &bytes)
    }

    /// The rows of transitions `from..to`.
    pub fn read(&self, from: u64, to: u64) -> Result<Vec<f32>> {
        let path = self.file_path();
        if from == to {
            return Ok(Vec::new());
        }
        let (mut file, _) = crate::files::open(&path).map_err(|e| match e.kind() {
            std::io::ErrorKind::NotFound => Error::Checkpoint(format!(
                "{} is missing where its checkpoint needs transitions {from}..{to}; it was moved or removed since",
                path.display()
            )),
            _ => Error::io("open the replay buffer's file", &path)(e),
        })?;
        let (first, held) = self.extent(&mut file)?;
        if from < first || to > first + held {
            return Err(Error::Checkpoint(format!(
                "{} holds transitions {first}..{} where the checkpoint needs {from}..{to}",
                path.display(),
                first + held
            )));
        }
        let row = 4 * self.width as u64;
        let mut bytes = vec![0u8; ((to - from) * row) as usize];
        file.seek(SeekFrom::Start(HEADER + (from - first) * row)).map_err(Error::io("read", &path))?;
        file.read_exact(&mut bytes).map_err(Error::io("read", &path))?;
        Ok(bytes.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect())
    }
}

/// A checksum of the transitions a replay ring holds, kept as they are added: the wrapping sum
/// over the rows held of FNV-1a (64 bits) of each row's index then its little-endian values, so
/// a row that changed, moved or went missing in `replay.bin` changes it. A checkpoint records it
/// (under `replay.bin` in its checksums) for the rows it needs.
#[derive(Debug, Clone)]
pub struct ReplaySum {
    capacity: usize,
    hashes: VecDeque<u64>,
    sum: u64,
}

impl ReplaySum {
    /// Nothing held yet, in a ring of `capacity` transitions.
    pub fn new(capacity: usize) -> Self {
        Self { capacity, hashes: VecDeque::new(), sum: 0 }
    }

    /// The sum of a ring of `capacity` holding `rows` (each `width` wide), the first of them
    /// transition `first`.
    pub fn of(capacity: usize, first: u64, rows: &[f32], width: usize) -> Self {
        let mut sum = Self::new(capacity);
        sum.add(first, rows, width);
        sum
    }

    /// Add `rows`, the first of them transition `first`; the oldest leave past the capacity.
    pub fn add(&mut self, first: u64, rows: &[f32], width: usize) {
        for (i, row) in rows.chunks_exact(width).enumerate() {
            let bytes = (first + i as u64).to_le_bytes().into_iter().chain(row.iter().flat_map(|x| x.to_le_bytes()));
            let hash = bytes.fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3));
            self.hashes.push_back(hash);
            self.sum = self.sum.wrapping_add(hash);
            if self.hashes.len() > self.capacity {
                let gone = self.hashes.pop_front().expect("more than the capacity");
                self.sum = self.sum.wrapping_sub(gone);
            }
        }
    }

    /// The sum in hex.
    pub fn hex(&self) -> String {
        format!("{:016x}", self.sum)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows(from: u64, to: u64) -> Vec<f32> {
        (from..to).flat_map(|i| [i as f32, -(i as f32)]).collect()
    }

    #[test]
    fn appends_cut_back_to_the_last_checkpoint_and_compact_past_twice_the_ring() {
        let dir = tempfile::tempdir().unwrap();
        let file = ReplayFile::new(dir.path(), 2);
        let cap = 4;
        file.save(0, 0, &rows(0, 3), cap).unwrap();
        // A stopped run appended rows 3..5 after that checkpoint without a state naming them.
        file.save(3, 3, &rows(3, 5), cap).unwrap();
        // Resumed from the checkpoint at 3, it saves 3..6: the stray rows go.
        file.save(3, 3, &rows(3, 6), cap).unwrap();
        assert_eq!(file.read(0, 6).unwrap(), rows(0, 6));
        let len = |d: &Path| std::fs::metadata(d.join(names::REPLAY)).unwrap().len();
        assert_eq!(len(dir.path()), HEADER + 6 * 8);
        // Past 2 × 4 rows: only what the checkpoint at 6 holds (2..6) stays, then 6..9.
        file.save(6, 6, &rows(6, 9), cap).unwrap();
        assert_eq!(len(dir.path()), HEADER + 7 * 8);
        assert_eq!(file.read(2, 9).unwrap(), rows(2, 9));
        let err = file.read(1, 9).unwrap_err().to_string();
        assert!(err.contains("2..9") && err.contains("1..9"), "{err}");
        // Staged rows that start after the last checkpoint's end start the file again.
        file.save(9, 20, &rows(20, 24), cap).unwrap();
        assert_eq!(file.read(20, 24).unwrap(), rows(20, 24));
        // The ring's sum is the sum of the rows it holds, whichever way they came.
        let mut kept = ReplaySum::new(cap);
        kept.add(0, &rows(0, 5), 2);
        kept.add(5, &rows(5, 9), 2);
        assert_eq!(kept.hex(), ReplaySum::of(cap, 5, &rows(5, 9), 2).hex());
        assert_ne!(kept.hex(), ReplaySum::of(cap, 4, &rows(5, 9), 2).hex(), "rows moved");
        let mut edited = rows(5, 9);
        edited[3] = f32::from_bits(edited[3].to_bits() ^ 1);
        assert_ne!(kept.hex(), ReplaySum::of(cap, 5, &edited, 2).hex(), "a value changed");
        // Another width is not this run's file.
        assert!(ReplayFile::new(dir.path(), 3).read(20, 21).is_err());
    }
}
