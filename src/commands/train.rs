//! `iterdiayn-gpu train`: settings checked, the device chosen, run directories made, then the
//! training loop.

use crate::backend::CpuBackend;
use crate::cli::TrainArgs;
use crate::device::{self, Device};
use crate::error::Result;
use crate::run::{self, RunDir};

/// `iterdiayn-gpu train`.
pub fn train(args: &TrainArgs) -> Result<()> {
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
