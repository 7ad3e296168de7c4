//! `iterdiayn-gpu train`: settings checked, the device chosen, run directories made, then the
//! training loop.

use std::path::Path;

use crate::cli::TrainArgs;
use crate::config::TrainConfig;
use crate::device::{self, Device};
use crate::error::{Error, Result};
use crate::run::checkpoint::Absent;
use crate::run::names;
use crate::run::{self, signals, RunDir};

/// `iterdiayn-gpu train`.
pub fn train(args: &TrainArgs) -> Result<()> {
    if let Some(dir) = &args.resume {
        return resume(&args.cfg, dir);
    }
    start(&args.cfg)
}

/// Check `cfg`, choose its device, make its run directories and train them (as `train` does,
/// and `finetune` once it has set the fine-tune up).
pub(crate) fn start(cfg: &TrainConfig) -> Result<()> {
    cfg.validate()?;
    // Catch an environment this build lacks before anything is written.
    cfg.env.spec(cfg.env_options())?;
    let (device, why) = device::resolve(cfg.device)?;
    check_memory(cfg)?;
    let paths = run::run_dirs(cfg);
    // Refuse before anything is made: no run directory is left half-made by another's refusal.
    for path in &paths {
        RunDir::check_free(path)?;
    }
    eprintln!("device: {why}");
    signals::install();
    train_fresh((0..cfg.runs).map(|p| cfg.for_run(p)).collect(), &device, &why, &paths)
}

/// Make the run folders `paths` of `runs` and train them side by side on `device`; runs that
/// fail before their first round leave nothing behind. Each folder is named when done.
pub(crate) fn train_fresh(
    runs: Vec<TrainConfig>,
    device: &Device,
    why: &str,
    paths: &[std::path::PathBuf],
) -> Result<()> {
    let started = (|| {
        let mut dirs = Vec::with_capacity(paths.len());
        for (path, cfg) in paths.iter().zip(&runs) {
            dirs.push(RunDir::create(path, cfg)?);
        }
        for dir in &mut dirs {
            dir.log(&serde_json::json!({ "event": "device", "device": why }))?;
        }
        crate::on_device!(device, be => crate::train::train_runs(runs, be, &mut dirs).map(drop))
    })();
    if started.is_err() {
        for path in paths {
            run::discard_if_unstarted(path);
        }
    }
    started?;
    for path in paths {
        eprintln!("done: {}", path.display());
    }
    Ok(())
}

/// Memory the run needs for its replay buffer, networks and environment copies, in bytes, by
/// part. The copies' share is an upper estimate (a MuJoCo model and data, or a rapier world).
fn memory_needed(cfg: &TrainConfig) -> Result<[(&'static str, f64); 3]> {
    let spec = cfg.env.spec(cfg.env_options())?;
    let (o, a, k, h) = (spec.obs_dim() as f64, spec.act_dim() as f64, cfg.max_skills as f64, cfg.hidden as f64);
    let disc_in = cfg.agent_config(&spec)?.disc_width() as f64;
    let runs = cfg.runs as f64;
    let replay = runs * cfg.buffer_size as f64 * (2.0 * o + a + 2.0) * 4.0;
    // Weights of actor, twin critics, their targets and the discriminator.
    let actor = (o + k) * h + h * h + h * 2.0 * a;
    let critic = 2.0 * ((o + k + a) * h + h * h + h);
    let disc = disc_in * h + h * h + h * k;
    // Weights, gradients and two Adam moments each (targets: weights only), and a batch's
    // activations.
    let weights = 4.0 * (4.0 * (actor + critic + disc) + critic) * runs;
    let activations = 4.0 * 40.0 * cfg.batch as f64 * h * runs;
    let copies = runs * cfg.envs as f64 * 512.0 * 1024.0;
    Ok([("replay buffer", replay), ("networks", weights + activations), ("environment copies", copies)])
}

/// Refuse a run that cannot fit in this machine's available memory, before anything is made.
pub(crate) fn check_memory(cfg: &TrainConfig) -> Result<()> {
    let Some(available) = available_memory() else { return Ok(()) };
    let parts = memory_needed(cfg)?;
    let total: f64 = parts.iter().map(|(_, b)| b).sum();
    if total <= available as f64 {
        return Ok(());
    }
    let gb = |b: f64| format!("{:.1} GB", b / 1e9);
    let list: Vec<String> = parts.iter().map(|(what, b)| format!("{what} {}", gb(*b))).collect();
    Err(Error::Config(format!(
        "this run needs about {} of memory ({}) and this machine has {} available; lower --buffer-size, --hidden, --envs or --runs",
        gb(total),
        list.join(", "),
        gb(available as f64)
    )))
}

/// The memory the kernel says is available (Linux's MemAvailable), if it says.
fn available_memory() -> Option<u64> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// `iterdiayn-gpu train --resume DIR`: `cfg` is the run's config.toml with the flags given over it.
fn resume(cfg: &TrainConfig, dir: &Path) -> Result<()> {
    let path = dir.join(names::CONFIG);
    let saved = TrainConfig::load(&path)?;
    // A value the run could not have been made with (config.toml edited by hand) is said as
    // itself, with the file it is in, not as a change.
    saved.validate_in(crate::config::Pool::Unknown).map_err(|e| match e {
        Error::Config(why) => Error::Config(format!("{}: {why}", path.display())),
        other => other,
    })?;
    let changed = crate::config::roles::fixed_changes(&saved, cfg, |was, now| format!("{was} → {now}"));
    if !changed.is_empty() {
        return Err(Error::Config(format!(
            "--resume continues the run as it was set up, but {} {} from it; only --episodes, --device, --env-threads, --log-every, --checkpoint-every and --no-tensorboard may change",
            changed.join(", "),
            if changed.len() == 1 { "differs" } else { "differ" }
        )));
    }
    // Said before the checkpoint is looked at, which another process may be writing.
    drop(crate::run::RunLock::take(dir)?);
    match Absent::in_folder(dir) {
        Some(Absent::Both) => {
            return Err(Error::Checkpoint(format!("{}; train it again from the start", Absent::Both.sentence(dir))))
        }
        Some(absent) => return Err(Error::Checkpoint(absent.sentence(dir))),
        None => {}
    }
    crate::train::check_resumable(cfg, dir, &path)?;
    let (device, why) = device::resolve(cfg.device)?;
    eprintln!("device: {why}");
    signals::install();
    crate::on_device!(&device, be => drop(crate::train::resume(cfg, be, dir, &path)?));
    eprintln!("done: {}", dir.display());
    Ok(())
}
