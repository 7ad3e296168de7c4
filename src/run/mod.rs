//! The run directory: `config.toml`, `metrics.csv` (a row per round), `log.jsonl`,
//! `schedule.csv` (the schedule's increments) and the final checkpoint. Plots and tables are made
//! from these files, never from memory of the run.

pub mod checkpoint;
pub mod tables;
pub mod progress;
pub mod provenance;
pub mod resume;
pub mod signals;
pub mod snapshot;
pub mod tensorboard;

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::config::TrainConfig;
use crate::error::{Error, Result};
use crate::schedule::Increment;
use tensorboard::EventWriter;

/// One finished round (training episode) as it is written to `metrics.csv`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Round {
    /// Round number, from 1, over all copies in step-then-copy order.
    pub episode: usize,
    /// The copy that ran it.
    pub copy: usize,
    /// The episode's skill z.
    pub skill: usize,
    /// n when the episode's skill was sampled.
    pub n_skills: usize,
    /// Sum of the environment's rewards.
    pub env_return: f64,
    /// Steps.
    pub length: usize,
    /// Mean log q(z|s') over the episode's steps.
    pub log_q: f64,
    /// Fraction of steps where argmax q(·|s') = z.
    pub disc_accuracy: f64,
    /// The Diverse1 metric under the run's rules.
    pub diverse1: f64,
    /// The Diverse2 metric (computed only by the diverse2 method).
    pub diverse2: Option<f64>,
    /// The published code's "Running logq(z|s)" after this round (reference rules): an
    /// exponential average (0.99) over rounds of each round's mean, over its steps, of
    /// −(discriminator loss) of the step's updates (0 for a step without one).
    pub running_log_q: Option<f64>,
    /// Environment steps over all copies when the round ended.
    pub env_steps: u64,
    /// Distinct 1 m ground cells the run's copies had stood in when the round ended.
    #[serde(default)]
    pub coverage: usize,
    /// The best return of each skill so far (this round included), `None` before its first.
    pub max_returns: Vec<Option<f64>>,
}

/// The names of a run folder's files, the one place they are spelled.
pub mod names {
    /// Every setting of the run.
    pub const CONFIG: &str = "config.toml";
    /// What made the run.
    pub const PROVENANCE: &str = "provenance.toml";
    /// A row per round.
    pub const METRICS: &str = "metrics.csv";
    /// The run's diary, a JSON object per line.
    pub const LOG: &str = "log.jsonl";
    /// A row per increment of the skill schedule.
    pub const SCHEDULE: &str = "schedule.csv";
    /// The replay buffer's transitions.
    pub const REPLAY: &str = "replay.bin";
    /// The checkpoint's state, for people and tools.
    pub const CHECKPOINT_STATE: &str = "checkpoint.json";
    /// The checkpoint's weights and moments, its state in the header.
    pub const CHECKPOINT_WEIGHTS: &str = "checkpoint.safetensors";
}

/// Sizes of the run directory's files when a checkpoint was written: a resumed run cuts them
/// back to these, so what a stopped run wrote after its checkpoint is written again, the same.
/// `log.jsonl` is the run's diary and is not cut: it keeps what the stopped run logged, then a
/// `resume` event.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub struct FileLengths {
    /// `metrics.csv`.
    pub metrics: u64,
    /// `schedule.csv`.
    pub schedule: u64,
}

/// Whether a run folder writes TensorBoard events, and from where.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Events {
    /// None (`--no-tensorboard`).
    Off,
    /// A new run's, from its first step.
    New,
    /// A resumed run's, from the environment step it goes on from.
    ResumedAt(u64),
}

impl Events {
    /// `cfg`'s choice, for a run resumed at `resumed_at` (None for a new run).
    fn of(cfg: &TrainConfig, resumed_at: Option<u64>) -> Self {
        match (cfg.no_tensorboard, resumed_at) {
            (true, _) => Self::Off,
            (false, None) => Self::New,
            (false, Some(step)) => Self::ResumedAt(step),
        }
    }
}

/// A run folder held by the process that trains the run in it, for as long as it trains it: a
/// second process that would train the same run (a second `train --resume`, two grids over one
/// folder) is refused while the first holds it, where the two had written their rounds into one
/// `metrics.csv` and their checkpoints over each other's. An advisory lock on the folder itself
/// (no file is added to it), which ends with the process however it ends.
pub struct RunLock {
    /// The folder, open while it is held (none where the filesystem keeps no locks).
    _folder: Option<File>,
}

impl RunLock {
    /// Hold the existing folder `dir`, or say that another process holds it. Where the
    /// filesystem keeps no such locks (some network ones keep none, or emulate them with locks
    /// that take only a file open for writing), the run is trained unheld, as it was before
    /// there were locks.
    pub fn take(dir: &Path) -> Result<Self> {
        use std::os::fd::AsRawFd;
        let folder = File::open(dir).map_err(Error::io("open", dir))?;
        // SAFETY: flock on a descriptor this function owns; nothing else is passed.
        if unsafe { libc::flock(folder.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } == 0 {
            return Ok(Self { _folder: Some(folder) });
        }
        let e = std::io::Error::last_os_error();
        match e.raw_os_error() {
            Some(libc::EWOULDBLOCK) => Err(Error::Config(format!(
                "{} is being trained by another process now; wait for it to end, or stop it, before training it here",
                dir.display()
            ))),
            Some(libc::ENOLCK | libc::EOPNOTSUPP | libc::EINVAL | libc::EBADF) => Ok(Self { _folder: None }),
            _ => Err(Error::io("hold", dir)(e)),
        }
    }
}

/// A run's folder and its open output files.
pub struct RunDir {
    /// The folder.
    pub path: PathBuf,
    metrics: BufWriter<File>,
    log: BufWriter<File>,
    schedule: BufWriter<File>,
    /// Whether `metrics.csv` has a coverage column (a run begun by a build without one, resumed,
    /// goes on without it).
    coverage_column: bool,
    /// Bytes in `metrics.csv` and `schedule.csv`, written or not yet flushed.
    lengths: FileLengths,
    /// The TensorBoard event file, unless `--no-tensorboard`.
    events: Option<EventWriter>,
    /// The folder held while the run trains.
    _held: RunLock,
}

/// Write `contents` to `path` through a temporary file and a rename, so a reader never sees half.
/// Only a regular file at `path` is replaced: the rename would replace whatever has the name, a
/// symbolic link itself or a device (`table --csv /dev/null`, run as root, made /dev/null a file).
/// The temporary file has a hidden name of this program's own, so a user's `table.csv.tmp`
/// beside `--csv table.csv` is not written over, and it is the same name at every write of a
/// file, so one left by a killed write is taken up by the next.
pub fn write_atomic(path: &Path, contents: &[u8]) -> Result<()> {
    crate::files::replaceable(path).map_err(Error::io("write", path))?;
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = crate::files::folder_of(path).join(format!(".{name}.iterdiayn-gpu.tmp"));
    // Refused writes name the file asked for: the temporary one is this function's own.
    let written = crate::files::write(&tmp, contents)
        .map_err(Error::io("write", path))
        .and_then(|()| std::fs::rename(&tmp, path).map_err(Error::io("rename into place", path)));
    if written.is_err() {
        // A full disk leaves no half file behind.
        let _ = std::fs::remove_file(&tmp);
    }
    written
}

/// The files a run writes into its folder.
const RUN_FILES: &[&str] = &[
    names::CONFIG,
    names::PROVENANCE,
    names::METRICS,
    names::LOG,
    names::SCHEDULE,
    names::REPLAY,
    names::CHECKPOINT_STATE,
    names::CHECKPOINT_WEIGHTS,
];

/// The refusal of `dir` where a run's folder is asked for and `dir` has no `config.toml`: a file
/// (one of a run's, as a rule) and nothing at all are said as such.
pub fn not_a_run_folder(dir: &Path) -> Error {
    Error::Config(
        no_folder_at(dir).unwrap_or_else(|| format!("{} is not a run folder: it has no config.toml", dir.display())),
    )
}

/// Why `dir`, given where a run's folder is asked for, is none: a file, or nothing there. None
/// where it is a folder.
pub fn no_folder_at(dir: &Path) -> Option<String> {
    if dir.is_file() {
        let folder = crate::files::folder_of(dir);
        return Some(format!("{} is a file: a run is named by its folder (here {})", dir.display(), folder.display()));
    }
    (!dir.exists()).then(|| format!("there is no run folder at {}", dir.display()))
}

/// Whether `name` is a file a run writes (its TensorBoard event files included).
pub fn is_run_file(name: &str) -> bool {
    RUN_FILES.contains(&name) || name.starts_with("events.out.tfevents.")
}

/// Remove the run in `path` if it never got going: no checkpoint and no round in `metrics.csv`.
/// Only the run's own files go, then the folder if that leaves it empty; a run with anything
/// to keep is left as it is, and so is a folder that another process holds (a run it has just
/// begun). Whether it was removed.
pub fn discard_if_unstarted(path: &Path) -> bool {
    let _held = match RunLock::take(path) {
        Ok(held) => held,
        Err(Error::Io { source, .. }) if source.kind() == std::io::ErrorKind::NotFound => return true,
        Err(_) => return false,
    };
    let rounds = crate::files::read_text(path.join(names::METRICS)).map_or(0, |m| m.lines().count().saturating_sub(1));
    if rounds > 0 || path.join(names::CHECKPOINT_WEIGHTS).exists() {
        return false;
    }
    for entry in std::fs::read_dir(path).into_iter().flatten().flatten() {
        if entry.file_name().to_str().is_some_and(is_run_file) {
            let _ = std::fs::remove_file(entry.path());
        }
    }
    let _ = std::fs::remove_dir(path);
    true
}

/// The default run folder `runs/<env>__<method>__<seed>__<UTC time>`.
pub fn default_dir(cfg: &TrainConfig) -> PathBuf {
    let method = match &cfg.finetune {
        Some(ft) if ft.from_scratch => format!("scratch-{}", ft.skill),
        Some(ft) => format!("finetune-{}", ft.skill),
        None => cfg.method.name().to_string(),
    };
    PathBuf::from("runs").join(format!("{}__{}__{}__{}", cfg.env, method, cfg.seed, utc_stamp()))
}

/// The folder of each run `cfg` trains: `--out` itself for one run, `--out/seed-<seed>` for each
/// of several, and the default folder of each run's seed without `--out`.
pub fn run_dirs(cfg: &TrainConfig) -> Vec<PathBuf> {
    (0..cfg.runs)
        .map(|p| {
            let run = cfg.for_run(p);
            match &cfg.out {
                Some(out) if cfg.runs > 1 => out.join(format!("seed-{}", run.seed)),
                Some(out) => out.clone(),
                None => default_dir(&run),
            }
        })
        .collect()
}

fn utc_stamp() -> String {
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
    let (days, rem) = (secs / 86_400, secs % 86_400);
    // Civil date from days since 1970-01-01 (Howard Hinnant's algorithm).
    let z = days as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!("{y:04}{m:02}{d:02}-{:02}{:02}{:02}", rem / 3600, rem % 3600 / 60, rem % 60)
}

impl RunDir {
    /// Make the run folder and write `config.toml`. A folder that already holds a run is
    /// refused, so no run's data is ever overwritten.
    pub fn create(path: &Path, cfg: &TrainConfig) -> Result<Self> {
        Self::check_free(path)?;
        std::fs::create_dir_all(path).map_err(Error::io("create the run directory", path))?;
        let held = RunLock::take(path)?;
        // Another process may have begun a run there since the first look, and ended it.
        Self::check_free(path)?;
        write_atomic(&path.join(names::CONFIG), cfg.to_toml().as_bytes())?;
        let mut run = Self::open(path, FileLengths::default(), Events::of(cfg, None), held)?;
        run.write(Stream::Metrics, &tables::header(cfg.max_skills))?;
        run.write(Stream::Schedule, tables::SCHEDULE_HEADER)?;
        // The headers are on disk from the start.
        run.flush()?;
        Ok(run)
    }

    /// Open the files of a run folder for appending, `metrics.csv` and `schedule.csv` cut back
    /// to `lengths` (what a checkpoint recorded), and a new TensorBoard event file unless `events`
    /// is off.
    fn open(path: &Path, lengths: FileLengths, events: Events, held: RunLock) -> Result<Self> {
        let cut_since = |p: &Path, held: u64, len: u64| {
            let why = format!("holds {held} bytes where its checkpoint counted {len}; it was cut or replaced since");
            Error::Checkpoint(format!("{} {why}", p.display()))
        };
        // Each counted file is checked before any is cut back to its count, so that a refusal
        // leaves every file as it was (the rows after the checkpoint included).
        for (name, len) in [(names::METRICS, lengths.metrics), (names::SCHEDULE, lengths.schedule)] {
            let p = path.join(name);
            let held = match std::fs::metadata(&p) {
                Ok(m) => m.len(),
                Err(e) if e.kind() == std::io::ErrorKind::NotFound && len == 0 => continue,
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                    return Err(Error::Checkpoint(format!(
                        "{} is missing where its checkpoint counted {len} bytes; it was moved or removed since",
                        p.display()
                    )))
                }
                Err(e) => return Err(Error::io("read", &p)(e)),
            };
            if held < len {
                return Err(cut_since(&p, held, len));
            }
        }
        let open = |name: &str, len: Option<u64>| -> Result<(BufWriter<File>, u64)> {
            let p = path.join(name);
            let f = crate::files::append(&p).map_err(Error::io("open", &p))?;
            let held = f.metadata().map_err(Error::io("read", &p))?.len();
            let Some(len) = len else { return Ok((BufWriter::new(f), held)) };
            if held < len {
                return Err(cut_since(&p, held, len));
            }
            if held > len {
                f.set_len(len).map_err(Error::io("write", &p))?;
            }
            Ok((BufWriter::new(f), held.min(len)))
        };
        let (metrics, m) = open(names::METRICS, Some(lengths.metrics))?;
        let (log, _) = open(names::LOG, None)?;
        let (schedule, s) = open(names::SCHEDULE, Some(lengths.schedule))?;
        let lengths = FileLengths { metrics: m, schedule: s };
        let events = match events {
            Events::Off => None,
            Events::New => Some(EventWriter::create(path, None)?),
            Events::ResumedAt(step) => Some(EventWriter::create(path, Some(step))?),
        };
        // A new file's header is written after this; an existing one says what its rows hold.
        let mut header = String::new();
        if let Ok((file, _)) = crate::files::open(&path.join(names::METRICS)) {
            let _ = std::io::BufRead::read_line(&mut std::io::BufReader::new(file), &mut header);
        }
        let coverage_column = header.is_empty() || header.trim_end().split(',').any(|c| c == "coverage");
        Ok(Self { path: path.to_path_buf(), metrics, log, schedule, coverage_column, lengths, events, _held: held })
    }

    /// The folder of a run being resumed from a checkpoint that recorded its files at `lengths`
    /// and its environment steps at `env_steps`: what the run wrote after that checkpoint is
    /// cut away, to be written again (TensorBoard is told to drop it too).
    /// `held` is the folder as [`RunLock::take`] held it before the checkpoint was read.
    pub fn reopen(path: &Path, lengths: FileLengths, env_steps: u64, cfg: &TrainConfig, held: RunLock) -> Result<Self> {
        Self::open(path, lengths, Events::of(cfg, Some(env_steps)), held)
    }

    /// The lengths of `metrics.csv` and `schedule.csv` as written so far.
    pub fn lengths(&self) -> FileLengths {
        self.lengths
    }

    /// An error when `path` already holds a run.
    pub fn check_free(path: &Path) -> Result<()> {
        if path.exists() && !path.is_dir() {
            return Err(Error::Config(format!(
                "{} is a file, not a folder; pass a new or empty folder as --out",
                path.display()
            )));
        }
        if path.join(names::CONFIG).exists() || path.join(names::METRICS).exists() {
            return Err(Error::Config(format!(
                "{} already holds a run; pass another --out or move that run away first",
                path.display()
            )));
        }
        // A run's files among others' would be mistaken for theirs, and theirs for the run's.
        if std::fs::read_dir(path).is_ok_and(|mut entries| entries.next().is_some()) {
            return Err(Error::Config(format!(
                "{} holds files but no run; pass a new or empty folder as --out",
                path.display()
            )));
        }
        Ok(())
    }

    fn write(&mut self, stream: Stream, text: &str) -> Result<()> {
        let mut uncounted = 0;
        let (w, name, len) = match stream {
            Stream::Metrics => (&mut self.metrics, names::METRICS, &mut self.lengths.metrics),
            Stream::Log => (&mut self.log, names::LOG, &mut uncounted),
            Stream::Schedule => (&mut self.schedule, names::SCHEDULE, &mut self.lengths.schedule),
        };
        *len += text.len() as u64;
        w.write_all(text.as_bytes()).map_err(Error::io("write", self.path.join(name)))
    }

    /// Append a round to `metrics.csv`.
    pub fn round(&mut self, r: &Round) -> Result<()> {
        let line = tables::row(r, self.coverage_column);
        self.write(Stream::Metrics, &line)?;
        if let Some(events) = &mut self.events {
            let mut values = vec![
                ("charts/episodic_return", r.env_return),
                ("charts/episodic_length", r.length as f64),
                ("charts/episode_n_skills", r.n_skills as f64),
                ("rounds/skill", r.skill as f64),
                ("rounds/log_q", r.log_q),
                ("rounds/disc_accuracy", r.disc_accuracy),
                ("rounds/diverse1", r.diverse1),
                ("rounds/coverage", r.coverage as f64),
            ];
            if let Some(d2) = r.diverse2 {
                values.push(("rounds/diverse2", d2));
            }
            if let Some(q) = r.running_log_q {
                values.push(("rounds/running_log_q", q));
            }
            events.scalars(r.env_steps, &values)?;
        }
        Ok(())
    }

    /// Append an increment to `schedule.csv`.
    pub fn increment(&mut self, inc: &Increment) -> Result<()> {
        self.write(Stream::Schedule, &tables::schedule_row(inc))
    }

    /// Append one JSON object to `log.jsonl`; a line of training figures (no `event`) also goes
    /// to TensorBoard, at its `env_steps`.
    pub fn log(&mut self, value: &serde_json::Value) -> Result<()> {
        self.write(Stream::Log, &format!("{value}\n"))?;
        let (Some(events), Some(step)) = (&mut self.events, value["env_steps"].as_u64()) else { return Ok(()) };
        if value.get("event").is_some() {
            return Ok(());
        }
        let values: Vec<(&str, f64)> =
            tensorboard::LOG_TAGS.iter().filter_map(|(key, tag)| value[*key].as_f64().map(|v| (*tag, v))).collect();
        events.scalars(step, &values)
    }

    /// Push everything written so far to disk.
    pub fn flush(&mut self) -> Result<()> {
        for (w, name) in
            [(&mut self.metrics, names::METRICS), (&mut self.log, names::LOG), (&mut self.schedule, names::SCHEDULE)]
        {
            w.flush().map_err(Error::io("write", self.path.join(name)))?;
        }
        match &mut self.events {
            Some(events) => events.flush(),
            None => Ok(()),
        }
    }
}

#[derive(Clone, Copy)]
enum Stream {
    Metrics,
    Log,
    Schedule,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_write_that_fails_leaves_no_temporary_file() {
        let dir = tempfile::tempdir().unwrap();
        // A folder where the file should go: the rename into place fails.
        let target = dir.path().join(names::CHECKPOINT_STATE);
        std::fs::create_dir(&target).unwrap();
        std::fs::write(target.join("inside"), "x").unwrap();
        assert!(write_atomic(&target, b"{}").is_err());
        let names: Vec<String> =
            std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into()).collect();
        assert_eq!(names, vec![names::CHECKPOINT_STATE.to_string()], "{names:?}");
    }

    #[test]
    fn a_write_into_place_replaces_a_file_but_not_a_link_a_pipe_or_a_folder() {
        use std::os::unix::fs::FileTypeExt;
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("table.csv");
        std::fs::write(&file, "old").unwrap();
        write_atomic(&file, b"new").unwrap();
        assert_eq!(std::fs::read(&file).unwrap(), b"new");
        let link = dir.path().join("link.csv");
        std::os::unix::fs::symlink(&file, &link).unwrap();
        let pipe = dir.path().join("pipe.csv");
        assert_eq!(unsafe { libc::mkfifo(std::ffi::CString::new(pipe.to_str().unwrap()).unwrap().as_ptr(), 0o600) }, 0);
        let folder = dir.path().join("folder.csv");
        std::fs::create_dir(&folder).unwrap();
        for (path, why) in [
            (&link, "it is a symbolic link"),
            (&pipe, "it is not a regular file"),
            (&folder, "it is not a regular file"),
        ] {
            let said = write_atomic(path, b"x").unwrap_err().to_string();
            assert!(said.starts_with(&format!("cannot write {}: {why}", path.display())), "{said}");
        }
        // Each left as it was, and the link's file too.
        assert!(std::fs::symlink_metadata(&link).unwrap().file_type().is_symlink());
        assert!(std::fs::symlink_metadata(&pipe).unwrap().file_type().is_fifo());
        assert!(folder.is_dir() && std::fs::read_dir(&folder).unwrap().next().is_none());
        assert_eq!(std::fs::read(&file).unwrap(), b"new");
        let left: Vec<String> =
            std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into()).collect();
        assert_eq!(left.len(), 4, "no temporary file is left: {left:?}");
    }

    #[test]
    fn a_run_folder_is_held_by_one_holder_at_a_time() {
        let dir = tempfile::tempdir().unwrap();
        let first = RunLock::take(dir.path()).unwrap();
        let said = RunLock::take(dir.path()).err().expect("held already").to_string();
        assert!(said.contains("is being trained by another process now"), "{said}");
        // Nothing another holds is discarded, and the hold adds no file to the folder.
        std::fs::write(dir.path().join(names::CONFIG), "").unwrap();
        assert!(!discard_if_unstarted(dir.path()));
        assert!(dir.path().join(names::CONFIG).exists());
        drop(first);
        assert!(RunLock::take(dir.path()).is_ok(), "free again once the holder lets go");
        assert!(discard_if_unstarted(dir.path()) && !dir.path().exists());
    }

    #[test]
    fn a_write_into_place_leaves_a_file_of_the_temporary_files_name_alone() {
        let dir = tempfile::tempdir().unwrap();
        let table = dir.path().join("table.csv");
        let users = dir.path().join("table.csv.tmp");
        std::fs::write(&users, "the user's own").unwrap();
        write_atomic(&table, b"rows").unwrap();
        assert_eq!(std::fs::read(&table).unwrap(), b"rows");
        assert_eq!(std::fs::read(&users).unwrap(), b"the user's own");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2, "no temporary file is left");
    }
}
