//! `iterdiayn-gpu train`: settings checked, the device chosen, run directories made, then the
//! training loop.

use std::path::Path;

use crate::backend::CpuBackend;
use crate::cli::TrainArgs;
use crate::config::TrainConfig;
use crate::device::{self, Device};
use crate::error::{Error, Result};
use crate::run::{self, signals, RunDir};

/// Settings a resumed run may change: none of them changes what the run computes.
const CHANGEABLE_ON_RESUME: &[&str] = &["episodes", "device", "env_threads", "log_every", "checkpoint_every", "out"];

/// `iterdiayn-gpu train`.
pub fn train(args: &TrainArgs) -> Result<()> {
    if let Some(dir) = &args.resume {
        return resume(&args.cfg, dir);
    }
    let cfg = &args.cfg;
    cfg.validate()?;
    // Catch a bad environment name before anything is written.
    iterdiayn_envs::spec(&cfg.env)?;
    let (device, why) = device::resolve(cfg.device)?;
    let paths = run::run_dirs(cfg);
    // Refuse before anything is made: no run directory is left half-made by another's refusal.
    for path in &paths {
        RunDir::check_free(path)?;
    }
    let mut dirs =
        paths.iter().enumerate().map(|(p, path)| RunDir::create(path, &cfg.for_run(p))).collect::<Result<Vec<_>>>()?;
    eprintln!("device: {why}");
    for dir in &mut dirs {
        dir.log(&serde_json::json!({ "event": "device", "device": why }))?;
    }
    signals::install();
    match device {
        Device::Cpu => drop(crate::train::train(cfg, CpuBackend::<f32>::new(), &mut dirs)?),
        #[cfg(feature = "gpu")]
        Device::Gpu(ctx) => drop(crate::train::train(cfg, crate::backend::gpu::GpuBackend::new(ctx), &mut dirs)?),
    }
    for path in &paths {
        eprintln!("done: {}", path.display());
    }
    Ok(())
}

/// `iterdiayn-gpu train --resume DIR`: `cfg` is the run's config.toml with the flags given over it.
fn resume(cfg: &TrainConfig, dir: &Path) -> Result<()> {
    let saved = TrainConfig::load(&dir.join("config.toml"))?;
    let table = |c: &TrainConfig| match toml::Value::try_from(c) {
        Ok(toml::Value::Table(t)) => t,
        _ => unreachable!("a TrainConfig is a table"),
    };
    let (was, now) = (table(&saved), table(cfg));
    let changed: Vec<String> = now
        .iter()
        .filter(|(k, v)| !CHANGEABLE_ON_RESUME.contains(&k.as_str()) && was.get(*k) != Some(*v))
        .map(|(k, v)| {
            format!("--{} ({} → {v})", k.replace('_', "-"), was.get(k).map_or("unset".into(), |w| w.to_string()))
        })
        .chain(was.keys().filter(|k| !now.contains_key(*k)).map(|k| format!("--{} (unset)", k.replace('_', "-"))))
        .collect();
    if !changed.is_empty() {
        return Err(Error::Config(format!(
            "--resume continues the run as it was set up, but {} differ from it; only --episodes, --device, --env-threads, --log-every and --checkpoint-every may change",
            changed.join(", ")
        )));
    }
    if !dir.join("checkpoint.safetensors").exists() {
        return Err(Error::Checkpoint(format!(
            "{} holds no checkpoint yet (a run writes its first after --checkpoint-every rounds); train it again from the start",
            dir.display()
        )));
    }
    let (device, why) = device::resolve(cfg.device)?;
    eprintln!("device: {why}");
    signals::install();
    match device {
        Device::Cpu => drop(crate::train::resume(cfg, CpuBackend::<f32>::new(), dir)?),
        #[cfg(feature = "gpu")]
        Device::Gpu(ctx) => drop(crate::train::resume(cfg, crate::backend::gpu::GpuBackend::new(ctx), dir)?),
    }
    eprintln!("done: {}", dir.display());
    Ok(())
}
