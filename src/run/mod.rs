//! The run directory: `config.toml`, `metrics.csv` (a row per round), `log.jsonl`,
//! `schedule.csv` (the schedule's increments) and the final checkpoint. Plots and tables are made
//! from these files, never from memory of the run.

pub mod checkpoint;
pub mod progress;

use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::config::TrainConfig;
use crate::error::{Error, Result};
use crate::schedule::Increment;

/// One finished round (training episode) as it is written to `metrics.csv`.
#[derive(Debug, Clone, PartialEq)]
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
    /// Environment steps over all copies when the round ended.
    pub env_steps: u64,
    /// The best return of each skill so far (this round included), `None` before its first.
    pub max_returns: Vec<Option<f64>>,
}

/// A run's folder and its open output files.
pub struct RunDir {
    /// The folder.
    pub path: PathBuf,
    metrics: BufWriter<File>,
    log: BufWriter<File>,
    schedule: BufWriter<File>,
}

/// Write `contents` to `path` through a temporary file and a rename, so a reader never sees half.
pub fn write_atomic(path: &Path, contents: &[u8]) -> Result<()> {
    let tmp = path.with_extension(format!("{}.tmp", path.extension().and_then(|e| e.to_str()).unwrap_or("")));
    std::fs::write(&tmp, contents).map_err(Error::io("write", &tmp))?;
    std::fs::rename(&tmp, path).map_err(Error::io("rename into place", path))
}

/// The default run folder `runs/<env>__<method>__<seed>__<UTC time>`.
pub fn default_dir(cfg: &TrainConfig) -> PathBuf {
    let method = format!("{:?}", cfg.method).to_lowercase();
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
        write_atomic(&path.join("config.toml"), cfg.to_toml().as_bytes())?;
        let open = |name: &str| -> Result<BufWriter<File>> {
            let p = path.join(name);
            let f = OpenOptions::new().create(true).append(true).open(&p).map_err(Error::io("open", &p))?;
            Ok(BufWriter::new(f))
        };
        let mut run = Self {
            path: path.to_path_buf(),
            metrics: open("metrics.csv")?,
            log: open("log.jsonl")?,
            schedule: open("schedule.csv")?,
        };
        let skills = (0..cfg.max_skills).map(|k| format!(",max_return_{k}")).collect::<String>();
        let header = format!(
            "episode,copy,skill,n_skills,env_return,length,log_q,disc_accuracy,diverse1,diverse2,env_steps{skills}\n"
        );
        run.write(Stream::Metrics, &header)?;
        run.write(Stream::Schedule, "episode,n_before,n_after\n")?;
        Ok(run)
    }

    /// An error when `path` already holds a run.
    pub fn check_free(path: &Path) -> Result<()> {
        if path.join("config.toml").exists() || path.join("metrics.csv").exists() {
            return Err(Error::Config(format!(
                "{} already holds a run; pass another --out or move that run away first",
                path.display()
            )));
        }
        Ok(())
    }

    fn write(&mut self, stream: Stream, text: &str) -> Result<()> {
        let (w, name) = match stream {
            Stream::Metrics => (&mut self.metrics, "metrics.csv"),
            Stream::Log => (&mut self.log, "log.jsonl"),
            Stream::Schedule => (&mut self.schedule, "schedule.csv"),
        };
        w.write_all(text.as_bytes()).map_err(Error::io("write", self.path.join(name)))
    }

    /// Append a round to `metrics.csv`.
    pub fn round(&mut self, r: &Round) -> Result<()> {
        let d2 = r.diverse2.map(|v| v.to_string()).unwrap_or_default();
        let maxes: String =
            r.max_returns.iter().map(|m| format!(",{}", m.map(|v| v.to_string()).unwrap_or_default())).collect();
        let line = format!(
            "{},{},{},{},{},{},{},{},{},{},{}{}\n",
            r.episode,
            r.copy,
            r.skill,
            r.n_skills,
            r.env_return,
            r.length,
            r.log_q,
            r.disc_accuracy,
            r.diverse1,
            d2,
            r.env_steps,
            maxes
        );
        self.write(Stream::Metrics, &line)
    }

    /// Append an increment to `schedule.csv`.
    pub fn increment(&mut self, inc: &Increment) -> Result<()> {
        self.write(Stream::Schedule, &format!("{},{},{}\n", inc.episode, inc.from, inc.to))
    }

    /// Append one JSON object to `log.jsonl`.
    pub fn log(&mut self, value: &serde_json::Value) -> Result<()> {
        self.write(Stream::Log, &format!("{value}\n"))
    }

    /// Push everything written so far to disk.
    pub fn flush(&mut self) -> Result<()> {
        for (w, name) in
            [(&mut self.metrics, "metrics.csv"), (&mut self.log, "log.jsonl"), (&mut self.schedule, "schedule.csv")]
        {
            w.flush().map_err(Error::io("write", self.path.join(name)))?;
        }
        Ok(())
    }
}

#[derive(Clone, Copy)]
enum Stream {
    Metrics,
    Log,
    Schedule,
}
